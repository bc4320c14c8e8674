//! Timed true poses for the virtual tracker: the paper's Kalman track or a CSV of timed poses.
//!
//! CSV (README "emtsim stream"): header `t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg` (a 5-DOF axis) or
//! `t_s,x_mm,y_mm,z_mm,qw,qx,qy,qz` (a full rotation `world_from_sensor`, scalar first), one row
//! per time, times strictly increasing and ≥ 0. Between rows the position is interpolated
//! linearly and the axis (or rotation) along the great circle (slerp).

use super::shortest_rotation::{canonical, rotation_z_to};
use crate::experiments::kalman_experiment::Trajectory;
use crate::sim::SimError;
use crate::sim::csv_io::read_numeric_rows;
use crate::sim::valid_range::{ANGLE_DEG, POSITION_MM, QUATERNION, ValidRange};
use glam::{DQuat, DVec3};
use std::path::Path;

/// Header of a 5-DOF trajectory CSV.
pub const AXIS_TRAJECTORY_HEADER: [&str; 6] =
    ["t_s", "x_mm", "y_mm", "z_mm", "phi_deg", "theta_deg"];
/// Header of a 6-DOF trajectory CSV.
pub const ROTATION_TRAJECTORY_HEADER: [&str; 8] =
    ["t_s", "x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"];

/// A true pose at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruePose {
    /// Sensor position, metres.
    pub position: DVec3,
    /// `world_from_sensor` (for a 5-DOF row: the shortest rotation from z to the axis).
    pub rotation: DQuat,
    /// The sensor axis `rotation · z`.
    pub axis: DVec3,
}

/// A trajectory of true poses over `[start_s, end_s]`.
#[derive(Clone, Debug, PartialEq)]
pub enum TimedTrajectory {
    /// The paper's Kalman track ([`Trajectory::paper`]), `samples` seconds long at 1 Hz.
    Paper(Trajectory),
    /// Rows of `(t_s, position m, unit axis)`.
    Axis(Vec<(f64, DVec3, DVec3)>),
    /// Rows of `(t_s, position m, rotation)`.
    Rotation(Vec<(f64, DVec3, DQuat)>),
}

/// Any finite time: its sign and order are checked after reading, with messages of their own.
const ANY_TIME_S: ValidRange = ValidRange {
    name: "t_s",
    unit: "s",
    min: f64::MIN,
    max: f64::MAX,
    what: "trajectory time",
};

fn file_err(path: &Path, line: usize, field: &str, reason: String) -> SimError {
    SimError::File {
        path: path.to_path_buf(),
        line,
        field: field.into(),
        reason,
    }
}

impl TimedTrajectory {
    /// The paper's Kalman trajectory (100 s).
    pub fn paper() -> Self {
        Self::Paper(Trajectory::paper())
    }

    /// Reads a trajectory CSV (module documentation). Errors name the file, the 1-based line and
    /// the column: a header that is neither form, a bad number, a position, angle or quaternion
    /// component outside its range ([`crate::sim::valid_range`]), a negative or non-increasing
    /// time, a zero-length quaternion.
    pub fn read_csv(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let first: Vec<String> = text
            .lines()
            .next()
            .unwrap_or("")
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let six = first.len() == ROTATION_TRAJECTORY_HEADER.len();
        let expected: Vec<String> = if six {
            ROTATION_TRAJECTORY_HEADER.map(String::from).to_vec()
        } else {
            AXIS_TRAJECTORY_HEADER.map(String::from).to_vec()
        };
        let p = &POSITION_MM;
        let ranges: Vec<&ValidRange> = if six {
            let q = &QUATERNION;
            vec![&ANY_TIME_S, p, p, p, q, q, q, q]
        } else {
            vec![&ANY_TIME_S, p, p, p, &ANGLE_DEG, &ANGLE_DEG]
        };
        let numeric = read_numeric_rows(path, &expected, &ranges)?;
        // Each row with its own line (a file may hold empty lines).
        let rows: Vec<(usize, &[f64])> = (0..numeric.len())
            .map(|j| (numeric.line(j), numeric.row(j)))
            .collect();
        let mut last_t = f64::NEG_INFINITY;
        for &(line, r) in &rows {
            if r[0] < 0.0 {
                return Err(file_err(
                    path,
                    line,
                    "t_s",
                    format!("{} s is negative", r[0]),
                ));
            }
            if r[0] <= last_t {
                return Err(file_err(
                    path,
                    line,
                    "t_s",
                    format!(
                        "{} s is not after the previous row's {} s (times must increase)",
                        r[0], last_t
                    ),
                ));
            }
            last_t = r[0];
        }
        let pos = |r: &[f64]| DVec3::new(r[1], r[2], r[3]) * 1e-3;
        if six {
            let mut out = Vec::with_capacity(rows.len());
            for &(line, r) in &rows {
                let q = DQuat::from_xyzw(r[5], r[6], r[7], r[4]);
                if q.length() < 1e-9 {
                    return Err(file_err(path, line, "qw", "the quaternion is zero".into()));
                }
                out.push((r[0], pos(r), canonical(q.normalize())));
            }
            Ok(Self::Rotation(out))
        } else {
            Ok(Self::Axis(
                rows.iter()
                    .map(|&(_, r)| {
                        let n = crate::sim::direction::axis_from_angles(
                            r[4].to_radians(),
                            r[5].to_radians(),
                        );
                        (r[0], pos(r), n)
                    })
                    .collect(),
            ))
        }
    }

    /// First time, s.
    pub fn start_s(&self) -> f64 {
        match self {
            Self::Paper(_) => 0.0,
            Self::Axis(rows) => rows[0].0,
            Self::Rotation(rows) => rows[0].0,
        }
    }

    /// Last time, s (the paper's track: its sample count × 1 s).
    pub fn end_s(&self) -> f64 {
        match self {
            Self::Paper(t) => t.samples as f64,
            Self::Axis(rows) => rows[rows.len() - 1].0,
            Self::Rotation(rows) => rows[rows.len() - 1].0,
        }
    }

    /// True for a trajectory of full rotations (a 6-DOF CSV).
    pub fn has_rotation(&self) -> bool {
        matches!(self, Self::Rotation(_))
    }

    /// The pose at `t_s`, clamped to `[start_s, end_s]`.
    pub fn at(&self, t_s: f64) -> TruePose {
        let from_axis = |position: DVec3, axis: DVec3| TruePose {
            position,
            rotation: rotation_z_to(axis),
            axis,
        };
        match self {
            Self::Paper(tr) => {
                let p = tr.pose(t_s.clamp(0.0, self.end_s()));
                from_axis(p.position, p.axis())
            }
            Self::Axis(rows) => {
                let (a, b, f) = bracket(rows, t_s, |r| r.0);
                let position = a.1.lerp(b.1, f);
                from_axis(position, slerp_axis(a.2, b.2, f))
            }
            Self::Rotation(rows) => {
                let (a, b, f) = bracket(rows, t_s, |r| r.0);
                let rotation = canonical(a.2.slerp(b.2, f).normalize());
                TruePose {
                    position: a.1.lerp(b.1, f),
                    rotation,
                    axis: rotation * DVec3::Z,
                }
            }
        }
    }
}

/// The rows around `t` and the fraction between them (clamped at the ends).
fn bracket<T>(rows: &[T], t: f64, time: impl Fn(&T) -> f64) -> (&T, &T, f64) {
    let k = rows.partition_point(|r| time(r) <= t);
    if k == 0 {
        return (&rows[0], &rows[0], 0.0);
    }
    if k >= rows.len() {
        let last = &rows[rows.len() - 1];
        return (last, last, 0.0);
    }
    let (a, b) = (&rows[k - 1], &rows[k]);
    let f = (t - time(a)) / (time(b) - time(a));
    (a, b, f)
}

/// The unit vector a fraction `f` of the way from `a` to `b` along the great circle (for
/// antiparallel vectors, whose great circle is undefined, the linear blend normalised, or `a`).
fn slerp_axis(a: DVec3, b: DVec3, f: f64) -> DVec3 {
    let angle = a.angle_between(b);
    if angle < 1e-12 {
        return a;
    }
    let s = angle.sin();
    if s < 1e-9 {
        return a.lerp(b, f).try_normalize().unwrap_or(a);
    }
    (a * ((1.0 - f) * angle).sin() / s + b * (f * angle).sin() / s).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> tempfile::NamedTempFile {
        let f = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(f.path(), text).unwrap();
        f
    }

    #[test]
    fn non_increasing_time_is_an_error_with_its_line() {
        let f = write(
            "t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,0,300,0,0\n1,0,0,300,0,0\n1,0,0,300,0,0\n",
        );
        let e = TimedTrajectory::read_csv(f.path()).unwrap_err().to_string();
        assert!(e.contains(":4: t_s:"), "{e}");
    }

    #[test]
    fn a_bad_row_after_an_empty_line_is_named_by_its_own_line_and_ranges_are_checked() {
        // Rows were numbered i + 2, whatever the empty lines before them.
        let f = write(
            "t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,0,300,0,0\n\n1,0,0,300,0,0\n1,0,0,300,0,0\n",
        );
        let e = TimedTrajectory::read_csv(f.path()).unwrap_err().to_string();
        assert!(e.contains(":5: t_s:"), "{e}");
        let f = write("t_s,x_mm,y_mm,z_mm,qw,qx,qy,qz\n0,0,0,300,1,0,0,0\n\n1,0,0,300,0,0,0,0\n");
        let e = TimedTrajectory::read_csv(f.path()).unwrap_err().to_string();
        assert!(e.contains(":4: qw: the quaternion is zero"), "{e}");
        // A position out of range was read (1e300 mm) and sent.
        let f = write("t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,1e300,0,300,0,0\n");
        let e = TimedTrajectory::read_csv(f.path()).unwrap_err().to_string();
        assert!(
            e.contains(":2: x_mm: 1e300 mm is outside the valid range"),
            "{e}"
        );
    }

    #[test]
    fn interpolation_is_linear_in_position_and_along_the_great_circle() {
        let f = write("t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,0,300,0,0\n2,20,0,300,0,90\n");
        let t = TimedTrajectory::read_csv(f.path()).unwrap();
        let p = t.at(0.5);
        assert!((p.position - DVec3::new(0.005, 0.0, 0.3)).length() < 1e-15);
        let expected = crate::sim::direction::axis_from_angles(0.0, 22.5f64.to_radians());
        assert!((p.axis - expected).length() < 1e-12);
        assert!((p.rotation * DVec3::Z - p.axis).length() < 1e-12);
        // Clamped outside the rows.
        assert_eq!(t.at(5.0).position, DVec3::new(0.02, 0.0, 0.3));
    }
}
