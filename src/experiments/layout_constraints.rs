//! The constraints of the layout optimisation (paper section 3.3, eq. 11; docs/MODEL.md "Layout
//! optimisation").
//!
//! For every layout, both regions:
//! - **Spacing** (eq. 11): coil centres at least `L_min = √(R_t² + (D_t/2)²)` apart (21.21 mm for
//!   the paper's coils, R_t = 15 mm, D_t = 30 mm), so the coils can be separated mechanically.
//! - **Outside the test volume**: the distance from each coil centre to the test-volume box
//!   `[−250, 250] × [−250, 250] × [50, 550]` mm (the paper's 726 positions) is at least `L_min`.
//!   This is the rule that fits every optimised layout of the paper: (g) has its coils exactly
//!   `L_min` beyond the box (z = 550 + 21.2 = 571.2 mm and 50 − 21.2 = 28.8 mm), (h) has coils
//!   30 mm outside it (|x| = 280 mm, z = 20 mm).
//!
//! Both distances are checked with a tolerance of [`TABLE1_TOLERANCE_M`] = 0.05 mm, half the
//! 0.1 mm resolution of Table 1: the paper's (g) puts its coils at 21.2 mm, 0.013 mm short of the
//! unrounded `L_min`.
//!
//! Region bounds on the coil centres (the optimiser's box bounds):
//! - [`Region::Box`] — a planar field generator as in the paper's (b), (c), (d): x, y ∈ [−500, 500]
//!   mm, z ∈ [0, 70] mm (the paper's "upper boundary of Z … smaller than 70 mm", like the 70 mm
//!   tall NDI Aurora planar field generator; the bottom is the z = 0 plane of (b), (c) and (d)).
//! - [`Region::Volume`] — the paper's "pure 3D volume" around the test volume: x, y ∈ [−600, 600]
//!   mm, z ∈ [−100, 700] mm (the paper's (e)–(h) lie within ±300 mm and 0…600 mm).
//!
//! The bounds hold to within 1 nm ([`BOUND_SLACK_M`]) of floating-point rounding. Coil
//! orientations are not constrained.

use crate::sim::Layout;
use crate::sim::test_volume::GridSpec;
use glam::DVec3;
use std::fmt;
use std::str::FromStr;

/// Tolerance of the distance constraints, metres: half the 0.1 mm resolution of Table 1.
pub const TABLE1_TOLERANCE_M: f64 = 0.05e-3;

/// Slack of the region bounds, metres (1 nm): a coil on a bound stays on it after the round
/// trip of its position through a layout file in mm.
pub const BOUND_SLACK_M: f64 = 1e-9;

/// Where the coils may go.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Region {
    /// A planar field generator box below the test volume: z ∈ [0, 70] mm, x, y ∈ ±500 mm.
    Box,
    /// Anywhere around the test volume: x, y ∈ ±600 mm, z ∈ [−100, 700] mm.
    Volume,
}

impl Region {
    /// Both regions, box first.
    pub const ALL: [Region; 2] = [Region::Box, Region::Volume];

    /// The CLI name: `box` or `volume`.
    pub fn name(self) -> &'static str {
        match self {
            Region::Box => "box",
            Region::Volume => "volume",
        }
    }

    /// Bounds on the coil centres `(min, max)`, metres.
    pub fn bounds_m(self) -> (DVec3, DVec3) {
        match self {
            Region::Box => (DVec3::new(-0.5, -0.5, 0.0), DVec3::new(0.5, 0.5, 0.070)),
            Region::Volume => (DVec3::new(-0.6, -0.6, -0.1), DVec3::new(0.6, 0.6, 0.7)),
        }
    }
}

impl fmt::Display for Region {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Region {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "box" => Ok(Region::Box),
            "volume" => Ok(Region::Volume),
            other => Err(format!("unknown region '{other}'; use box or volume")),
        }
    }
}

/// The constraints of one region for the coils of one layout (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutConstraints {
    /// The region.
    pub region: Region,
    /// Lower bounds of the coil centres, metres.
    pub lower_m: DVec3,
    /// Upper bounds of the coil centres, metres.
    pub upper_m: DVec3,
    /// The test-volume box the coils keep out of, metres: (min, max).
    pub test_volume_m: (DVec3, DVec3),
    /// `L_min` (eq. 11), metres: the largest of the layout's coils.
    pub min_spacing_m: f64,
    /// Tolerance of the two distance rules, metres.
    pub tolerance_m: f64,
}

/// Distance from `p` to the axis-aligned box `[lo, hi]` (0 inside), metres.
pub fn distance_to_box(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let d = (lo - p).max(p - hi).max(DVec3::ZERO);
    d.length()
}

impl LayoutConstraints {
    /// The constraints of `region` for the coils of `layout` (`L_min` from their radius and
    /// height, eq. 11) around the paper's test volume.
    pub fn for_region(region: Region, layout: &Layout) -> Self {
        let (lower_m, upper_m) = region.bounds_m();
        let min_spacing_m = layout
            .coils
            .iter()
            .map(|c| c.min_spacing_m())
            .fold(0.0, f64::max);
        Self {
            region,
            lower_m,
            upper_m,
            test_volume_m: GridSpec::PAPER.bounds_m(),
            min_spacing_m,
            tolerance_m: TABLE1_TOLERANCE_M,
        }
    }

    fn limit(&self) -> f64 {
        self.min_spacing_m - self.tolerance_m
    }

    /// Whether coil centre `p` is inside the region's bounds (to within [`BOUND_SLACK_M`]) and far
    /// enough from the test volume.
    pub fn coil_ok(&self, p: DVec3) -> bool {
        p.cmpge(self.lower_m - BOUND_SLACK_M).all()
            && p.cmple(self.upper_m + BOUND_SLACK_M).all()
            && distance_to_box(p, self.test_volume_m.0, self.test_volume_m.1) >= self.limit()
    }

    /// Whether every constraint holds (the fast check the optimiser calls per trial point).
    pub fn satisfied(&self, layout: &Layout) -> bool {
        let limit = self.limit();
        let coils = &layout.coils;
        coils.iter().all(|c| self.coil_ok(c.position))
            && (0..coils.len()).all(|i| {
                (i + 1..coils.len()).all(|j| coils[i].position.distance(coils[j].position) >= limit)
            })
    }

    /// Every violated constraint, in words (coils 1-based, mm); empty when all hold.
    pub fn violations(&self, layout: &Layout) -> Vec<String> {
        let mut out = Vec::new();
        let limit = self.limit();
        let mm = |v: f64| v * 1e3;
        for (i, c) in layout.coils.iter().enumerate() {
            let p = c.position;
            for (axis, v, lo, hi) in [
                ("x", p.x, self.lower_m.x, self.upper_m.x),
                ("y", p.y, self.lower_m.y, self.upper_m.y),
                ("z", p.z, self.lower_m.z, self.upper_m.z),
            ] {
                if !(lo - BOUND_SLACK_M <= v && v <= hi + BOUND_SLACK_M) {
                    out.push(format!(
                        "coil {}: {axis} = {:.3} mm is outside the {} region's bounds [{:.0}, {:.0}] mm",
                        i + 1,
                        mm(v),
                        self.region,
                        mm(lo),
                        mm(hi)
                    ));
                }
            }
            let d = distance_to_box(p, self.test_volume_m.0, self.test_volume_m.1);
            if d < limit {
                out.push(format!(
                    "coil {}: centre {:.3} mm from the test volume, less than L_min = {:.3} mm",
                    i + 1,
                    mm(d),
                    mm(self.min_spacing_m)
                ));
            }
        }
        for i in 0..layout.coils.len() {
            for j in i + 1..layout.coils.len() {
                let d = layout.coils[i].position.distance(layout.coils[j].position);
                if d < limit {
                    out.push(format!(
                        "coils {} and {}: centres {:.3} mm apart, less than L_min = {:.3} mm (eq. 11)",
                        i + 1,
                        j + 1,
                        mm(d),
                        mm(self.min_spacing_m)
                    ));
                }
            }
        }
        out
    }
}
