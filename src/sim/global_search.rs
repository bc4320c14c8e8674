//! Finding a pose without knowing the truth (the `solve` command without `--init`).
//!
//! For a fixed position x the voltages are linear in the axis: `U = M(x) n` with the rows of
//! `M(x)` the channels' scaled fields ([`ForwardModel::axis_gradients_at`]). So a coarse search
//! needs to scan positions only: at every point of a grid over the search box, the best axis is
//! the linear least-squares solution `n = (MᵀM)⁻¹ Mᵀ U`, normalised, and the residual of that pose
//! ranks the point. The best few distinct points are refined by Levenberg–Marquardt
//! ([`solve_with_retries`]) and the lowest residual wins.

use super::error::Result;
use super::forward_model::ForwardModel;
use super::pose::Pose;
use super::pose_solver::{SolveReport, SolverOptions, solve_with_retries};
use glam::{DMat3, DVec3};

/// The box searched and its grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalSearch {
    /// Lower corner, metres.
    pub min: DVec3,
    /// Upper corner, metres.
    pub max: DVec3,
    /// Grid spacing, metres.
    pub step_m: f64,
    /// How many of the best grid points are refined.
    pub candidates: usize,
}

impl Default for GlobalSearch {
    /// The paper's test volume padded by 50 mm (x, y ∈ [−300, 300] mm, z ∈ [0, 600] mm), 30 mm grid.
    fn default() -> Self {
        Self {
            min: DVec3::new(-0.3, -0.3, 0.0),
            max: DVec3::new(0.3, 0.3, 0.6),
            step_m: 0.03,
            candidates: 12,
        }
    }
}

impl GlobalSearch {
    /// The grid-search seed and its residual norm at one position.
    fn seed_at(
        model: &ForwardModel,
        measured: &[f64],
        p: DVec3,
        fields: &mut [DVec3],
        u: &mut [f64],
    ) -> Option<(Pose, f64)> {
        model.axis_gradients_at(p, fields).ok()?;
        let mut mtm = DMat3::ZERO;
        let mut mtu = DVec3::ZERO;
        for (f, m) in fields.iter().zip(measured) {
            mtm += DMat3::from_cols(*f * f.x, *f * f.y, *f * f.z);
            mtu += *f * *m;
        }
        if mtm.determinant().abs() < 1e-300 {
            return None;
        }
        let n = (mtm.inverse() * mtu).try_normalize()?;
        for (o, f) in u.iter_mut().zip(fields.iter()) {
            *o = f.dot(n);
        }
        let cost: f64 = u.iter().zip(measured).map(|(a, b)| (a - b) * (a - b)).sum();
        let (phi, theta) = super::direction::angles_from_axis(n)?;
        Some((Pose::new(p, phi, theta), cost))
    }

    /// Solves `measured` without an initial guess.
    pub fn solve(
        &self,
        model: &ForwardModel,
        measured: &[f64],
        options: SolverOptions,
    ) -> Result<SolveReport> {
        let count = |a: f64, b: f64| ((b - a) / self.step_m).floor().max(0.0) as usize + 1;
        let (nx, ny, nz) = (
            count(self.min.x, self.max.x),
            count(self.min.y, self.max.y),
            count(self.min.z, self.max.z),
        );
        let mut fields = vec![DVec3::ZERO; model.n_coils()];
        let mut u = vec![0.0; model.n_coils()];
        let mut seeds: Vec<(Pose, f64)> = Vec::with_capacity(nx * ny * nz);
        for iz in 0..nz {
            for iy in 0..ny {
                for ix in 0..nx {
                    let p = self.min + DVec3::new(ix as f64, iy as f64, iz as f64) * self.step_m;
                    if let Some(s) = Self::seed_at(model, measured, p, &mut fields, &mut u) {
                        seeds.push(s);
                    }
                }
            }
        }
        seeds.sort_by(|a, b| a.1.total_cmp(&b.1));
        // Keep distinct candidates: at least two grid steps apart.
        let mut chosen: Vec<Pose> = Vec::new();
        for (pose, _) in &seeds {
            if chosen
                .iter()
                .all(|c| c.position.distance(pose.position) > 1.5 * self.step_m)
            {
                chosen.push(*pose);
                if chosen.len() >= self.candidates {
                    break;
                }
            }
        }
        let mut best: Option<SolveReport> = None;
        let mut iterations = 0;
        for start in &chosen {
            let r = solve_with_retries(model, measured, start, options)?;
            iterations += r.iterations;
            let better = match &best {
                None => true,
                Some(b) => {
                    (r.converged && !b.converged)
                        || (r.converged == b.converged && r.residual_v < b.residual_v)
                }
            };
            if better {
                best = Some(r);
            }
            if r.converged
                && r.residual_v / (measured.len() as f64).sqrt() <= options.residual_tol_v * 0.5
            {
                // A converged solve with a residual at noise level: no later candidate can be
                // meaningfully better.
                break;
            }
        }
        let mut best = best.ok_or_else(|| {
            super::error::SimError::invalid("solve", "no candidate pose in the search box")
        })?;
        best.iterations = iterations;
        Ok(best)
    }
}
