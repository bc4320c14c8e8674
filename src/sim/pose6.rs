//! The 6-DOF sensor pose: position and rotation `world_from_sensor` (docs/MODEL.md "Beyond the paper").
//!
//! In files a pose is `x_mm,y_mm,z_mm,qw,qx,qy,qz`: the quaternion scalar first with `qw ≥ 0`
//! (of the two quaternions `q`, `−q` of one rotation, the one with `qw ≥ 0`).

use super::direction::axis_from_angles;
use super::error::{Result, SimError};
use super::sensor_coils::SensorCoilPlacement;
use glam::{DQuat, DVec3};

/// Header of a 6-DOF poses file.
pub const POSE6_HEADER: [&str; 7] = ["x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"];

/// A 6-DOF pose: sensor origin in metres and the unit quaternion `world_from_sensor`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose6 {
    /// Sensor origin in the field generator frame, metres.
    pub position: DVec3,
    /// `world_from_sensor`, a unit quaternion with `w ≥ 0`.
    pub rotation: DQuat,
}

impl Pose6 {
    /// A pose; the quaternion is normalised and made `w ≥ 0`.
    pub fn new(position: DVec3, rotation: DQuat) -> Self {
        let q = rotation.normalize();
        Self {
            position,
            rotation: if q.w < 0.0 { -q } else { q },
        }
    }

    /// From the file units: mm and a quaternion `(qw, qx, qy, qz)`. Errors for a zero or
    /// non-finite quaternion.
    pub fn from_mm_quat(row: [f64; 7]) -> Result<Self> {
        let q = DQuat::from_xyzw(row[4], row[5], row[6], row[3]);
        if !(q.is_finite() && q.length() > 1e-9) {
            return Err(SimError::invalid("qw", "the quaternion is zero"));
        }
        Ok(Self::new(DVec3::new(row[0], row[1], row[2]) * 1e-3, q))
    }

    /// `[x_mm, y_mm, z_mm, qw, qx, qy, qz]`.
    pub fn to_mm_quat(&self) -> [f64; 7] {
        let p = self.position * 1e3;
        let q = self.rotation;
        [p.x, p.y, p.z, q.w, q.x, q.y, q.z]
    }

    /// The pose with the sensor z axis along `n(φ, θ)` and the roll ψ about it:
    /// `R = Rz(φ) Ry(θ) Rz(ψ)` (ZYZ Euler angles, radians).
    pub fn from_zyz(position: DVec3, phi: f64, theta: f64, psi: f64) -> Self {
        let r = DQuat::from_rotation_z(phi)
            * DQuat::from_rotation_y(theta)
            * DQuat::from_rotation_z(psi);
        debug_assert!((r * DVec3::Z - axis_from_angles(phi, theta)).length() < 1e-9);
        Self::new(position, r)
    }

    /// World position and axis of coil `c`: `(x + R o_c, R a_c)`.
    #[inline]
    pub fn coil_in_world(&self, coil: &SensorCoilPlacement) -> (DVec3, DVec3) {
        (
            self.position + self.rotation * coil.offset_m,
            self.rotation * coil.axis,
        )
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.is_finite() && self.rotation.is_finite()
    }
}

/// The errors of a 6-DOF estimate (docs/MODEL.md "Beyond the paper").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose6Errors {
    /// `|x_est − x_true|`, metres.
    pub position_m: f64,
    /// Rotation angle of `R_est R_trueᵀ`, radians, in [0, π].
    pub rotation_rad: f64,
    /// The component of that rotation's rotation vector along the true mean coil axis (world
    /// frame), radians, signed: the roll error.
    pub roll_rad: f64,
}

impl Pose6Errors {
    /// The errors of `estimate` against `truth`; `mean_axis` is the coils' mean axis in the
    /// sensor frame ([`SensorCoilPlacement::mean_axis`]).
    pub fn between(truth: &Pose6, estimate: &Pose6, mean_axis: DVec3) -> Self {
        let delta = estimate.rotation * truth.rotation.inverse();
        let delta = if delta.w < 0.0 { -delta } else { delta };
        let v = DVec3::new(delta.x, delta.y, delta.z);
        let s = v.length();
        let angle = 2.0 * s.atan2(delta.w);
        let rotvec = if s > 0.0 {
            v * (angle / s)
        } else {
            DVec3::ZERO
        };
        Self {
            position_m: truth.position.distance(estimate.position),
            rotation_rad: angle,
            roll_rad: rotvec.dot(truth.rotation * mean_axis),
        }
    }
}

/// The rotation `exp([ω]×)` of the rotation vector `ω` (radians) as a quaternion.
#[inline]
pub fn quat_exp(omega: DVec3) -> DQuat {
    let angle = omega.length();
    if angle < 1e-300 {
        return DQuat::IDENTITY;
    }
    DQuat::from_axis_angle(omega / angle, angle)
}

/// The rotation vector `log(q)` (radians, angle in [0, π]) of a unit quaternion: the inverse of
/// [`quat_exp`] (of `q` and `−q`, the one with `w ≥ 0`).
#[inline]
pub fn quat_log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-300 {
        return DVec3::ZERO;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_of_a_known_rotation_about_the_mean_axis() {
        let truth = Pose6::from_zyz(DVec3::new(0.0, 0.0, 0.3), 0.4, 1.1, -0.7);
        let axis = DVec3::Z;
        let world_axis = truth.rotation * axis;
        let est = Pose6::new(
            truth.position + DVec3::new(0.001, 0.0, 0.0),
            quat_exp(world_axis * 0.02) * truth.rotation,
        );
        let e = Pose6Errors::between(&truth, &est, axis);
        assert!((e.position_m - 0.001).abs() < 1e-15);
        assert!((e.rotation_rad - 0.02).abs() < 1e-12);
        assert!((e.roll_rad - 0.02).abs() < 1e-12);
    }

    #[test]
    fn quat_log_inverts_quat_exp() {
        for omega in [
            DVec3::new(0.3, -0.2, 0.1),
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::ZERO,
        ] {
            let back = quat_log(quat_exp(omega));
            assert!((back - omega).length() < 1e-14, "{back} vs {omega}");
        }
    }

    #[test]
    fn quaternions_are_kept_with_w_non_negative() {
        let p = Pose6::new(DVec3::ZERO, DQuat::from_xyzw(0.1, 0.2, 0.3, -0.9));
        assert!(p.rotation.w >= 0.0);
        assert!((p.rotation.length() - 1.0).abs() < 1e-15);
    }
}
