//! The rotation a 5-DOF sensor's pose is sent with, and quaternions in the convention of the
//! record file (scalar first, `qw ≥ 0`).
//!
//! A 5-DOF sensor has no roll, so a full rotation `world_from_sensor` is made from its axis `n`
//! as the *shortest* rotation that turns the sensor's z axis onto `n`: about the unit axis
//! `u = z × n / |z × n|` by the angle `β = atan2(|z × n|, z·n)`, the quaternion
//! `(cos β/2, sin β/2 · u)`. (Written out rather than glam's `from_rotation_arc`, which within
//! about 1e-4 rad of `n = −z` returns a fixed half turn instead.) For `n = −z` exactly, every axis
//! ⟂ z gives a shortest rotation; the half turn about x is used.

use glam::{DMat3, DQuat, DVec3};

/// The shortest rotation taking `DVec3::Z` onto the unit vector `axis` (module documentation).
pub fn rotation_z_to(axis: DVec3) -> DQuat {
    let n = axis.normalize();
    let s = n.x.hypot(n.y); // |z × n|
    if s == 0.0 {
        return if n.z >= 0.0 {
            DQuat::IDENTITY
        } else {
            DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0)
        };
    }
    let half = 0.5 * s.atan2(n.z);
    let (sin_h, cos_h) = half.sin_cos();
    let u = DVec3::new(-n.y, n.x, 0.0) / s;
    canonical(DQuat::from_xyzw(u.x * sin_h, u.y * sin_h, 0.0, cos_h))
}

/// The quaternion with `qw ≥ 0` of the two (`q`, `−q`) that describe one rotation.
pub fn canonical(q: DQuat) -> DQuat {
    if q.w < 0.0 { -q } else { q }
}

/// The rotation of a proper rotation matrix as a unit quaternion with `qw ≥ 0`.
pub fn quaternion_from_matrix(m: DMat3) -> DQuat {
    canonical(DQuat::from_mat3(&m).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_z_to_maps_z_onto_the_axis_without_roll() {
        for axis in [
            DVec3::new(0.3, -0.5, 0.8).normalize(),
            DVec3::X,
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(1e-9, 0.0, -1.0).normalize(),
            DVec3::new(-3e-5, 2e-5, -1.0).normalize(),
        ] {
            let q = rotation_z_to(axis);
            assert!(q.w >= 0.0);
            assert!((q * DVec3::Z - axis).length() < 1e-12, "{axis}");
            // Shortest: the rotation angle equals the angle between z and the axis.
            let angle = 2.0 * q.w.clamp(-1.0, 1.0).acos();
            let expected = DVec3::Z.angle_between(axis);
            assert!(
                (angle - expected).abs() < 1e-7,
                "{axis}: {angle} vs {expected}"
            );
        }
    }

    #[test]
    fn quaternion_from_matrix_inverts_the_matrix_of_a_quaternion() {
        let q = canonical(DQuat::from_axis_angle(
            DVec3::new(1.0, 2.0, -0.5).normalize(),
            2.7,
        ));
        let back = quaternion_from_matrix(DMat3::from_quat(q));
        assert!((back - q).length() < 1e-12);
    }
}
