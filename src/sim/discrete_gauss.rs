//! Gauss quadrature for the uniform discrete measure on `t = 0…n−1`: sums `Σ_t f(t)` of a smooth
//! `f` with a few evaluations at fractional `t` (used by [`super::solenoid`] over the turns of a
//! layer and by [`super::segment_family`] over the turns of a spiral).
//!
//! The M-point rule's nodes are the zeros of the M-th discrete Chebyshev (Gram) polynomial on
//! `0…n−1` and its weights the first components of the eigenvectors of its Jacobi matrix
//! (Golub–Welsch; recurrence `α_j = (n−1)/2`, `β_j = j² (n² − j²)/(4 (4j² − 1))`). It sums every
//! polynomial of degree < 2M exactly, so for an `f` analytic inside the Bernstein ellipse of
//! parameter ρ_B about `[0, n−1]` its error falls like `ρ_B^(−2M)` (Gautschi, *Orthogonal
//! Polynomials*, 2004, §1.4). The callers pick M from a lower bound of ρ_B at each field point.

use nalgebra::{DMatrix, SymmetricEigen};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// One Gauss rule for the discrete measure on `k = 0…n−1`: nodes (fractional indices, sorted)
/// and weights (summing to n).
#[derive(Debug)]
pub struct DiscreteRule {
    /// The nodes, fractional indices in `(0, n−1)`.
    pub nodes: Vec<f64>,
    /// The weights, positive, summing to n.
    pub weights: Vec<f64>,
}

/// The M-point Gauss rule of the uniform discrete measure on n points (M ≤ n), cached for the
/// process (the solenoid and spiral models build a handful of `(n, M)` pairs).
pub fn discrete_rule(n: usize, m: usize) -> Arc<DiscreteRule> {
    type Rules = HashMap<(usize, usize), Arc<DiscreteRule>>;
    static CACHE: OnceLock<Mutex<Rules>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(r) = cache.lock().ok().and_then(|c| c.get(&(n, m)).cloned()) {
        return r;
    }
    // Monic discrete Chebyshev polynomials on 0…n−1: α_j = (n−1)/2,
    // β_j = j² (n² − j²) / (4 (4j² − 1)); β_0 = n, the total mass.
    let nf = n as f64;
    let mut jac = DMatrix::<f64>::zeros(m, m);
    for j in 0..m {
        jac[(j, j)] = 0.5 * (nf - 1.0);
        if j + 1 < m {
            let k = (j + 1) as f64;
            let beta = k * k * (nf * nf - k * k) / (4.0 * (4.0 * k * k - 1.0));
            jac[(j, j + 1)] = beta.sqrt();
            jac[(j + 1, j)] = beta.sqrt();
        }
    }
    let eig = SymmetricEigen::new(jac);
    let mut pairs: Vec<(f64, f64)> = (0..m)
        .map(|i| {
            let v0 = eig.eigenvectors[(0, i)];
            (eig.eigenvalues[i], nf * v0 * v0)
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let rule = Arc::new(DiscreteRule {
        nodes: pairs.iter().map(|p| p.0).collect(),
        weights: pairs.iter().map(|p| p.1).collect(),
    });
    if let Ok(mut c) = cache.lock() {
        c.insert((n, m), rule.clone());
    }
    rule
}

/// The rules with the node counts of `counts` that are below `n` (a rule with M ≥ n is no
/// cheaper than the exact sum), in the order of `counts`.
pub fn rules_below(n: usize, counts: &[usize]) -> Vec<Arc<DiscreteRule>> {
    counts
        .iter()
        .filter(|&&m| m < n)
        .map(|&m| discrete_rule(n, m))
        .collect()
}

/// The semi-major axis `A = (|τ − 1| + |τ + 1|)/2` of the ellipse with foci ±1 through the
/// complex point `τ = x + i y` (1 on the interval `[−1, 1]`); its Bernstein parameter is
/// `ρ_B = A + √(A² − 1)`. Real square roots only (a complex square root and two `hypot`s cost
/// several times more), and no `ρ_B`: [`pick_rule`] compares `A` itself.
#[inline]
pub fn bernstein_semi_axis(x: f64, y: f64) -> f64 {
    let y2 = y * y;
    0.5 * (((x - 1.0) * (x - 1.0) + y2).sqrt() + ((x + 1.0) * (x + 1.0) + y2).sqrt())
}

/// The smallest semi-axis `A` (see [`bernstein_semi_axis`]) at which each rule of `rules`
/// reaches its error target `ρ_B^(−2M) ≤ e^(−ln_target)`: `ρ_B ≥ e^s`, `s = ln_target/(2M)`,
/// i.e. `A = (ρ_B + 1/ρ_B)/2 ≥ cosh s`, decreasing with M. Computed once per winding, so that
/// choosing a rule at a field point costs comparisons, not a logarithm and a square root.
pub fn semi_axis_thresholds(rules: &[Arc<DiscreteRule>], ln_target: f64) -> Vec<f64> {
    rules
        .iter()
        .map(|r| (ln_target / (2.0 * r.nodes.len() as f64)).cosh())
        .collect()
}

/// The index of the first rule (ascending node counts) whose threshold of
/// [`semi_axis_thresholds`] the semi-axis `a` reaches (or, given squared thresholds, whose
/// square `a = A²` reaches), or `None` (sum exactly) when none does or `a` is NaN. Every threshold is above 1, so a point on the interval (`A = 1`) is always
/// summed exactly.
#[inline]
pub fn pick_rule(thresholds: &[f64], a: f64) -> Option<usize> {
    thresholds.iter().position(|&t| a >= t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_rule_sums_polynomials_exactly() {
        let n = 207;
        for m in [2usize, 6, 16, 48] {
            let r = discrete_rule(n, m);
            for deg in 0..(2 * m).min(12) {
                let exact: f64 = (0..n).map(|k| (k as f64 / n as f64).powi(deg as i32)).sum();
                let quad: f64 = r
                    .nodes
                    .iter()
                    .zip(&r.weights)
                    .map(|(t, w)| w * (t / n as f64).powi(deg as i32))
                    .sum();
                assert!(
                    (quad - exact).abs() <= 1e-11 * exact,
                    "m {m} deg {deg}: {quad} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn bernstein_semi_axis_of_simple_points() {
        // ρ_B = 2 ⇔ A = (2 + 1/2)/2 = 1.25.
        assert!((bernstein_semi_axis(0.0, 0.75) - 1.25).abs() < 1e-15);
        assert!((bernstein_semi_axis(1.25, 0.0) - 1.25).abs() < 1e-15);
        assert!((bernstein_semi_axis(-1.25, 0.0) - 1.25).abs() < 1e-15);
        assert_eq!(bernstein_semi_axis(0.3, 0.0), 1.0);
        let rules = rules_below(24, &[2, 4]);
        let thr = semi_axis_thresholds(&rules, 30.0);
        assert!(pick_rule(&thr, 1.0).is_none());
        assert!(pick_rule(&thr, f64::NAN).is_none());
        // ρ^(−2M) ≤ e^(−30): M = 2 needs ρ ≥ e^7.5, M = 4 needs ρ ≥ e^3.75; A = (ρ + 1/ρ)/2.
        let a = |ln_rho: f64| 0.5 * (ln_rho.exp() + (-ln_rho).exp());
        assert_eq!(pick_rule(&thr, a(7.5) * (1.0 + 1e-12)), Some(0));
        assert_eq!(pick_rule(&thr, a(7.4)), Some(1));
        assert_eq!(pick_rule(&thr, a(3.7)), None);
    }
}
