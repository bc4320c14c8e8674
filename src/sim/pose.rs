//! The 5-DOF sensor pose `(x, y, z, φ, θ)` (docs/MODEL.md "Conventions").

use super::direction::{axis_from_angles, normalize_angles};
use glam::DVec3;

/// A 5-DOF pose: position in metres and the axis as yaw φ and pitch θ in radians.
/// The roll about the axis is unobservable with one sensor coil and not represented.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Sensor centre in the field generator frame, metres.
    pub position: DVec3,
    /// Yaw φ, radians.
    pub phi: f64,
    /// Pitch θ, radians.
    pub theta: f64,
}

impl Pose {
    /// A pose from metres and radians.
    pub fn new(position: DVec3, phi: f64, theta: f64) -> Self {
        Self {
            position,
            phi,
            theta,
        }
    }

    /// A pose from the file units: millimetres and degrees.
    pub fn from_mm_deg(x_mm: f64, y_mm: f64, z_mm: f64, phi_deg: f64, theta_deg: f64) -> Self {
        Self {
            position: DVec3::new(x_mm, y_mm, z_mm) * 1e-3,
            phi: phi_deg.to_radians(),
            theta: theta_deg.to_radians(),
        }
    }

    /// The sensor axis `n(φ, θ)`.
    pub fn axis(&self) -> DVec3 {
        axis_from_angles(self.phi, self.theta)
    }

    /// The same axis with θ ∈ [0, π], φ ∈ (−π, π].
    pub fn normalized(&self) -> Self {
        let (phi, theta) = normalize_angles(self.phi, self.theta);
        Self {
            position: self.position,
            phi,
            theta,
        }
    }

    /// `[x_mm, y_mm, z_mm, phi_deg, theta_deg]`, as files and the CLI show a pose.
    pub fn to_mm_deg(&self) -> [f64; 5] {
        let p = self.position * 1e3;
        [
            p.x,
            p.y,
            p.z,
            self.phi.to_degrees(),
            self.theta.to_degrees(),
        ]
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.is_finite() && self.phi.is_finite() && self.theta.is_finite()
    }
}
