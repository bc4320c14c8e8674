//! The field of a solenoid winding: N_t circular turns coaxial with the coil axis (docs/MODEL.md/README
//! "Field models"): `layers` radial layers of `n = N_t/layers` turns; layer l = 0…L−1 at radius
//! `R_in + (l + ½)(R_t − R_in)/L`; turn k = 0…n−1 of each layer at axial offset
//! `(k + ½)·D_t/n − D_t/2`; every turn carries I_t.
//!
//! The exact field is the sum over the turns of [`LoopFilament`] fields. Summing 207 turns costs
//! 207 loops; instead each layer's sum is computed with an M-point **Gauss quadrature for the
//! discrete measure of its n turn positions** (nodes and weights from the Jacobi matrix of the
//! discrete Chebyshev (Gram) polynomials, Golub–Welsch). Such a rule sums every polynomial of
//! degree < 2M in the axial offset exactly, so its error is that of the best polynomial
//! approximation of the loop field along the winding: it falls like `ρ_B^(−2M)`, where ρ_B is the
//! Bernstein-ellipse parameter of the nearest complex singularity `z ± i|ρ − R_l|` of the field as
//! a function of the turn's offset. M is chosen per field point from ρ_B for a target of 1e-14
//! (from 2 nodes far away to 48); closer to the winding than that allows (within about one
//! tenth of the length from a turn) the turns are summed exactly. The result matches the exact sum
//! of turns to better than 1e-11 of |B| (test `solenoid_quadrature_matches_sum_of_turns`).
//!
//! The gradient is the same quadrature of the turns' gradients, each from the loop's closed-form
//! derivative ([`LoopFilament::field_and_gradient`]). Cost: M loop evaluations per layer instead of n:
//! over the 726-pose map of layout (b) M is 4.7 on average (4 to 12; 5.25 with the former node
//! counts 2, 3, 4, 6, 8, …).

use super::discrete_gauss::{
    DiscreteRule, bernstein_semi_axis, pick_rule, rules_below, semi_axis_thresholds,
};
use super::loop_field::{LoopFilament, assemble};
use super::loop_lanes::{LANES, TurnLanes, axial_derivatives4, axial_parts4};
use glam::{DMat3, DVec3};
use std::sync::Arc;

/// The node counts available; a point that needs more is summed exactly.
/// Dense at the small counts, where one node more or less is a large part of the cost.
const NODE_COUNTS: [usize; 16] = [2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 14, 16, 20, 24, 32, 48];

/// `ln(1e14)`: the error target of the quadrature is `ρ_B^(−2M) ≤ 1e-14`.
const LN_TARGET: f64 = 32.236_191_301_916_64;

/// One layer of turns: its radius, its turns' axial offsets, and its quadrature rules.
#[derive(Debug, Clone)]
struct Layer {
    filament: LoopFilament,
    /// Axial offset of turn k: `z0 + k·dz` (m).
    z0: f64,
    dz: f64,
    turns: usize,
    /// Rules by [`NODE_COUNTS`] index (only those with M < turns).
    rules: Vec<Arc<DiscreteRule>>,
    /// [`semi_axis_thresholds`] of `rules`.
    thresholds: Vec<f64>,
}

/// A solenoid winding centred on the origin of its frame, axis +z.
#[derive(Debug, Clone)]
pub struct Solenoid {
    layers: Vec<Layer>,
    half_length_m: f64,
}

impl Solenoid {
    /// A winding of `turns` turns in `layers` layers (which must divide `turns`; checked by
    /// [`super::layout::Layout::validate`]), outer radius `radius_m`, inner radius
    /// `inner_radius_m`, height `height_m`, each turn carrying `current_a`.
    pub fn new(
        radius_m: f64,
        inner_radius_m: f64,
        height_m: f64,
        turns: usize,
        layers: usize,
        current_a: f64,
    ) -> Self {
        let layers = layers.max(1);
        let n = (turns / layers).max(1);
        let dz = height_m / n as f64;
        let rules = rules_below(n, &NODE_COUNTS);
        let thresholds = semi_axis_thresholds(&rules, LN_TARGET);
        let layers = (0..layers)
            .map(|l| Layer {
                filament: LoopFilament {
                    radius_m: inner_radius_m
                        + (l as f64 + 0.5) * (radius_m - inner_radius_m) / layers as f64,
                    current_a,
                },
                z0: 0.5 * dz - 0.5 * height_m,
                dz,
                turns: n,
                rules: rules.clone(),
                thresholds: thresholds.clone(),
            })
            .collect();
        Self {
            layers,
            half_length_m: 0.5 * height_m,
        }
    }

    /// The same winding with every turn's current times `k` (an image's reversed current).
    pub fn with_current_scaled(&self, k: f64) -> Self {
        let mut out = self.clone();
        for l in &mut out.layers {
            l.filament.current_a *= k;
        }
        out
    }

    /// Magnetic moment (A·m², along +z): `Σ_turns π R_l² I`.
    pub fn moment(&self) -> f64 {
        self.layers
            .iter()
            .map(|l| l.filament.moment() * l.turns as f64)
            .sum()
    }

    /// The turns as (radius, axial offset) pairs, metres.
    pub fn turns(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.layers
            .iter()
            .flat_map(|l| (0..l.turns).map(move |k| (l.filament.radius_m, l.z0 + k as f64 * l.dz)))
    }

    /// The rule to use for `layer` at `p`: `Some(index into rules)` or `None` for the exact sum.
    fn rule_for(layer: &Layer, p: DVec3, half_length: f64) -> Option<usize> {
        if layer.rules.is_empty() {
            return None;
        }
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        // The field as a function of the turn offset z' is singular at z' = z ± i|ρ − R|.
        let h = half_length.max(1e-12);
        let a = bernstein_semi_axis(p.z / h, (rho - layer.filament.radius_m).abs() / h);
        pick_rule(&layer.thresholds, a)
    }

    /// Flux density (T) at `p` (m, the winding's frame). `None` within 1 µm of a turn. Every
    /// turn is coaxial: their `(B_z, B_ρ/ρ)` are summed, the vector built once.
    pub fn field(&self, p: DVec3) -> Option<DVec3> {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let mut s = [0.0; 2];
        for l in &self.layers {
            let eval = |z, real| {
                let (bz, h) = axial_parts4(&TurnLanes::coaxial(&l.filament, rho, z), real)?;
                Some([bz, h])
            };
            self.layer_sum(l, p, eval, &mut s)?;
        }
        Some(DVec3::new(s[1] * p.x, s[1] * p.y, s[0]))
    }

    /// Flux density (T) and gradient `∂B_a/∂x_b` (T/m) at `p`. `None` within 1 µm of a turn.
    /// The turns' `(B_z, B_ρ/ρ, ∂B_z/∂ρ, ∂B_z/∂z)` are summed and assembled once
    /// ([`super::loop_field::assemble`]).
    pub fn field_and_gradient(&self, p: DVec3) -> Option<(DVec3, DMat3)> {
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let mut s = [0.0; 4];
        for l in &self.layers {
            let eval = |z, real| axial_derivatives4(&TurnLanes::coaxial(&l.filament, rho, z), real);
            self.layer_sum(l, p, eval, &mut s)?;
        }
        Some(assemble(p, rho, s[0], s[1], s[2], s[3]))
    }

    /// Adds layer `l`'s `K` axial functions at `p` to `s`: over its quadrature nodes, or every
    /// turn where no rule is accurate enough ([`Self::rule_for`]).
    fn layer_sum<const K: usize>(
        &self,
        l: &Layer,
        p: DVec3,
        eval: impl Fn([f64; LANES], usize) -> Option<[[f64; LANES]; K]>,
        s: &mut [f64; K],
    ) -> Option<()> {
        match Self::rule_for(l, p, self.half_length_m) {
            Some(r) => {
                let rule = &l.rules[r];
                let turns = rule.nodes.iter().zip(&rule.weights);
                add_turns(p.z, turns.map(|(t, w)| (l.z0 + t * l.dz, *w)), eval, s)
            }
            None => {
                let turns = (0..l.turns).map(|k| (l.z0 + k as f64 * l.dz, 1.0));
                add_turns(p.z, turns, eval, s)
            }
        }
    }

    /// The exact sum over every turn (no quadrature), for checks.
    pub fn field_exact_sum(&self, p: DVec3) -> Option<DVec3> {
        let mut b = DVec3::ZERO;
        for (r, zt) in self.turns() {
            let f = LoopFilament {
                radius_m: r,
                current_a: self.layers[0].filament.current_a,
            };
            b += f.field(p - DVec3::new(0.0, 0.0, zt))?;
        }
        Some(b)
    }
}

/// Adds `w·f(z − zt)` of the turns at the heights `zt` (m; `(zt, w)` pairs) to `s` (`f` one of
/// the axial functions' sets, [`super::loop_lanes`]), evaluated four turns at a time by `eval`
/// (heights, real lanes → `K` functions in lanes), summed in the order of `turns`. `None` on a
/// wire.
fn add_turns<const K: usize>(
    z: f64,
    turns: impl Iterator<Item = (f64, f64)>,
    eval: impl Fn([f64; LANES], usize) -> Option<[[f64; LANES]; K]>,
    s: &mut [f64; K],
) -> Option<()> {
    let mut heights = [0.0; LANES];
    let mut weights = [0.0; LANES];
    let mut n = 0;
    let mut flush = |heights: &[f64; LANES], weights: &[f64; LANES], n: usize| {
        let f = eval(*heights, n)?;
        for l in 0..n {
            for (si, fi) in s.iter_mut().zip(&f) {
                *si += weights[l] * fi[l];
            }
        }
        Some(())
    };
    for (zt, w) in turns {
        heights[n] = z - zt;
        weights[n] = w;
        n += 1;
        if n == LANES {
            flush(&heights, &weights, n)?;
            n = 0;
        }
    }
    if n > 0 {
        flush(&heights, &weights, n)?;
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solenoid_quadrature_matches_sum_of_turns() {
        // The paper's winding (207 turns over 30 mm, R = 15 mm) and a 3-layer one, at points from
        // 1 mm off the winding to 10 m away: the quadrature against the exact sum of turns.
        let windings = [
            Solenoid::new(0.015, 0.015, 0.030, 207, 1, 0.66),
            Solenoid::new(0.015, 0.008, 0.030, 207, 3, 0.66),
        ];
        let mut worst: f64 = 0.0;
        let mut k = 0u32;
        for s in &windings {
            for &r in &[0.0, 1e-10, 0.004, 0.014, 0.016, 0.03, 0.1, 1.0] {
                for &z in &[-0.5, -0.05, -0.016, 0.0, 0.01, 0.017, 0.03, 0.2, 10.0] {
                    k += 1;
                    let a = f64::from(k) * 0.7;
                    let p = DVec3::new(r * a.cos(), r * a.sin(), z);
                    let (Some(q), Some(e)) = (s.field(p), s.field_exact_sum(p)) else {
                        continue;
                    };
                    let err = (q - e).length() / e.length();
                    worst = worst.max(err);
                    assert!(err <= 1e-11, "rho {r} z {z}: {err:e}");
                    let (_, g) = s.field_and_gradient(p).unwrap();
                    assert!(g.is_finite());
                }
            }
        }
        assert!(worst > 0.0);
    }
}
