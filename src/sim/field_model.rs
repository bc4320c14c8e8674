//! Which field model a transmitter coil uses, and the geometry of its winding (README "Field
//! models of a transmitter coil"; docs/MODEL.md).
//!
//! | model | geometry |
//! | --- | --- |
//! | `dipole` (default) | the paper's point dipole `m = π N_t I_t R_t² n` (eq. 1, 2) |
//! | `loop` | one circular filament of radius R_t carrying N_t·I_t ([`super::loop_field`]) |
//! | `solenoid` | N_t coaxial circular turns in `layers` layers over the height D_t ([`super::solenoid`]) |
//! | `spiral` | a two-layer square PCB spiral carrying I_t, Biot–Savart of its polyline ([`super::spiral`]), its repeating turns by quadrature ([`super::segment_family`]) |

use serde::{Deserialize, Serialize};

/// The field model of one transmitter coil.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldModel {
    /// The paper's point dipole (eq. 1).
    #[default]
    Dipole,
    /// All N_t turns as one circular filament of radius R_t (exact, complete elliptic integrals).
    Loop,
    /// N_t circular turns coaxial with the coil axis over the height D_t, in radial layers.
    Solenoid,
    /// A printed square spiral (two layers joined at the centre), straight filaments.
    Spiral,
}

impl FieldModel {
    /// Every model, in the order shown to users.
    pub const ALL: [FieldModel; 4] = [
        FieldModel::Dipole,
        FieldModel::Loop,
        FieldModel::Solenoid,
        FieldModel::Spiral,
    ];

    /// The name used in files, on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            FieldModel::Dipole => "dipole",
            FieldModel::Loop => "loop",
            FieldModel::Solenoid => "solenoid",
            FieldModel::Spiral => "spiral",
        }
    }

    /// The model of a name (`dipole`, `loop`, `solenoid`, `spiral`), case-insensitive.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name.trim()))
    }
}

impl std::fmt::Display for FieldModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Geometry of a coil's winding beyond R_t, D_t and N_t (SI units, radians). Only the keys of the
/// coil's model are used: `layers` and `inner_radius_m` by `solenoid`, the rest by `spiral`.
#[derive(Clone, Debug, PartialEq)]
pub struct CoilGeometry {
    /// Radial layers of a solenoid (must divide N_t). Default 1.
    pub layers: u32,
    /// Inner radius of a solenoid's winding, metres; `None`: R_t (a thin winding).
    pub inner_radius_m: Option<f64>,
    /// Turns per layer of a spiral. Default 25 (Anser EMT).
    pub spiral_turns: u32,
    /// Outer side of a spiral, metres. Default 70 mm.
    pub side_m: f64,
    /// Track width of a spiral, metres. Default 0.5 mm.
    pub track_m: f64,
    /// Gap between neighbouring tracks of a spiral, metres. Default 0.25 mm.
    pub gap_m: f64,
    /// Distance between a spiral's two copper layers (board thickness), metres. Default 1.6 mm.
    pub board_m: f64,
    /// Rotation of a spiral about the coil axis, radians (0: its first side along the coil's
    /// `u = ∂n/∂θ` direction, +x for an axis along +z). Default 0.
    pub spiral_angle_rad: f64,
}

impl Default for CoilGeometry {
    fn default() -> Self {
        Self {
            layers: 1,
            inner_radius_m: None,
            spiral_turns: 25,
            side_m: 0.070,
            track_m: 0.5e-3,
            gap_m: 0.25e-3,
            board_m: 1.6e-3,
            spiral_angle_rad: 0.0,
        }
    }
}

impl CoilGeometry {
    /// Track pitch of a spiral, `track + gap` (m).
    pub fn spiral_pitch_m(&self) -> f64 {
        self.track_m + self.gap_m
    }
}
