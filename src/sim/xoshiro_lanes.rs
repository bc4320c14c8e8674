//! Eight xoshiro256++ generators stepped together: the 64-bit words of the measurement chain's
//! sampled window (one a sample, 5000 a window; measurement_chain.rs).
//!
//! xoshiro256++ (Blackman & Vigna 2021, "Scrambled linear pseudorandom number generators",
//! ACM Trans. Math. Softw. 47(4), 36) has a state of four 64-bit words `s₀ … s₃` and makes one
//! word a step:
//!
//! ```text
//! out = rotl(s₀ + s₃, 23) + s₀
//! t = s₁ << 17;  s₂ ^= s₀;  s₃ ^= s₁;  s₁ ^= s₂;  s₀ ^= s₃;  s₂ ^= t;  s₃ = rotl(s₃, 45)
//! ```
//!
//! (period 2²⁵⁶ − 1; it passes BigCrush and PractRand). [`XoshiroLanes`] keeps eight such states
//! seeded from the caller's generator (the pose's ChaCha8 stream, so runs repeat for a seed) and
//! advances them in lock step: the operations on `[u64; 8]` arrays become AVX2 instructions on
//! two registers, eight words in about a dozen instructions. Written by hand for speed: drawing
//! the window's 40 kB from ChaCha8 took a fifth of a sampled window (benches/metal.rs
//! `chain_5000_adc16_mains`), rand's `SmallRng` is the same generator one word at a time, and no
//! maintained crate offers it in lanes. benches/metal.rs `window_words_5000/*` measures the
//! three (figures in the README's "Speed"). Integer operations are exact, so the vector build
//! and the plain build give the same words.

use rand::RngCore;

/// Generators stepped together.
pub const LANES: usize = 8;

/// Eight xoshiro256++ states, `s[k][lane]` the word `s_k` of one lane.
#[derive(Clone, Debug)]
pub struct XoshiroLanes {
    s: [[u64; LANES]; 4],
}

impl XoshiroLanes {
    /// The lanes with states of words drawn from `rng` (four per lane, lane by lane). A lane
    /// drawn all zero (probability 2⁻²⁵⁶), the one state xoshiro cannot leave, is given the
    /// state of SplitMix64's first four outputs from 0 instead.
    pub fn from_rng<R: RngCore + ?Sized>(rng: &mut R) -> Self {
        let mut s = [[0u64; LANES]; 4];
        for lane in 0..LANES {
            for k in s.iter_mut() {
                k[lane] = rng.next_u64();
            }
            if s.iter().all(|k| k[lane] == 0) {
                for (k, w) in s.iter_mut().zip([
                    0xe220_a839_7b1d_cdaf,
                    0x6e78_9e6a_a1b9_65f4,
                    0x06c4_5d18_8009_454f,
                    0xf88b_b8a8_724c_81ec,
                ]) {
                    k[lane] = w;
                }
            }
        }
        Self { s }
    }

    /// The lanes with the given states (`states[lane] = [s₀, s₁, s₂, s₃]`, not all zero).
    pub fn from_states(states: [[u64; 4]; LANES]) -> Self {
        let mut s = [[0u64; LANES]; 4];
        for (lane, st) in states.iter().enumerate() {
            assert!(st.iter().any(|&w| w != 0), "lane {lane}: an all-zero state");
            for (k, &w) in s.iter_mut().zip(st) {
                k[lane] = w;
            }
        }
        Self { s }
    }

    /// Fills `out` with the lanes' words in step order: `out[LANES t + lane]` is the word of
    /// `lane` at step t. A last partial step is made whole and its first words kept.
    pub fn fill(&mut self, out: &mut [u64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: this CPU has AVX2.
            unsafe { self.fill_avx2(out) };
            return;
        }
        self.fill_body(out);
    }

    /// [`Self::fill`] in AVX2 intrinsics: the state in eight registers (two a word `s_k`), the
    /// words of a step stored from two (the compiler's own vectorisation of [`Self::step`] kept
    /// the state in scalar registers). The last partial step by [`Self::fill_body`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fill_avx2(&mut self, out: &mut [u64]) {
        use std::arch::x86_64::*;
        #[inline]
        #[target_feature(enable = "avx2")]
        fn rotl<const L: i32, const R: i32>(x: __m256i) -> __m256i {
            _mm256_or_si256(_mm256_slli_epi64::<L>(x), _mm256_srli_epi64::<R>(x))
        }
        // SAFETY (the loads and stores below): each of `self.s[k]` holds eight u64 and each
        // chunk of `out` eight; all accesses are unaligned.
        let load =
            |w: &[u64; LANES], h: usize| unsafe { _mm256_loadu_si256(w[4 * h..].as_ptr().cast()) };
        let mut s: [[__m256i; 2]; 4] =
            std::array::from_fn(|k| [load(&self.s[k], 0), load(&self.s[k], 1)]);
        let mut chunks = out.chunks_exact_mut(LANES);
        for chunk in &mut chunks {
            for h in 0..2 {
                let [s0, s1, s2, s3] = [s[0][h], s[1][h], s[2][h], s[3][h]];
                let word = _mm256_add_epi64(rotl::<23, 41>(_mm256_add_epi64(s0, s3)), s0);
                unsafe { _mm256_storeu_si256(chunk[4 * h..].as_mut_ptr().cast(), word) };
                let t = _mm256_slli_epi64::<17>(s1);
                let s2 = _mm256_xor_si256(s2, s0);
                let s3 = _mm256_xor_si256(s3, s1);
                let s1 = _mm256_xor_si256(s1, s2);
                let s0 = _mm256_xor_si256(s0, s3);
                let s2 = _mm256_xor_si256(s2, t);
                let s3 = rotl::<45, 19>(s3);
                [s[0][h], s[1][h], s[2][h], s[3][h]] = [s0, s1, s2, s3];
            }
        }
        for (k, v) in s.iter().enumerate() {
            for (h, v) in v.iter().enumerate() {
                unsafe { _mm256_storeu_si256(self.s[k][4 * h..].as_mut_ptr().cast(), *v) };
            }
        }
        self.fill_body(chunks.into_remainder());
    }

    #[inline(always)]
    fn fill_body(&mut self, out: &mut [u64]) {
        let mut chunks = out.chunks_exact_mut(LANES);
        for chunk in &mut chunks {
            chunk.copy_from_slice(&self.step());
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            let words = self.step();
            rest.copy_from_slice(&words[..rest.len()]);
        }
    }

    /// One step of every lane: its output word, its state advanced (module documentation).
    #[inline(always)]
    fn step(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; LANES];
        for i in 0..LANES {
            out[i] = s0[i]
                .wrapping_add(s3[i])
                .rotate_left(23)
                .wrapping_add(s0[i]);
            let t = s1[i] << 17;
            s2[i] ^= s0[i];
            s3[i] ^= s1[i];
            s1[i] ^= s2[i];
            s0[i] ^= s3[i];
            s2[i] ^= t;
            s3[i] = s3[i].rotate_left(45);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::SmallRng;

    fn states() -> [[u64; 4]; LANES] {
        let mut x = 0x0123_4567_89ab_cdefu64;
        std::array::from_fn(|_| {
            std::array::from_fn(|_| {
                // SplitMix64 (Steele, Lea & Flood 2014): distinct, well-mixed seeds.
                x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = x;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^ (z >> 31)
            })
        })
    }

    /// Each lane is xoshiro256++: its words equal rand's `SmallRng` (xoshiro256++ on 64-bit
    /// targets, rand 0.9) seeded with the same state, over 1003 steps (a partial last step).
    #[test]
    fn each_lane_is_the_xoshiro256plusplus_of_its_state() {
        let st = states();
        let mut lanes = XoshiroLanes::from_states(st);
        let n = 1003 * LANES - 5;
        let mut words = vec![0; n];
        lanes.fill(&mut words);
        for (lane, s) in st.iter().enumerate() {
            let mut seed = [0u8; 32];
            for (b, w) in seed.chunks_exact_mut(8).zip(s) {
                b.copy_from_slice(&w.to_le_bytes());
            }
            let mut reference = SmallRng::from_seed(seed);
            for t in 0..n.div_ceil(LANES) {
                let expected = reference.next_u64();
                if let Some(&w) = words.get(t * LANES + lane) {
                    assert_eq!(w, expected, "lane {lane}, step {t}");
                }
            }
        }
    }

    /// A fill continues where the last one ended: two fills of whole steps give the words of
    /// one fill of both lengths; the plain build gives the words of the dispatched one.
    #[test]
    fn fills_continue_the_stream_and_the_builds_agree() {
        let mut a = XoshiroLanes::from_states(states());
        let mut b = a.clone();
        let mut c = a.clone();
        let mut one = vec![0; 96];
        a.fill(&mut one);
        let (mut first, mut second) = (vec![0; 40], vec![0; 56]);
        b.fill(&mut first);
        b.fill(&mut second);
        first.extend(second);
        assert_eq!(one, first);
        let mut plain = vec![0; 96];
        c.fill_body(&mut plain);
        assert_eq!(one, plain);
    }

    /// The words are uniform: over 2²⁰ words each of the 64 bits is set with frequency ½ within
    /// 5 standard deviations (0.0049), and the low byte (the ziggurat's layer) fills its 256
    /// values with a χ² below its 0.999 quantile for 255 degrees of freedom (330.5).
    #[test]
    fn the_words_are_uniform_in_every_bit_and_in_the_low_byte() {
        let mut lanes = XoshiroLanes::from_states(states());
        let mut words = vec![0; 1 << 20];
        lanes.fill(&mut words);
        let n = words.len() as f64;
        for bit in 0..64 {
            let ones = words.iter().filter(|w| (*w >> bit) & 1 == 1).count() as f64;
            assert!(
                (ones / n - 0.5).abs() < 5.0 * 0.5 / n.sqrt(),
                "bit {bit}: {}",
                ones / n
            );
        }
        let mut counts = [0f64; 256];
        for w in &words {
            counts[(w & 0xff) as usize] += 1.0;
        }
        let e = n / 256.0;
        let chi2: f64 = counts.iter().map(|c| (c - e).powi(2) / e).sum();
        assert!(chi2 < 330.5, "χ² {chi2}");
    }
}
