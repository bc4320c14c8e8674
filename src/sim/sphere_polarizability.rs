//! The magnetic polarizability α of a small sphere in a uniform AC field (docs/MODEL.md "Beyond the paper"),
//! time dependence `e^{jωt}`: the sphere of radius a in `H0` carries the moment `m = α V H0`,
//! `V = 4πa³/3`.
//!
//! - Non-magnetic conductor (Landau & Lifshitz, *Electrodynamics of Continuous Media*, §59;
//!   Smythe, *Static and Dynamic Electricity*, §10.08):
//!   `α = −(3/2) f(ka)`, `f(z) = 1 − 3/z² + 3 cot(z)/z`, `k = (1 − j)/δ`, skin depth
//!   `δ = 1/√(π f μ0 σ)`. Limits: `α → −3/2` for `δ ≪ a`, `α ≈ −j (a/δ)²/5` for `a ≪ δ`.
//! - Non-conducting magnetic sphere: `α = 3(μr − 1)/(μr + 2)`.
//!
//! `f` is evaluated in a form that is accurate over the whole range of `a/δ` (10⁻³ … 10⁴):
//! for `|z| ≤ 1` by its power series (the direct form loses every digit there: its three terms
//! are of order `1/z²` and cancel to order `z²`), beyond by the direct form with `cot` written
//! through `e^{∓2jz}`, which stays finite where `sin z` and `cos z` overflow.

use super::constants::MU0;
use num_complex::Complex64;
use std::f64::consts::PI;

/// Skin depth `δ = 1/√(π f μ0 σ)` (m) of a non-magnetic conductor of conductivity `sigma`
/// (S/m) at `frequency_hz`. Infinite for σ = 0 (no eddy currents).
pub fn skin_depth_m(frequency_hz: f64, sigma_s_per_m: f64) -> f64 {
    1.0 / (PI * frequency_hz * MU0 * sigma_s_per_m).sqrt()
}

/// The coefficients `c_n`, n = 2…21, of `z cot z = 1 − Σ_{n≥1} c_n z^{2n}`,
/// `c_n = 2 ζ(2n)/π^{2n}` (c_1 = 1/3). ζ(4), ζ(6), ζ(8) in closed form; from ζ(10) on the sum
/// `Σ_{k≤60} k^{−2n}`, whose tail is below 10⁻¹⁷.
fn cot_series_coefficients() -> [f64; 20] {
    let mut c = [0.0; 20];
    for (i, ci) in c.iter_mut().enumerate() {
        let n = i + 2;
        let s = 2 * n as i32;
        let zeta = match n {
            2 => PI.powi(4) / 90.0,
            3 => PI.powi(6) / 945.0,
            4 => PI.powi(8) / 9450.0,
            _ => (1..=60).rev().map(|k| (k as f64).powi(-s)).sum(),
        };
        *ci = 2.0 * zeta / PI.powi(s);
    }
    c
}

/// `f(z) = 1 − 3/z² + 3 cot(z)/z` for complex `z` (see the module documentation).
/// `f(z) = −3 Σ_{n≥2} c_n z^{2n−2}` for `|z| ≤ 1`; `f → 1` as `|Im z| → ∞`.
pub fn conductor_shape_function(z: Complex64) -> Complex64 {
    if z.norm() <= 1.0 {
        let c = cot_series_coefficients();
        let z2 = z * z;
        // Horner in z²: −3 (c_2 z² + c_3 z⁴ + …).
        let mut acc = Complex64::new(0.0, 0.0);
        for &cn in c.iter().rev() {
            acc = acc * z2 + cn;
        }
        return -3.0 * acc * z2;
    }
    let j = Complex64::new(0.0, 1.0);
    // cot z = j (w + 1)/(w − 1) with w = e^{2jz}; for Im z < 0 use w' = e^{−2jz} = 1/w, |w'| < 1.
    let cot = if z.im < 0.0 {
        let w = (-2.0 * j * z).exp();
        j * (1.0 + w) / (1.0 - w)
    } else {
        let w = (2.0 * j * z).exp();
        j * (w + 1.0) / (w - 1.0)
    };
    1.0 - 3.0 / (z * z) + 3.0 * cot / z
}

/// Polarizability of a non-magnetic conducting sphere of radius `radius_m` and skin depth
/// `skin_depth_m`: `α = −(3/2) f((1 − j) a/δ)`. 0 for an infinite skin depth.
pub fn conductor_polarizability(radius_m: f64, skin_depth_m: f64) -> Complex64 {
    if !skin_depth_m.is_finite() {
        return Complex64::new(0.0, 0.0);
    }
    let x = radius_m / skin_depth_m;
    -1.5 * conductor_shape_function(Complex64::new(x, -x))
}

/// Polarizability of a non-conducting sphere of relative permeability `mu_r`:
/// `α = 3(μr − 1)/(μr + 2)` (real; 0 for μr = 1, → 3 for μr → ∞).
pub fn ferrite_polarizability(mu_r: f64) -> Complex64 {
    Complex64::new(3.0 * (mu_r - 1.0) / (mu_r + 2.0), 0.0)
}
