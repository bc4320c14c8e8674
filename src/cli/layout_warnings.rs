//! The warnings of `emtsim layout check`: the layout is valid, but probably not what was meant.
//!
//! [`CHECKS`] holds one function per warning; a new warning adds one line there.

use super::layout_check::{close_pairs, l_min, test_volume};
use crate::experiments::layout_constraints::distance_to_box;
use crate::sim::Layout;
use serde_json::{Value, json};

/// A warning: the layout is valid, but probably not what was meant.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    /// Which check gave it (`coil_inside_test_volume`, …).
    pub check: &'static str,
    /// The coils concerned, 1-based.
    pub coils: Vec<usize>,
    /// The warning in words.
    pub message: String,
}

impl Warning {
    /// The warning as JSON: `{"check", "coils", "message"}`.
    pub fn to_json(&self) -> Value {
        json!({"check": self.check, "coils": self.coils, "message": self.message})
    }
}

/// The warnings, in order (module documentation).
pub const CHECKS: &[fn(&Layout) -> Vec<Warning>] = &[
    coils_inside_test_volume,
    coils_near_test_volume,
    coils_closer_than_l_min,
    coils_below_plane_facing_away,
    planar_parallel_axes,
];

/// Coils whose centre lies inside the test volume: poses near them see a near-singular field.
pub fn coils_inside_test_volume(layout: &Layout) -> Vec<Warning> {
    let (lo, hi) = test_volume();
    layout
        .coils
        .iter()
        .enumerate()
        .filter(|(_, c)| distance_to_box(c.position, lo, hi) == 0.0)
        .map(|(i, _)| Warning {
            check: "coil_inside_test_volume",
            coils: vec![i + 1],
            message: format!(
                "coil {} lies inside the test volume; the sweeps' poses near it see a near-singular dipole field",
                i + 1
            ),
        })
        .collect()
}

/// Coils outside the test volume but closer to it than `L_min` (eq. 11).
pub fn coils_near_test_volume(layout: &Layout) -> Vec<Warning> {
    let (lo, hi) = test_volume();
    let (l, limit) = l_min(layout);
    layout
        .coils
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let d = distance_to_box(c.position, lo, hi);
            (d > 0.0 && d < limit).then(|| Warning {
                check: "coil_near_test_volume",
                coils: vec![i + 1],
                message: format!(
                    "coil {} is {:.3} mm from the test volume, less than L_min = {:.3} mm (eq. 11)",
                    i + 1,
                    d * 1e3,
                    l * 1e3
                ),
            })
        })
        .collect()
}

/// Pairs of coils closer than `L_min` (eq. 11): real coils of this size would overlap.
pub fn coils_closer_than_l_min(layout: &Layout) -> Vec<Warning> {
    let (l, _) = l_min(layout);
    close_pairs(layout)
        .into_iter()
        .map(|(i, j, d)| Warning {
            check: "coils_closer_than_l_min",
            coils: vec![i, j],
            message: format!(
                "coils {i} and {j} are {:.3} mm apart, closer than L_min = {:.3} mm (eq. 11): coils of this size would overlap",
                d * 1e3,
                l * 1e3
            ),
        })
        .collect()
}

/// Coils below the z = 0 plane whose axis points away from the test volume's centre: often a
/// sign slip in θ (θ and 180° − θ). The model accepts it; only the sign of that channel flips.
pub fn coils_below_plane_facing_away(layout: &Layout) -> Vec<Warning> {
    let (lo, hi) = test_volume();
    let centre = (lo + hi) * 0.5;
    layout
        .coils
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let facing = c.axis().dot((centre - c.position).normalize_or_zero());
            (c.position.z < 0.0 && facing < 0.0).then(|| Warning {
                check: "coil_below_plane_facing_away",
                coils: vec![i + 1],
                message: format!(
                    "coil {} is below z = 0 (z = {:.2} mm) with its axis pointing away from the test volume \
                     (theta = {:.2} deg); if it should face the volume, theta is {:.2} deg — only the sign of its channel changes",
                    i + 1,
                    c.position.z * 1e3,
                    c.theta.to_degrees(),
                    180.0 - c.theta.to_degrees()
                ),
            })
        })
        .collect()
}

/// Every coil in one plane with its axis parallel (or antiparallel) to the plane's normal: the
/// arrangement of the paper's (a), the least accurate of Table 3. (Parallel axes alone are no
/// cause for concern: (e) has them around the volume and is among the best.)
pub fn planar_parallel_axes(layout: &Layout) -> Vec<Warning> {
    let Some(first) = layout.coils.first() else {
        return Vec::new();
    };
    let n = first.axis();
    let flagged = layout.coils.iter().all(|c| {
        c.axis().cross(n).length() < 1e-9 && n.dot(c.position - first.position).abs() < 1e-9
    });
    if !flagged {
        return Vec::new();
    }
    vec![Warning {
        check: "planar_parallel_axes",
        coils: (1..=layout.coils.len()).collect(),
        message: "every coil lies in one plane with its axis normal to it, as in the paper's layout (a), \
                  the least accurate of Table 3"
            .into(),
    }]
}
