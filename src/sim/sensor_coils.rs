//! The coils of a 6-DOF sensor (docs/MODEL.md "Beyond the paper"): two or more 5-DOF coils at a fixed pose
//! in the sensor frame, as in the NDI Aurora 6DOF tools and the Anser EMT sensor.
//!
//! Coil c has the unit axis `a_c = n(φ_c, θ_c)` and the offset `o_c` (m) in the sensor frame. At
//! the sensor pose (`x`, `R` = `world_from_sensor`) it sits at `x + R o_c` with the axis `R a_c`,
//! and its voltages are eq. 3 there. With every axis parallel (or antiparallel) the roll about
//! that axis is unobservable, so such a sensor is rejected ([`SensorCoilPlacement::check_all`]).
//!
//! In a layout file, one `[[sensor.coil]]` table per coil:
//! ```toml
//! [[sensor.coil]]
//! axis_phi_deg = 0.0
//! axis_theta_deg = -5.0
//! offset_x_mm = 0.0
//! offset_y_mm = 0.0
//! offset_z_mm = 0.0
//! ```

use super::direction::{angle_between, angles_from_axis, axis_from_angles};
use super::error::{Result, SimError};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Smallest angle between two coil axes (or an axis and the reverse of another) for which the
/// roll counts as observable, radians (0.1°; below it the roll noise exceeds the axis noise by
/// more than 800×, see [`super::pose6_solver`]).
pub const MIN_COIL_ANGLE_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// One coil of a 6-DOF sensor, in the sensor frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorCoilPlacement {
    /// Unit axis `a_c`.
    pub axis: DVec3,
    /// Offset `o_c` of the coil centre from the sensor origin, metres.
    pub offset_m: DVec3,
}

impl SensorCoilPlacement {
    /// A coil from the file units: axis angles in degrees, offset in mm.
    pub fn from_mm_deg(axis_phi_deg: f64, axis_theta_deg: f64, offset_mm: [f64; 3]) -> Self {
        Self {
            axis: axis_from_angles(axis_phi_deg.to_radians(), axis_theta_deg.to_radians()),
            offset_m: DVec3::from_array(offset_mm) * 1e-3,
        }
    }

    /// Checks a 6-DOF sensor's coils: finite values, and at least two coils whose axes are not
    /// parallel (the roll about a common axis is unobservable). The error names the coils
    /// (1-based) as `sensor coil c: field`.
    pub fn check_all(coils: &[SensorCoilPlacement]) -> Result<()> {
        for (c, coil) in coils.iter().enumerate() {
            let k = c + 1;
            if !coil.axis.is_finite() || (coil.axis.length() - 1.0).abs() > 1e-9 {
                return Err(SimError::invalid(
                    format!("sensor coil {k}: axis_phi_deg"),
                    "the axis angles must be finite numbers",
                ));
            }
            for (name, v) in [
                ("offset_x_mm", coil.offset_m.x),
                ("offset_y_mm", coil.offset_m.y),
                ("offset_z_mm", coil.offset_m.z),
            ] {
                if !v.is_finite() {
                    return Err(SimError::invalid(
                        format!("sensor coil {k}: {name}"),
                        format!("{} is not a finite number", v * 1e3),
                    ));
                }
            }
        }
        if coils.len() == 1 {
            return Err(SimError::invalid(
                "sensor coil 1",
                "a 6-DOF sensor needs at least two [[sensor.coil]] tables (one coil is a 5-DOF sensor: leave the table out)",
            ));
        }
        let observable = (0..coils.len()).any(|i| {
            (i + 1..coils.len()).any(|j| {
                let a = angle_between(coils[i].axis, coils[j].axis);
                a.min(std::f64::consts::PI - a) >= MIN_COIL_ANGLE_RAD
            })
        });
        if !coils.is_empty() && !observable {
            return Err(SimError::invalid(
                format!("sensor coil {}: axis_theta_deg", coils.len()),
                "every sensor coil has the same axis (to within 0.1°): the roll about it cannot be measured; give a 6-DOF sensor coils at an angle",
            ));
        }
        Ok(())
    }

    /// The mean axis of the coils in the sensor frame, `Σ a_c / |Σ a_c|` (the axis of the roll
    /// error); `None` when the axes cancel.
    pub fn mean_axis(coils: &[SensorCoilPlacement]) -> Option<DVec3> {
        coils.iter().map(|c| c.axis).sum::<DVec3>().try_normalize()
    }

    /// The mean axis of a 6-DOF sensor that `what` (e.g. "the 6-DOF Kalman experiment") needs:
    /// an error for a one-coil sensor (no coils), for coils that [`Self::check_all`] refuses, or
    /// where the axes cancel.
    pub fn sensor_mean_axis(coils: &[SensorCoilPlacement], what: &str) -> Result<DVec3> {
        if coils.is_empty() {
            return Err(SimError::invalid(
                "sensor",
                format!("the layout has a 5-DOF sensor; {what} needs [[sensor.coil]] tables"),
            ));
        }
        Self::check_all(coils)?;
        Self::mean_axis(coils)
            .ok_or_else(|| SimError::invalid("sensor", "the coil axes cancel out"))
    }
}

/// A `[[sensor.coil]]` table of the layout file (module documentation).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensorCoilDoc {
    /// Yaw of the coil axis in the sensor frame, degrees.
    pub axis_phi_deg: f64,
    /// Pitch of the coil axis in the sensor frame, degrees.
    pub axis_theta_deg: f64,
    /// Offset of the coil centre, mm.
    #[serde(default)]
    pub offset_x_mm: f64,
    /// Offset of the coil centre, mm.
    #[serde(default)]
    pub offset_y_mm: f64,
    /// Offset of the coil centre, mm.
    #[serde(default)]
    pub offset_z_mm: f64,
}

impl SensorCoilDoc {
    /// The placement in SI units.
    pub fn placement(&self) -> SensorCoilPlacement {
        SensorCoilPlacement::from_mm_deg(
            self.axis_phi_deg,
            self.axis_theta_deg,
            [self.offset_x_mm, self.offset_y_mm, self.offset_z_mm],
        )
    }

    /// The table of a placement (angles normalised, θ ∈ [0°, 180°]).
    pub fn of(p: &SensorCoilPlacement) -> Self {
        let (phi, theta) = angles_from_axis(p.axis).unwrap_or((0.0, 0.0));
        let o = p.offset_m * 1e3;
        Self {
            axis_phi_deg: phi.to_degrees(),
            axis_theta_deg: theta.to_degrees(),
            offset_x_mm: o.x,
            offset_y_mm: o.y,
            offset_z_mm: o.z,
        }
    }
}

/// The 1-based line of `key` in the `index`-th (0-based) `[[sensor.coil]]` table of layout
/// TOML `text`, else the line of that table's header, else 0 (for error messages).
pub fn sensor_coil_key_line(text: &str, index: usize, key: &str) -> usize {
    let mut seen = 0usize;
    let mut header = 0usize;
    let mut inside = false;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            inside = l.starts_with("[[sensor.coil]]") && {
                seen += 1;
                seen == index + 1
            };
            if inside {
                header = i + 1;
            }
            continue;
        }
        if inside && l.split_once('=').is_some_and(|(k, _)| k.trim() == key) {
            return i + 1;
        }
    }
    header
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coincident_coil_axes_are_rejected_and_reversed_ones_too() {
        let a = SensorCoilPlacement::from_mm_deg(0.0, 5.0, [0.0; 3]);
        let same = SensorCoilPlacement::from_mm_deg(0.0, 5.0, [1.0, 0.0, 0.0]);
        let reversed = SensorCoilPlacement::from_mm_deg(180.0, 175.0, [0.0; 3]);
        let apart = SensorCoilPlacement::from_mm_deg(180.0, 5.0, [0.0; 3]);
        let e = SensorCoilPlacement::check_all(&[a, same])
            .unwrap_err()
            .to_string();
        assert!(e.contains("roll"), "{e}");
        assert!(SensorCoilPlacement::check_all(&[a, reversed]).is_err());
        assert!(SensorCoilPlacement::check_all(&[a, apart]).is_ok());
        assert!(SensorCoilPlacement::check_all(&[a]).is_err());
        assert!(SensorCoilPlacement::check_all(&[]).is_ok());
    }
}
