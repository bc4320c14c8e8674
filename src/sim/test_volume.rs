//! Sets of sensor poses: the paper's 726-pose test volume (section 3.2, docs/MODEL.md "Test volumes"), the
//! 2178-pose optimisation set, user grids, and poses read from CSV.

use super::pose::Pose;
use glam::DVec3;

/// An ordered set of true sensor poses and the grid it came from (if any).
#[derive(Clone, Debug, PartialEq)]
pub struct TestVolume {
    /// Short description, e.g. `paper 726`.
    pub name: String,
    /// The poses in their order.
    pub poses: Vec<Pose>,
    /// The grid shape (nx, ny, nz) when the poses are a grid with x fastest, then y, then z.
    pub grid: Option<GridSpec>,
}

/// A regular grid of positions in mm: `count` points per axis from `min_mm` in `step_mm` steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec {
    /// First point per axis, mm.
    pub min_mm: [f64; 3],
    /// Step per axis, mm.
    pub step_mm: [f64; 3],
    /// Points per axis.
    pub count: [usize; 3],
}

impl GridSpec {
    /// The paper's grid: x, y from −250 to 250 mm in 50 mm steps, z from 50 to 550 mm in 100 mm.
    pub const PAPER: GridSpec = GridSpec {
        min_mm: [-250.0, -250.0, 50.0],
        step_mm: [50.0, 50.0, 100.0],
        count: [11, 11, 6],
    };

    /// The Anser EMT test grid: 7 × 7 positions 31.75 mm apart (x, y from −95.25 to 95.25 mm),
    /// here in five layers z = 50 … 250 mm (50 mm steps).
    pub const ANSER: GridSpec = GridSpec {
        min_mm: [-95.25, -95.25, 50.0],
        step_mm: [31.75, 31.75, 50.0],
        count: [7, 7, 5],
    };

    /// A grid from inclusive ranges `[min, max]` and steps per axis (mm). `None` when a step is
    /// not positive or a range is empty or not finite.
    pub fn from_ranges(min_mm: [f64; 3], max_mm: [f64; 3], step_mm: [f64; 3]) -> Option<Self> {
        let mut count = [0usize; 3];
        for a in 0..3 {
            let span = max_mm[a] - min_mm[a];
            if !(step_mm[a] > 0.0 && span >= 0.0 && span.is_finite() && step_mm[a].is_finite()) {
                return None;
            }
            count[a] = (span / step_mm[a] + 1e-9).floor() as usize + 1;
        }
        Some(Self {
            min_mm,
            step_mm,
            count,
        })
    }

    /// The largest coordinate per axis, mm.
    pub fn max_mm(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.min_mm[a] + self.step_mm[a] * (self.count[a] - 1) as f64)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.count.iter().product()
    }

    /// True when the grid has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Position (m) of point `j`, x fastest, then y, then z.
    pub fn position(&self, j: usize) -> DVec3 {
        let ix = j % self.count[0];
        let iy = (j / self.count[0]) % self.count[1];
        let iz = j / (self.count[0] * self.count[1]);
        DVec3::new(
            self.min_mm[0] + ix as f64 * self.step_mm[0],
            self.min_mm[1] + iy as f64 * self.step_mm[1],
            self.min_mm[2] + iz as f64 * self.step_mm[2],
        ) * 1e-3
    }

    /// Layer index (z) of point `j`.
    pub fn layer(&self, j: usize) -> usize {
        j / (self.count[0] * self.count[1])
    }

    /// The axis-aligned box spanned by the grid, metres: (min, max).
    pub fn bounds_m(&self) -> (DVec3, DVec3) {
        let max = self.max_mm();
        (
            DVec3::from_array(self.min_mm) * 1e-3,
            DVec3::from_array(max) * 1e-3,
        )
    }
}

impl TestVolume {
    /// The paper's 726 poses: at pose j, φ = θ = −180° + j·360°/726 (section 3.2).
    pub fn paper() -> Self {
        Self::grid_with_sweep("paper 726", GridSpec::PAPER)
    }

    /// A grid whose orientation sweeps like the paper's: φ = θ = −180° + j·360°/n.
    pub fn grid_with_sweep(name: &str, grid: GridSpec) -> Self {
        let poses = (0..grid.len())
            .map(|j| Self::sweep_pose(&grid, j))
            .collect();
        Self {
            name: name.into(),
            poses,
            grid: Some(grid),
        }
    }

    /// Pose `j` of [`Self::grid_with_sweep`] on `grid`: at grid point j, φ = θ = −180° + j·360°/n
    /// (n points).
    pub fn sweep_pose(grid: &GridSpec, j: usize) -> Pose {
        let a = (-180.0 + j as f64 * 360.0 / grid.len() as f64).to_radians();
        Pose::new(grid.position(j), a, a)
    }

    /// The optimiser's 2178 poses: the 726 positions with the sensor along z (φ=0, θ=0), along x
    /// (φ=0, θ=90°) and along y (φ=90°, θ=90°) — position-major, three axes each.
    pub fn optimisation_set() -> Self {
        let grid = GridSpec::PAPER;
        let axes = [(0.0f64, 0.0f64), (0.0, 90.0), (90.0, 90.0)];
        let poses = (0..grid.len())
            .flat_map(|j| {
                let p = grid.position(j);
                axes.iter()
                    .map(move |&(phi, theta)| Pose::new(p, phi.to_radians(), theta.to_radians()))
            })
            .collect();
        Self {
            name: "optimisation 2178".into(),
            poses,
            grid: None,
        }
    }

    /// Poses from a list (e.g. a CSV file).
    pub fn from_poses(name: &str, poses: Vec<Pose>) -> Self {
        Self {
            name: name.into(),
            poses,
            grid: None,
        }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there is no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}
