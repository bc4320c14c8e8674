//! The exact field of a circular current filament and its spatial gradient.
//!
//! A loop of radius `a` in the plane z = 0, centred on the origin, carrying current `I`
//! counter-clockwise about +z. With ρ, z in units of `a`, `α² = (1 − ρ)² + z²`,
//! `β² = (1 + ρ)² + z²`, `k_c = α/β` and Bulirsch's complete elliptic integral
//! `cel(k_c, p, c, s) = ∫₀^{π/2} (c cos²φ + s sin²φ) / ((cos²φ + p sin²φ) √(cos²φ + k_c² sin²φ)) dφ`:
//!
//! `B_z = μ0 I/(π a) · cel(k_c, 1, 1 − ρ, (1 + ρ) k_c²) / (β α²)`,
//! `B_ρ = μ0 I/(π a) · 4 ρ z · X / (β³ α²)`, `X = cel(k_c, 1, 1, −k_c²) / k²`, `k² = 4ρ/β²`.
//!
//! These follow from the textbook form (Smythe; Simpson et al. 2001,
//! `B_z ∝ [K + (a² − ρ² − z²) E/α²]/β`, `B_ρ ∝ z [−K + (a² + ρ² + z²) E/α²]/(ρβ)`) by writing each
//! bracket as one `cel` (as Ortner, Leitner & Slanovc 2023 do). The textbook form cancels
//! catastrophically near the axis (`B_ρ` is a difference of O(1) terms divided by ρ) and far away;
//! here the first step of Bulirsch's iteration is done by hand so that every later step adds
//! positive terms only: `B_ρ/ρ` has no 1/ρ and no cancellation on or near the axis, `B_z` none in
//! the far field. The relative accuracy is about 1e-15 of |B| everywhere off the wire (tests:
//! against a direct Biot–Savart quadrature, on the axis, in the plane, at 1e4·a).
//!
//! The gradient needs `∂B_z/∂ρ` and `∂B_z/∂z`; the field's symmetry gives the rest: with
//! `h = B_ρ/ρ`, `∂B_ρ/∂z = ∂B_z/∂ρ` (curl-free) and `∂B_ρ/∂ρ = −h − ∂B_z/∂z` (divergence-free).
//! [`LoopFilament::field_and_gradient`] differentiates the iteration in closed form: after the
//! hand-made first step the iteration's state depends on `k_c` alone and its result is linear in
//! the two accumulators, so one derivative in `k_c` and two extra accumulator pairs give both
//! partial derivatives (`unit_loop_gradient`; 1.4–1.9 times the field's cost in three runs of
//! `benches/field_models.rs`, against 2.1–2.4 times for forward-mode dual numbers in (ρ, z), kept as
//! [`LoopFilament::field_and_gradient_dual`] for checks). The two agree to about 1e-15 of |∇B|,
//! also 1e-8·a and 1e-12·a off the axis, in the plane, 1e-3·a from the wire and at 1e4·a
//! (`tests/field_models.rs`, `loop_gradient_matches_dual_numbers_and_central_differences`). The
//! field is singular on the wire: every function returns `None` within [`MIN_WIRE_DISTANCE_M`]
//! of it.
//!
//! Written by hand rather than with a general elliptic-integral crate: the stable form needs the
//! first iteration step rewritten, and the two integrals share one iteration (one `sqrt` per step);
//! `benches/field_models.rs` measures the cost (README "Speed").

use super::constants::MU0;
use glam::{DMat3, DVec3};
use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Div, Mul, Sub};

/// Field points closer than this (1 µm) to a filament are treated as on it (singular).
pub const MIN_WIRE_DISTANCE_M: f64 = 1e-6;

/// Convergence of Bulirsch's iteration: it stops when the arithmetic-geometric means agree to
/// this; the error of the result is about its square (the iteration converges quadratically).
pub(super) const CEL_TOLERANCE: f64 = 1e-8;

/// A number with its derivatives in (ρ, z): forward-mode automatic differentiation of the
/// iteration. Two components only, so the `B_z` gradient costs about twice its value.
#[derive(Clone, Copy, Debug)]
struct D2 {
    v: f64,
    r: f64,
    z: f64,
}

impl D2 {
    #[inline]
    fn constant(v: f64) -> Self {
        Self { v, r: 0.0, z: 0.0 }
    }
    #[inline]
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        let d = 0.5 / s;
        Self {
            v: s,
            r: self.r * d,
            z: self.z * d,
        }
    }
}

impl Add for D2 {
    type Output = D2;
    #[inline]
    fn add(self, o: D2) -> D2 {
        D2 {
            v: self.v + o.v,
            r: self.r + o.r,
            z: self.z + o.z,
        }
    }
}
impl Sub for D2 {
    type Output = D2;
    #[inline]
    fn sub(self, o: D2) -> D2 {
        D2 {
            v: self.v - o.v,
            r: self.r - o.r,
            z: self.z - o.z,
        }
    }
}
impl Mul for D2 {
    type Output = D2;
    #[inline]
    fn mul(self, o: D2) -> D2 {
        D2 {
            v: self.v * o.v,
            r: self.r * o.v + self.v * o.r,
            z: self.z * o.v + self.v * o.z,
        }
    }
}
impl Div for D2 {
    type Output = D2;
    #[inline]
    fn div(self, o: D2) -> D2 {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        D2 {
            v: q,
            r: (self.r - q * o.r) * inv,
            z: (self.z - q * o.z) * inv,
        }
    }
}
impl Add<f64> for D2 {
    type Output = D2;
    #[inline]
    fn add(self, o: f64) -> D2 {
        D2 {
            v: self.v + o,
            ..self
        }
    }
}
impl Mul<f64> for D2 {
    type Output = D2;
    #[inline]
    fn mul(self, o: f64) -> D2 {
        D2 {
            v: self.v * o,
            r: self.r * o,
            z: self.z * o,
        }
    }
}

/// The arithmetic the iteration needs, for plain numbers and for [`D2`].
trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    fn c(v: f64) -> Self;
    fn re(self) -> f64;
    fn sqrt_(self) -> Self;
}
impl Real for f64 {
    #[inline]
    fn c(v: f64) -> Self {
        v
    }
    #[inline]
    fn re(self) -> f64 {
        self
    }
    #[inline]
    fn sqrt_(self) -> Self {
        self.sqrt()
    }
}
impl Real for D2 {
    #[inline]
    fn c(v: f64) -> Self {
        D2::constant(v)
    }
    #[inline]
    fn re(self) -> f64 {
        self.v
    }
    #[inline]
    fn sqrt_(self) -> Self {
        self.sqrt()
    }
}

/// The two normalised field functions of a unit loop at (ρ, z) (units of the radius):
/// `(B_z, B_ρ/ρ)` divided by `μ0 I/(π a)`. `None` within `min_dist` of the wire.
#[inline]
fn unit_loop<T: Real>(rho: T, z: T, min_dist: f64) -> Option<(T, T)> {
    let one = T::c(1.0);
    let two = T::c(2.0);
    let omr = one - rho;
    let opr = one + rho;
    let z2 = z * z;
    let alpha2 = omr * omr + z2;
    let beta2 = opr * opr + z2;
    // NaN compares as None: also on "the wire".
    let near = alpha2
        .re()
        .partial_cmp(&(min_dist * min_dist))
        .is_none_or(|o| o == std::cmp::Ordering::Less);
    if near || !beta2.re().is_finite() {
        return None;
    }
    let alpha = alpha2.sqrt_();
    let beta = beta2.sqrt_();
    let kc = alpha / beta;
    let opk = one + kc;
    // First step of Bulirsch's iteration (p = 1), rewritten without cancellation.
    // B_z: c = 1 − ρ, s = (1 + ρ) k_c²: a₁ = c + s, b₁ = 2 (s + c k_c).
    let mut az = two * (one - rho * rho + z2) / beta2;
    let mut bz = T::c(4.0) * kc * (one - two * rho * opr / (beta2 * opk));
    // X: cel(k_c, 1, 1, −k_c²)/k², whose first step is a₁ = 1, b₁ = 2 k_c/(1 + k_c).
    let mut ax = one;
    let mut bx = two * kc / opk;
    let mut p = opk;
    let mut em = opk;
    let mut e = kc;
    if (1.0 - kc.re()).abs() > CEL_TOLERANCE {
        for _ in 0..40 {
            let qc = two * e.sqrt_();
            e = qc * em;
            let fz = az;
            let fx = ax;
            // One reciprocal for the three quotients by p.
            let ip = one / p;
            az = az + bz * ip;
            ax = ax + bx * ip;
            let g = e * ip;
            bz = two * (bz + fz * g);
            bx = two * (bx + fx * g);
            p = p + g;
            let g = em;
            em = em + qc;
            if (g.re() - qc.re()).abs() <= g.re() * CEL_TOLERANCE {
                break;
            }
        }
    }
    let denom = em * (em + p);
    let half_pi = T::c(FRAC_PI_2);
    let cz = half_pi * (bz + az * em) / denom;
    let x = half_pi * (bx + ax * em) / denom;
    let inv = one / (beta * alpha2);
    Some((cz * inv, T::c(4.0) * z * x * inv / beta2))
}

/// `(B_z, B_ρ/ρ, ∂B_z/∂ρ, ∂B_z/∂z)` of a unit loop at (ρ, z) (units of the radius), divided by
/// `μ0 I/(π a)` (the derivatives per radius). `None` within `min_dist` of the wire.
///
/// The same iteration as [`unit_loop`], differentiated by hand: after the hand-made first step
/// the state `(p, e_m, e)` depends on `k_c` alone and the result `cel = (π/2)(b + a e_m)/(e_m
/// (e_m + p))` is linear in the accumulators `(a, b)`. So
/// `∂cel/∂ξ = cel[∂a₁/∂ξ, ∂b₁/∂ξ] + (∂cel/∂k_c)|_(a₁, b₁) · ∂k_c/∂ξ` (ξ = ρ, z): two more
/// accumulator pairs on the plain iteration, and one derivative in `k_c` of the state and of the
/// `B_z` pair, instead of two derivatives of everything. The closed forms used:
/// `∂k_c/∂ρ = −2 (1 − ρ² + z²)/(α β³)`, `∂k_c/∂z = 4 ρ z/(α β³)`; with `a₁ = 2 (1 − ρ² + z²)/β²`,
/// `∂a₁/∂ρ = −(4ρ + 2 (1 + ρ) a₁)/β²`, `∂a₁/∂z = 8 ρ z (1 + ρ)/β⁴`; with `b₁ = 4 k_c (1 − u)`,
/// `u = 2 ρ (1 + ρ)/(β² (1 + k_c))`, `∂b₁ = 4 ∂k_c (1 − u) − 4 k_c ∂u`. Rounding aside this is the
/// derivative of the same finite computation as the dual numbers of [`unit_loop`] (tests: the two
/// agree to 1e-12, and both match central differences).
#[inline]
fn unit_loop_gradient(rho: f64, z: f64, min_dist: f64) -> Option<[f64; 4]> {
    let omr = 1.0 - rho;
    let opr = 1.0 + rho;
    let z2 = z * z;
    let alpha2 = omr * omr + z2;
    let beta2 = opr * opr + z2;
    let near = alpha2
        .partial_cmp(&(min_dist * min_dist))
        .is_none_or(|o| o == std::cmp::Ordering::Less);
    if near || !beta2.is_finite() {
        return None;
    }
    let alpha = alpha2.sqrt();
    let beta = beta2.sqrt();
    let ia2 = 1.0 / alpha2;
    let ib2 = 1.0 / beta2;
    let kc = alpha / beta;
    let opk = 1.0 + kc;
    let iopk = 1.0 / opk;
    let w = 1.0 - rho * rho + z2;
    let iab3 = 1.0 / (alpha * beta2 * beta);
    let kc_r = -2.0 * w * iab3;
    let kc_z = 4.0 * rho * z * iab3;
    // First step (as in `unit_loop`) and its ρ, z derivatives at fixed k_c plus through k_c.
    let az1 = 2.0 * w * ib2;
    let az1_r = -(4.0 * rho + 2.0 * opr * az1) * ib2;
    let az1_z = 8.0 * rho * z * opr * ib2 * ib2;
    let u = 2.0 * rho * opr * ib2 * iopk;
    let u_r = 2.0 * (1.0 + 2.0 * rho) * ib2 * iopk - u * (2.0 * opr * ib2 + kc_r * iopk);
    let u_z = -u * (2.0 * z * ib2 + kc_z * iopk);
    let bz1 = 4.0 * kc * (1.0 - u);
    let bz1_r = 4.0 * (kc_r * (1.0 - u) - kc * u_r);
    let bz1_z = 4.0 * (kc_z * (1.0 - u) - kc * u_z);
    // Accumulators: B_z (with its k_c derivative), its ρ and z parts, and X.
    let (mut az, mut bz, mut az_k, mut bz_k) = (az1, bz1, 0.0, 0.0);
    let (mut ar, mut br) = (az1_r, bz1_r);
    let (mut a_z, mut b_z) = (az1_z, bz1_z);
    let (mut ax, mut bx) = (1.0, 2.0 * kc * iopk);
    // The state and its k_c derivative.
    let (mut p, mut em, mut e) = (opk, opk, kc);
    let (mut p_k, mut em_k, mut e_k) = (1.0, 1.0, 1.0);
    if (1.0 - kc).abs() > CEL_TOLERANCE {
        for _ in 0..40 {
            let sq = e.sqrt();
            let qc = 2.0 * sq;
            let qc_k = e_k / sq;
            e_k = qc_k * em + qc * em_k;
            e = qc * em;
            let ip = 1.0 / p;
            let ip_k = -p_k * ip * ip;
            let (fz, fz_k, fr, fzz, fx) = (az, az_k, ar, a_z, ax);
            az += bz * ip;
            az_k += bz_k * ip + bz * ip_k;
            ar += br * ip;
            a_z += b_z * ip;
            ax += bx * ip;
            let g = e * ip;
            let g_k = e_k * ip + e * ip_k;
            bz = 2.0 * (bz + fz * g);
            bz_k = 2.0 * (bz_k + fz_k * g + fz * g_k);
            br = 2.0 * (br + fr * g);
            b_z = 2.0 * (b_z + fzz * g);
            bx = 2.0 * (bx + fx * g);
            p += g;
            p_k += g_k;
            let gm = em;
            em += qc;
            em_k += qc_k;
            if (gm - qc).abs() <= gm * CEL_TOLERANCE {
                break;
            }
        }
    }
    let sum = em + p;
    let id = 1.0 / (em * sum);
    // −∂ln(e_m (e_m + p))/∂k_c.
    let dl_k = -(em_k * sum + em * (em_k + p_k)) * id;
    let half_pi = FRAC_PI_2;
    let nz = bz + az * em;
    let cz = half_pi * nz * id;
    let cz_k = half_pi * id * ((bz_k + az_k * em + az * em_k) + nz * dl_k);
    let cz_r = half_pi * (br + ar * em) * id + cz_k * kc_r;
    let cz_z = half_pi * (b_z + a_z * em) * id + cz_k * kc_z;
    let x = half_pi * (bx + ax * em) * id;
    let inv = ia2 / beta;
    // ∂(1/(β α²)) = −(1/(β α²)) (∂β²/(2β²) + ∂α²/α²).
    let bz_r = inv * (cz_r - cz * (opr * ib2 - 2.0 * omr * ia2));
    let bz_z = inv * (cz_z - cz * z * (ib2 + 2.0 * ia2));
    Some([cz * inv, 4.0 * z * x * inv * ib2, bz_r, bz_z])
}

/// A circular filament: radius (m) and total current (A, N_t·I_t for the `loop` model), centred
/// on the origin of its own frame with its normal along +z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopFilament {
    /// Radius `a`, metres.
    pub radius_m: f64,
    /// Current `I` (A), counter-clockwise about +z.
    pub current_a: f64,
}

impl LoopFilament {
    /// Magnetic moment `π a² I` (A·m²) along +z.
    pub fn moment(&self) -> f64 {
        PI * self.radius_m * self.radius_m * self.current_a
    }

    /// Flux density (T) at `p` (m, the loop's frame). `None` within 1 µm of the wire.
    #[inline]
    pub fn field(&self, p: DVec3) -> Option<DVec3> {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let [bz, hs] = self.axial_parts(rho, p.z)?;
        Some(DVec3::new(hs * p.x, hs * p.y, bz))
    }

    /// `[B_z, B_ρ/ρ]` (T, T/m) at distance `rho` from the axis and height `z` (m): the field's two
    /// functions, which a sum of coaxial loops adds before building the vector once. `None`
    /// within 1 µm of the wire.
    #[inline]
    pub fn axial_parts(&self, rho: f64, z: f64) -> Option<[f64; 2]> {
        let a = self.radius_m;
        let (bz, h) = unit_loop(rho / a, z / a, MIN_WIRE_DISTANCE_M / a)?;
        let scale = MU0 * self.current_a / (PI * a);
        Some([scale * bz, scale * h / a])
    }

    /// `[B_z, B_ρ/ρ, ∂B_z/∂ρ, ∂B_z/∂z]` (T, T/m, T/m, T/m) at `(rho, z)` (m), the derivatives in
    /// closed form through the iteration (`unit_loop_gradient`); [`assemble`] makes the field and
    /// gradient of them. `None` within 1 µm of the wire.
    #[inline]
    pub fn axial_parts_and_derivatives(&self, rho: f64, z: f64) -> Option<[f64; 4]> {
        let a = self.radius_m;
        let inv_a = 1.0 / a;
        let [bz, h, bz_r, bz_z] =
            unit_loop_gradient(rho * inv_a, z * inv_a, MIN_WIRE_DISTANCE_M * inv_a)?;
        let scale = MU0 * self.current_a / (PI * a);
        let s = scale * inv_a;
        Some([scale * bz, s * h, s * bz_r, s * bz_z])
    }

    /// Flux density (T) and its gradient `G_ab = ∂B_a/∂x_b` (T/m) at `p` (the loop's frame), the
    /// derivatives in closed form through the iteration ([`Self::axial_parts_and_derivatives`]).
    /// `None` within 1 µm of the wire.
    #[inline]
    pub fn field_and_gradient(&self, p: DVec3) -> Option<(DVec3, DMat3)> {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let [bz, hs, bzr, bzz] = self.axial_parts_and_derivatives(rho, p.z)?;
        Some(assemble(p, rho, bz, hs, bzr, bzz))
    }

    /// [`Self::field_and_gradient`] by forward-mode dual numbers through the iteration of
    /// [`Self::field`]: the reference for checks (about 1.5 times the cost).
    pub fn field_and_gradient_dual(&self, p: DVec3) -> Option<(DVec3, DMat3)> {
        let a = self.radius_m;
        let inv_a = 1.0 / a;
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let rn = D2 {
            v: rho * inv_a,
            r: 1.0,
            z: 0.0,
        };
        let zn = D2 {
            v: p.z * inv_a,
            r: 0.0,
            z: 1.0,
        };
        let (bz, h) = unit_loop(rn, zn, MIN_WIRE_DISTANCE_M * inv_a)?;
        let scale = MU0 * self.current_a / (PI * a);
        // Per metre: h and the derivatives carry one more 1/a.
        Some(assemble(
            p,
            rho,
            scale * bz.v,
            scale * h.v * inv_a,
            scale * bz.r * inv_a,
            scale * bz.z * inv_a,
        ))
    }
}

/// The field (T) and gradient (T/m) of an axisymmetric field about +z at `p` (`rho` its distance
/// from the axis, m) from `B_z`, `h = B_ρ/ρ`, `∂B_z/∂ρ` and `∂B_z/∂z` there (T, T/m), with
/// `∂B_ρ/∂z = ∂B_z/∂ρ` (curl-free) and `∂B_ρ/∂ρ = −h − ∂B_z/∂z` (divergence-free).
#[inline]
pub fn assemble(p: DVec3, rho: f64, bz: f64, hs: f64, bzr: f64, bzz: f64) -> (DVec3, DMat3) {
    let b = DVec3::new(hs * p.x, hs * p.y, bz);
    let brr = -hs - bzz;
    let (c, s) = if rho > 0.0 {
        (p.x / rho, p.y / rho)
    } else {
        (1.0, 0.0)
    };
    let gxx = brr * c * c + hs * s * s;
    let gyy = brr * s * s + hs * c * c;
    let gxy = (brr - hs) * c * s;
    let gxz = bzr * c;
    let gyz = bzr * s;
    let g = DMat3::from_cols(
        DVec3::new(gxx, gxy, gxz),
        DVec3::new(gxy, gyy, gyz),
        DVec3::new(gxz, gyz, bzz),
    );
    (b, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_axis_matches_closed_form() {
        let l = LoopFilament {
            radius_m: 0.015,
            current_a: 2.0,
        };
        for z in [0.0, 1e-3, 0.015, 0.2, 150.0] {
            let b = l.field(DVec3::new(0.0, 0.0, z)).unwrap();
            let a = l.radius_m;
            let exact = MU0 * l.current_a * a * a / (2.0 * (a * a + z * z).powf(1.5));
            assert!((b.z - exact).abs() <= 1e-14 * exact, "{z}: {} {exact}", b.z);
            assert_eq!(b.x, 0.0);
        }
    }

    #[test]
    fn on_the_wire_is_none() {
        let l = LoopFilament {
            radius_m: 0.015,
            current_a: 1.0,
        };
        assert!(l.field(DVec3::new(0.015, 0.0, 0.0)).is_none());
        assert!(l.field_and_gradient(DVec3::new(0.0, 0.015, 1e-7)).is_none());
        assert!(l.field(DVec3::new(0.015, 0.0, 2e-6)).is_some());
    }
}
