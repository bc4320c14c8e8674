//! Standard normal variates in bulk by the ziggurat method (Marsaglia & Tsang 2000, "The
//! Ziggurat Method for Generating Random Variables", J. Stat. Softw. 5(8)), for the measurement
//! chain's sampled window, which needs one normal per sample (5000 a window).
//!
//! Written by hand rather than drawn one at a time from `rand_distr::StandardNormal` for speed:
//! the same method, but over a buffer of generator words filled in one call, with the tables in
//! one place and no call into the generator on the fast path. benches/metal.rs
//! `normals_5000/*` measures both (figures in the README's "Speed").
//!
//! The density `f(x) = exp(−x²/2)` (unnormalised) is covered by [`LAYERS`] horizontal layers of
//! equal area `v`: layer 0 is the rectangle `[0, x₀] × [0, f(r)]`, whose part beyond `r` stands
//! for the tail `x > r`; layer i ≥ 1 is `[0, xᵢ] × [f(xᵢ), f(xᵢ₊₁)]`, with `x₁ = r`,
//! `x₀ = v / f(r)`, `xᵢ₊₁ = f⁻¹(v / xᵢ + f(xᵢ))` and `x₂₅₆ = 0`. One 64-bit word gives a layer
//! (its low 8 bits) and a symmetric uniform `u ∈ (−1, 1)` (its top 52 bits); `x = u xᵢ` is
//! accepted at once when `|x| < xᵢ₊₁` (about 99 % of words). Otherwise layer 0 draws from the
//! tail by Marsaglia's (1964) method, and a layer i ≥ 1 accepts `x` when a uniform height in the
//! wedge lies below `f(x)`, else starts again. The draws are exact for the tables: every part of
//! the area under `f` is hit with equal probability.
//!
//! The words of the fast path come from one bulk fill of the generator; the few extra words of
//! the slow paths (tail, wedge, new starts) are drawn after them, one at a time. Which word goes
//! where depends only on the words before it, so the variates are independent and the run is
//! repeatable for a seed.

use rand::{Rng, RngCore};
use std::sync::OnceLock;

/// Layers of the ziggurat; a word's low 8 bits pick one.
pub const LAYERS: usize = 256;

/// `r`, the start of the tail, for 256 layers (Marsaglia & Tsang 2000, section 4): the value for
/// which the layers' recursion ends at `x₂₅₆ = 0` (the f64 nearest 3.6541528853610088).
const TAIL_START: f64 = 3.654_152_885_361_009;

/// `2⁻⁵¹`: the spacing of the symmetric uniforms `(m + ½) 2⁻⁵¹ − 1`, m a 52-bit integer.
const HALF_ULP_SCALE: f64 = 1.0 / (1u64 << 51) as f64;

/// `2⁻⁵³`: the spacing of the uniforms in (0, 1] of the slow paths.
const UNIT_SCALE: f64 = 1.0 / (1u64 << 53) as f64;

/// The ziggurat's tables: the layers' edges `x` and their densities `f(x)`.
#[derive(Clone, Debug)]
pub struct Ziggurat {
    /// `x₀ … x₂₅₆`, decreasing from `v / f(r)` to 0.
    x: [f64; LAYERS + 1],
    /// `f(xᵢ) = exp(−xᵢ²/2)`, with `f(x₀)` replaced by `f(r)` (layer 0's height).
    f: [f64; LAYERS + 1],
    /// `(xᵢ, xᵢ₊₁)` for each layer: both edges of the fast path in one 16-byte load (AVX2 path).
    edges: [[f64; 2]; LAYERS],
}

/// The unnormalised density `exp(−x²/2)`.
fn density(x: f64) -> f64 {
    (-0.5 * x * x).exp()
}

/// `∫_r^∞ exp(−x²/2) dx` for r ≥ 3 by Laplace's continued fraction
/// `e^{−r²/2} / (r + 1/(r + 2/(r + 3/(r + …))))`, evaluated from the 60th term backwards
/// (converged to rounding at r = 3.65).
fn tail_area(r: f64) -> f64 {
    let mut d = r;
    for k in (1..=60).rev() {
        d = r + k as f64 / d;
    }
    density(r) / d
}

impl Ziggurat {
    /// The tables for [`LAYERS`] layers, made once.
    pub fn tables() -> &'static Ziggurat {
        static TABLES: OnceLock<Ziggurat> = OnceLock::new();
        TABLES.get_or_init(Self::new)
    }

    fn new() -> Self {
        let r = TAIL_START;
        let v = r * density(r) + tail_area(r);
        let mut x = [0.0; LAYERS + 1];
        let mut f = [0.0; LAYERS + 1];
        x[0] = v / density(r);
        f[0] = density(r);
        x[1] = r;
        f[1] = density(r);
        for i in 1..LAYERS - 1 {
            let next = v / x[i] + f[i];
            x[i + 1] = (-2.0 * next.ln()).sqrt();
            f[i + 1] = next;
        }
        x[LAYERS] = 0.0;
        f[LAYERS] = 1.0;
        let edges = std::array::from_fn(|i| [x[i], x[i + 1]]);
        Self { x, f, edges }
    }

    /// The area of layer `i` (`v` for every layer when the tables are right): for i ≥ 1 the
    /// rectangle `xᵢ (f(xᵢ₊₁) − f(xᵢ))`, for layer 0 `r f(r)` plus the tail.
    pub fn layer_area(&self, i: usize) -> f64 {
        if i == 0 {
            self.x[1] * self.f[1] + tail_area(self.x[1])
        } else {
            self.x[i] * (self.f[i + 1] - self.f[i])
        }
    }

    /// Fills `out` with independent standard normal variates from `rng`: one bulk fill of
    /// `out.len()` words into `words` (a reused buffer), then the slow paths' words one at a time.
    /// On x86-64 CPUs with AVX2 the fast path runs four words at a time with the same operations
    /// as `Ziggurat::variate`, so the same variates (`the_avx2_fill_equals_the_plain_fill_to_the_bit`).
    pub fn fill<R: RngCore + ?Sized>(&self, rng: &mut R, words: &mut Vec<u64>, out: &mut [f64]) {
        // Every word is overwritten: a buffer of the same length is reused as it is.
        words.resize(out.len(), 0);
        rng.fill(&mut words[..]);
        self.fill_from_words(rng, words, out);
    }

    /// [`Self::fill`] with the fast path's words given: `out[i]` from `words[i]` (uniform
    /// 64-bit words, at least `out.len()` of them), the slow paths' words from `rng`.
    pub fn fill_from_words<R: RngCore + ?Sized>(
        &self,
        rng: &mut R,
        words: &[u64],
        out: &mut [f64],
    ) {
        assert!(
            words.len() >= out.len(),
            "{} words for {} variates",
            words.len(),
            out.len()
        );
        let words = &words[..out.len()];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: this CPU has AVX2.
            unsafe { self.fill_avx2(rng, words, out) };
            return;
        }
        self.fill_plain(rng, words, out);
    }

    /// [`Self::fill`] one word at a time, after the bulk fill.
    fn fill_plain<R: RngCore + ?Sized>(&self, rng: &mut R, words: &[u64], out: &mut [f64]) {
        for (z, &w) in out.iter_mut().zip(words) {
            *z = self.variate(rng, w);
        }
    }

    /// The fast path of [`Self::fill`] four words at a time: the uniforms and the core test in
    /// vectors, the layers' edges by one 16-byte load a word from `edges` (AVX2's gathers were
    /// slower than the scalar loop on the development VM: three quarters of a fill went to them).
    /// A word whose `x` falls outside its layer's core goes to [`Self::slow`] in word order, so
    /// the generator's extra words are drawn as [`Self::fill_plain`] draws them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2<R: RngCore + ?Sized>(&self, rng: &mut R, words: &[u64], out: &mut [f64]) {
        use std::arch::x86_64::*;
        // 2⁵² as bits and value: `(m | bits(2⁵²)) − 2⁵²` is m as f64, exactly, for m < 2⁵².
        let two52_bits = _mm256_set1_epi64x(0x4330_0000_0000_0000);
        let two52 = _mm256_set1_pd(4_503_599_627_370_496.0);
        let half = _mm256_set1_pd(0.5);
        let scale = _mm256_set1_pd(HALF_ULP_SCALE);
        let one = _mm256_set1_pd(1.0);
        let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        let edges = |w: u64| {
            let e = &self.edges[(w & 0xff) as usize];
            // SAFETY: `e` holds two f64 (unaligned load).
            unsafe { _mm_loadu_pd(e.as_ptr()) }
        };
        let mut w4 = words.chunks_exact(4);
        let mut o4 = out.chunks_exact_mut(4);
        for (w, o) in (&mut w4).zip(&mut o4) {
            // SAFETY: `w` holds four u64 (unaligned load).
            let wv = unsafe { _mm256_loadu_si256(w.as_ptr().cast()) };
            let m = _mm256_sub_pd(
                _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<12>(wv), two52_bits)),
                two52,
            );
            let u = _mm256_sub_pd(_mm256_mul_pd(_mm256_add_pd(m, half), scale), one);
            // Words 0 and 2 in one register's halves, 1 and 3 in another's: unpacking their
            // low and high elements gives the four outer and the four inner edges in order.
            let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(edges(w[0])), edges(w[2]));
            let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(edges(w[1])), edges(w[3]));
            let x = _mm256_mul_pd(u, _mm256_unpacklo_pd(a, b));
            let lt =
                _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(x, abs_mask), _mm256_unpackhi_pd(a, b));
            let core = _mm256_movemask_pd(lt);
            // SAFETY: `o` holds four f64 (unaligned store).
            unsafe { _mm256_storeu_pd(o.as_mut_ptr(), x) };
            if core != 0b1111 {
                for lane in 0..4 {
                    if core & (1 << lane) == 0 {
                        let (i, u) = Self::split(w[lane]);
                        o[lane] = self.slow(rng, i, u, u * self.x[i]);
                    }
                }
            }
        }
        self.fill_plain(rng, w4.remainder(), o4.into_remainder());
    }

    /// One variate from the word `w`, with the slow paths' words from `rng`.
    #[inline(always)]
    fn variate<R: RngCore + ?Sized>(&self, rng: &mut R, w: u64) -> f64 {
        let (i, u) = Self::split(w);
        let x = u * self.x[i];
        if x.abs() < self.x[i + 1] {
            x
        } else {
            self.slow(rng, i, u, x)
        }
    }

    /// One variate, drawing every word from `rng` (the slow paths' restart).
    fn sample<R: RngCore + ?Sized>(&self, rng: &mut R) -> f64 {
        let w = rng.next_u64();
        self.variate(rng, w)
    }

    /// A word's layer (low 8 bits) and symmetric uniform `(m + ½) 2⁻⁵¹ − 1` (m its top 52 bits),
    /// exact in f64 and symmetric about 0.
    #[inline(always)]
    fn split(w: u64) -> (usize, f64) {
        let i = (w & 0xff) as usize;
        let m = (w >> 12) as i64 as f64;
        (i, (m + 0.5) * HALF_ULP_SCALE - 1.0)
    }

    /// A uniform in (0, 1] from one word (never 0, so its logarithm is finite).
    fn unit<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
        ((rng.next_u64() >> 11) + 1) as f64 * UNIT_SCALE
    }

    /// The word fell outside the layer's core: the tail (layer 0), the wedge test, or a new start.
    #[cold]
    #[inline(never)]
    fn slow<R: RngCore + ?Sized>(&self, rng: &mut R, i: usize, u: f64, x: f64) -> f64 {
        if i == 0 {
            let r = self.x[1];
            loop {
                let a = -Self::unit(rng).ln() / r;
                let b = -Self::unit(rng).ln();
                if 2.0 * b > a * a {
                    return (r + a).copysign(u);
                }
            }
        }
        let height = self.f[i] + Self::unit(rng) * (self.f[i + 1] - self.f[i]);
        if height < density(x) {
            x
        } else {
            self.sample(rng)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::noise::NoiseModel;

    /// The standard normal CDF Φ from the series `erf(x) = 2/√π e^{−x²} Σ 2ⁿ x^{2n+1} /
    /// (1·3·…·(2n+1))`, whose terms are all positive (no cancellation), for |x| ≤ 6.
    fn normal_cdf(x: f64) -> f64 {
        let t = x.abs() / std::f64::consts::SQRT_2;
        let (mut term, mut sum) = (t, t);
        for n in 1..400 {
            term *= 2.0 * t * t / (2 * n + 1) as f64;
            sum += term;
            if term < 1e-18 * sum {
                break;
            }
        }
        let erf = 2.0 / std::f64::consts::PI.sqrt() * (-t * t).exp() * sum;
        if x >= 0.0 {
            0.5 * (1.0 + erf)
        } else {
            0.5 * (1.0 - erf)
        }
    }

    #[test]
    fn the_normal_cdf_of_the_test_has_known_values() {
        // Φ(1) and Φ(−3) to 15 digits (Abramowitz & Stegun, table 26.1).
        assert!((normal_cdf(1.0) - 0.841_344_746_068_543).abs() < 1e-14);
        assert!((normal_cdf(-3.0) - 0.001_349_898_031_630_095).abs() < 1e-15);
        assert_eq!(normal_cdf(0.0), 0.5);
    }

    /// Every layer has the same area `v`: layers 1–254 by the recursion (up to its rounding), and
    /// the top one, whose upper edge is set to x₂₅₆ = 0 rather than computed, because r closes
    /// the recursion there. The layers cover `∫₀^∞ f = √(π/2)` plus their wedges.
    #[test]
    fn the_layers_have_equal_areas_that_sum_to_the_half_density() {
        let t = Ziggurat::tables();
        let v = t.layer_area(0);
        for i in 1..LAYERS {
            let rel = (t.layer_area(i) - v).abs() / v;
            assert!(rel < 1e-9, "layer {i}: area off by {rel:e}");
        }
        // Layer 0 holds the tail; the others are rectangles above the curve's parts: the area
        // under f is v for layer 0 plus, for each rectangle, its part under the curve. So the
        // 256 layers' areas (256 v) exceed √(π/2) by the wedges' areas, about 1 % of it.
        let half = (std::f64::consts::PI / 2.0).sqrt();
        assert!(LAYERS as f64 * v > half && LAYERS as f64 * v < 1.02 * half);
        assert!(t.x.windows(2).all(|w| w[0] > w[1]));
        assert_eq!(t.x[LAYERS], 0.0);
    }

    fn draws(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = NoiseModel::stream(seed, 7);
        let mut words = Vec::new();
        let mut out = vec![0.0; n];
        Ziggurat::tables().fill(&mut rng, &mut words, &mut out);
        out
    }

    /// Kolmogorov–Smirnov against Φ over 10⁶ variates: the largest CDF difference stays below
    /// 1.95/√n (the 0.1 % critical value, fixed seed).
    #[test]
    fn the_variates_pass_kolmogorov_smirnov_against_the_normal_cdf() {
        let n = 1_000_000;
        let mut z = draws(n, 11);
        z.sort_by(f64::total_cmp);
        let d = z
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let c = normal_cdf(x);
                (c - k as f64 / n as f64).max((k + 1) as f64 / n as f64 - c)
            })
            .fold(0.0, f64::max);
        assert!(d < 1.95 / (n as f64).sqrt(), "KS distance {d:e}");
    }

    /// The tail beyond r (layer 0's slow path) and beyond 4.5: counts within 5 standard
    /// deviations of `n · 2(1 − Φ)`; mean, variance and the fourth moment within 5 standard
    /// errors of 0, 1 and 3.
    #[test]
    fn the_tail_and_the_moments_match_the_normal_distribution() {
        let n = 4_000_000;
        let z = draws(n, 5);
        for edge in [TAIL_START, 4.5] {
            let p = 2.0 * (1.0 - normal_cdf(edge));
            let expected = n as f64 * p;
            let count = z.iter().filter(|x| x.abs() > edge).count() as f64;
            assert!(
                (count - expected).abs() < 5.0 * expected.sqrt(),
                "beyond {edge}: {count} against {expected:.1}"
            );
        }
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| x * x).sum::<f64>() / n as f64;
        let m4 = z.iter().map(|x| x.powi(4)).sum::<f64>() / n as f64;
        let se = 1.0 / (n as f64).sqrt();
        assert!(mean.abs() < 5.0 * se, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 2f64.sqrt() * se, "variance {var}");
        assert!(
            (m4 - 3.0).abs() < 5.0 * 96f64.sqrt() * se,
            "fourth moment {m4}"
        );
    }

    /// The AVX2 fast path gives the plain loop's variates to the bit and leaves the generator
    /// where the plain loop leaves it (the slow paths' words drawn in the same order), over
    /// 10⁵ + 3 words (not a multiple of four), with about 1200 slow paths.
    #[test]
    fn the_avx2_fill_equals_the_plain_fill_to_the_bit() {
        let t = Ziggurat::tables();
        let n = 100_003;
        let (mut a, mut b) = (NoiseModel::stream(9, 1), NoiseModel::stream(9, 1));
        let (mut za, mut zb) = (vec![0.0; n], vec![0.0; n]);
        let mut words = Vec::new();
        t.fill(&mut a, &mut words, &mut za);
        let mut plain_words = vec![0u64; n];
        b.fill(&mut plain_words[..]);
        assert_eq!(words, plain_words);
        t.fill_plain(&mut b, &plain_words, &mut zb);
        assert!(za.iter().zip(&zb).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(a.next_u64(), b.next_u64());
        let slow = plain_words
            .iter()
            .filter(|&&w| {
                let (i, u) = Ziggurat::split(w);
                (u * t.x[i]).abs() >= t.x[i + 1]
            })
            .count();
        assert!(slow > 500, "only {slow} slow paths");
    }

    /// A symmetric uniform is exact: the extreme words give ±(1 − 2⁻⁵²), and 0 is never drawn.
    #[test]
    fn the_uniform_of_a_word_is_symmetric_and_never_reaches_the_ends() {
        let (_, lo) = Ziggurat::split(0);
        let (_, hi) = Ziggurat::split(u64::MAX);
        assert_eq!(lo, -hi);
        assert_eq!(hi, 1.0 - 2f64.powi(-52));
        let (i, mid) = Ziggurat::split(1u64 << 63 | 0x17);
        assert_eq!(i, 0x17);
        assert_eq!(mid, 2f64.powi(-52));
    }

    /// The same seed gives the same variates; another seed others.
    #[test]
    fn a_seeded_fill_repeats() {
        assert_eq!(draws(5000, 3), draws(5000, 3));
        assert_ne!(draws(5000, 3), draws(5000, 4));
    }
}
