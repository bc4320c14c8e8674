//! The valid range of every physical parameter a user gives, in the user's units (mm, degrees,
//! dBW, …), and the checks that enforce them (README "Valid ranges").
//!
//! The ranges keep every computation finite and meaningful: inside them the forward model's
//! voltages, their squares in the solvers and the noise stay far from overflow and underflow in
//! double precision, and the solvers' tolerances stay above the rounding of the voltages. A value
//! outside its range is an error that names the field and the range, never a silent NaN, inf or
//! 0 mm error downstream.

use super::error::{Result, SimError};
use super::layout::Layout;

/// The closed interval `[min, max]` of one parameter, in the unit shown to users.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidRange {
    /// The key or option it applies to, e.g. `radius_mm` or `--noise-dbw`.
    pub name: &'static str,
    /// The unit of `min` and `max` as users write it (`mm`, `deg`, `dBW`, …; empty: a number).
    pub unit: &'static str,
    /// Smallest valid value.
    pub min: f64,
    /// Largest valid value.
    pub max: f64,
    /// What it is, for the README table.
    pub what: &'static str,
}

impl ValidRange {
    /// `Ok(())` when `value` (user units) is finite and within the range; else the reason, e.g.
    /// `-15 mm is outside the valid range 0.01 to 1000 mm`.
    /// Inlined, with the message built out of line: the CSV readers check every value of a file
    /// (10⁶ rows of five columns in `forward`, where the call was 2 % of the CPU time).
    #[inline]
    pub fn check(&self, value: f64) -> std::result::Result<(), String> {
        if value.is_finite() && value >= self.min && value <= self.max {
            Ok(())
        } else {
            Err(self.reason(value))
        }
    }

    /// Why `value` fails [`Self::check`].
    #[cold]
    fn reason(&self, value: f64) -> String {
        if !value.is_finite() {
            format!(
                "{value} is not a finite number (valid: {})",
                self.describe()
            )
        } else {
            format!(
                "{}{} is outside the valid range {}",
                short_number(value),
                self.unit_suffix(),
                self.describe()
            )
        }
    }

    /// [`Self::check`] as a [`SimError::InvalidValue`] naming `field`.
    pub fn check_field(&self, field: impl Into<String>, value: f64) -> Result<()> {
        self.check(value).map_err(|r| SimError::invalid(field, r))
    }

    /// `0.01 to 1000 mm`.
    pub fn describe(&self) -> String {
        format!(
            "{} to {}{}",
            short_number(self.min),
            short_number(self.max),
            self.unit_suffix()
        )
    }

    fn unit_suffix(&self) -> String {
        if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        }
    }
}

/// A number as users write it: `-15`, `0.01`, and `1e300`, `1e-15` where plain digits would be
/// long (Rust's `{}` prints 1e300 as 301 digits).
pub fn short_number(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

const fn range(
    name: &'static str,
    unit: &'static str,
    min: f64,
    max: f64,
    what: &'static str,
) -> ValidRange {
    ValidRange {
        name,
        unit,
        min,
        max,
        what,
    }
}

/// Noise level per channel: −300 dBW (σ = 1e-15 V, far below the rounding of any voltage) to
/// −20 dBW (σ = 0.1 V, about the largest signal of the paper's layouts at the far side of the
/// test volume; beyond it the solves only fit the noise).
pub const NOISE_DBW: ValidRange = range(
    "--noise-dbw",
    "dBW",
    -300.0,
    -20.0,
    "white noise per channel",
);
/// A coil centre or sensor position coordinate (`x_mm`, `y_mm`, `z_mm`): within 10 m.
pub const POSITION_MM: ValidRange = range(
    "x_mm, y_mm, z_mm",
    "mm",
    -10_000.0,
    10_000.0,
    "coil centre, sensor position",
);
/// An angle (`phi_deg`, `theta_deg`): ten turns either way.
pub const ANGLE_DEG: ValidRange = range(
    "phi_deg, theta_deg",
    "deg",
    -3600.0,
    3600.0,
    "coil and sensor axis angles",
);
/// A component of a 6-DOF pose's quaternion (`qw`, `qx`, `qy`, `qz`), which is normalised when
/// read: a unit quaternion's lie within ±1, and an unnormalised one within ±1000 keeps its norm
/// finite.
pub const QUATERNION: ValidRange = range(
    "qw, qx, qy, qz",
    "",
    -1000.0,
    1000.0,
    "6-DOF pose rotation (normalised when read)",
);
/// Transmitter coil radius R_t.
pub const TRANSMITTER_RADIUS_MM: ValidRange =
    range("radius_mm", "mm", 0.01, 1000.0, "transmitter radius R_t");
/// Transmitter coil height D_t.
pub const TRANSMITTER_HEIGHT_MM: ValidRange =
    range("height_mm", "mm", 0.01, 1000.0, "transmitter height D_t");
/// Transmitter turns N_t.
pub const TRANSMITTER_TURNS: ValidRange = range("turns", "", 1.0, 1e6, "transmitter turns N_t");
/// Transmitter current I_t.
pub const CURRENT_A: ValidRange = range("current_a", "A", 1e-6, 1000.0, "transmitter current I_t");
/// Excitation frequency f.
pub const FREQUENCY_HZ: ValidRange =
    range("frequency_hz", "Hz", 1.0, 1e7, "excitation frequency f");
/// Sensor coil radius R_s.
pub const SENSOR_RADIUS_MM: ValidRange =
    range("radius_mm", "mm", 0.001, 100.0, "sensor radius R_s");
/// Sensor turns N_s.
pub const SENSOR_TURNS: ValidRange = range("turns", "", 1.0, 1e6, "sensor turns N_s");
/// Relative permeability of the sensor core μ_core.
pub const CORE_PERMEABILITY: ValidRange = range(
    "core_permeability",
    "",
    1.0,
    1e6,
    "sensor core permeability",
);
/// Amplifier gain G.
pub const AMPLIFIER_GAIN: ValidRange = range("amplifier_gain", "", 1e-3, 1e9, "amplifier gain G");
/// A measured voltage in a voltages CSV.
pub const VOLTAGE_V: ValidRange = range("u1_v, …", "V", -1e6, 1e6, "measured voltages");
/// `solve --residual-tol-v`: the RMS residual per channel below which a solve has converged.
pub const RESIDUAL_TOL_V: ValidRange = range(
    "--residual-tol-v",
    "V",
    1e-15,
    10.0,
    "convergence threshold of solve",
);
/// `solve --search-step-mm`: the grid spacing of the search without `--init`.
pub const SEARCH_STEP_MM: ValidRange =
    range("--search-step-mm", "mm", 1.0, 1000.0, "search grid spacing");
/// `experiment kalman --process-accel-mm-s2`.
pub const PROCESS_ACCEL_MM_S2: ValidRange = range(
    "--process-accel-mm-s2",
    "mm/s²",
    0.0,
    1e6,
    "Kalman process noise (position)",
);
/// `experiment kalman --rate-hz`: samples per second along the paper's track.
pub const KALMAN_RATE_HZ: ValidRange = range("--rate-hz", "Hz", 0.01, 1000.0, "Kalman sample rate");
/// `experiment kalman --process-accel-deg-s2`.
pub const PROCESS_ACCEL_DEG_S2: ValidRange = range(
    "--process-accel-deg-s2",
    "deg/s²",
    0.0,
    1e6,
    "Kalman process noise (angles)",
);
/// `experiment kalman --measurement-std-mm`.
pub const MEASUREMENT_STD_MM: ValidRange = range(
    "--measurement-std-mm",
    "mm",
    1e-6,
    10_000.0,
    "Kalman measurement std (position)",
);
/// `experiment kalman --measurement-std-deg`.
pub const MEASUREMENT_STD_DEG: ValidRange = range(
    "--measurement-std-deg",
    "deg",
    1e-6,
    360.0,
    "Kalman measurement std (angles)",
);
/// `experiment calibration --scale`: the factor on the Table 2 shifts.
pub const CALIBRATION_SCALE: ValidRange = range(
    "--scale",
    "",
    0.0,
    1000.0,
    "factor on the Table 2 coil shifts",
);
/// `optimize --initial-mesh` and `--min-mesh` (mm for positions, degrees for angles).
pub const MESH_MM_DEG: ValidRange = range(
    "--initial-mesh, --min-mesh",
    "mm/deg",
    1e-9,
    1000.0,
    "pattern-search mesh size",
);
/// `optimize --restart-radius-mm`.
pub const RESTART_RADIUS_MM: ValidRange = range(
    "--restart-radius-mm",
    "mm",
    0.0,
    2000.0,
    "how far a restart moves a coil",
);
/// `optimize --mesh-expansion`: the factor on the mesh after a successful iteration.
pub const MESH_EXPANSION: ValidRange = range(
    "--mesh-expansion",
    "",
    1.0,
    16.0,
    "pattern-search mesh expansion",
);
/// `optimize --min-rel-decrease`: the share of the value a step must gain to count.
pub const MIN_REL_DECREASE: ValidRange = range(
    "--min-rel-decrease",
    "",
    0.0,
    0.5,
    "pattern-search sufficient decrease",
);

/// Every range, in the order of the README table.
pub const ALL: [&ValidRange; 26] = [
    &NOISE_DBW,
    &POSITION_MM,
    &ANGLE_DEG,
    &QUATERNION,
    &TRANSMITTER_RADIUS_MM,
    &TRANSMITTER_HEIGHT_MM,
    &TRANSMITTER_TURNS,
    &CURRENT_A,
    &FREQUENCY_HZ,
    &SENSOR_RADIUS_MM,
    &SENSOR_TURNS,
    &CORE_PERMEABILITY,
    &AMPLIFIER_GAIN,
    &VOLTAGE_V,
    &RESIDUAL_TOL_V,
    &SEARCH_STEP_MM,
    &PROCESS_ACCEL_MM_S2,
    &KALMAN_RATE_HZ,
    &PROCESS_ACCEL_DEG_S2,
    &MEASUREMENT_STD_MM,
    &MEASUREMENT_STD_DEG,
    &CALIBRATION_SCALE,
    &MESH_MM_DEG,
    &RESTART_RADIUS_MM,
    &MESH_EXPANSION,
    &MIN_REL_DECREASE,
];

/// Checks every value of `layout` against its range, in the user's units; the error names the
/// field as the layout file does (`frequency_hz`, `sensor: radius_mm`, `coil 3: x_mm`).
pub fn check_layout(layout: &Layout) -> Result<()> {
    FREQUENCY_HZ.check_field("frequency_hz", layout.frequency_hz)?;
    let s = &layout.sensor;
    SENSOR_RADIUS_MM.check_field("sensor: radius_mm", s.radius_m * 1e3)?;
    SENSOR_TURNS.check_field("sensor: turns", s.turns)?;
    CORE_PERMEABILITY.check_field("sensor: core_permeability", s.core_permeability)?;
    AMPLIFIER_GAIN.check_field("sensor: amplifier_gain", s.amplifier_gain)?;
    for (i, c) in layout.coils.iter().enumerate() {
        check_coil(i, c)?;
    }
    Ok(())
}

/// Checks the values of coil `i` (0-based) of `layout`.
pub fn check_coil(i: usize, c: &super::layout::TransmitterCoil) -> Result<()> {
    let k = i + 1;
    let p = c.position * 1e3;
    POSITION_MM.check_field(format!("coil {k}: x_mm"), p.x)?;
    POSITION_MM.check_field(format!("coil {k}: y_mm"), p.y)?;
    POSITION_MM.check_field(format!("coil {k}: z_mm"), p.z)?;
    ANGLE_DEG.check_field(format!("coil {k}: phi_deg"), c.phi.to_degrees())?;
    ANGLE_DEG.check_field(format!("coil {k}: theta_deg"), c.theta.to_degrees())?;
    TRANSMITTER_RADIUS_MM.check_field(format!("coil {k}: radius_mm"), c.radius_m * 1e3)?;
    TRANSMITTER_HEIGHT_MM.check_field(format!("coil {k}: height_mm"), c.height_m * 1e3)?;
    TRANSMITTER_TURNS.check_field(format!("coil {k}: turns"), c.turns)?;
    CURRENT_A.check_field(format!("coil {k}: current_a"), c.current_a)?;
    Ok(())
}

/// The README table of the ranges (markdown), generated from [`ALL`]; a test keeps the README's
/// copy equal to it.
pub fn markdown_table() -> String {
    let mut out = String::from("| parameter | valid range | what |\n| --- | --- | --- |\n");
    for r in ALL {
        out += &format!("| `{}` | {} | {} |\n", r.name, r.describe(), r.what);
    }
    out
}
