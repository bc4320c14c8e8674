//! The transmitter layout: coils, sensor and excitation (paper section 2.1, Table 1).

use super::constants::*;
use super::direction::axis_from_angles;
use super::error::{Result, SimError};
use glam::DVec3;
use std::f64::consts::PI;

/// One transmitter coil. SI units; angles in radians.
#[derive(Clone, Debug, PartialEq)]
pub struct TransmitterCoil {
    /// Coil centre r_i, metres.
    pub position: DVec3,
    /// Yaw Φ_i, radians.
    pub phi: f64,
    /// Pitch Θ_i, radians.
    pub theta: f64,
    /// Coil radius R_t, metres.
    pub radius_m: f64,
    /// Coil height D_t, metres (only for the spacing rule, eq. 11, and drawing).
    pub height_m: f64,
    /// Number of turns N_t.
    pub turns: f64,
    /// Current amplitude I_t, amperes.
    pub current_a: f64,
}

impl TransmitterCoil {
    /// A coil with the paper's default parameters at `position` (m) with axis angles (rad).
    pub fn with_defaults(position: DVec3, phi: f64, theta: f64) -> Self {
        Self {
            position,
            phi,
            theta,
            radius_m: TRANSMITTER_RADIUS_M,
            height_m: TRANSMITTER_HEIGHT_M,
            turns: TRANSMITTER_TURNS,
            current_a: transmitter_current_a(),
        }
    }

    /// Unit axis `n_i` (eq. 2, 6).
    pub fn axis(&self) -> DVec3 {
        axis_from_angles(self.phi, self.theta)
    }

    /// Moment magnitude `π N_t I_t R_t²` in A·m² (eq. 2 without the typo factor, SPEC).
    pub fn moment_magnitude(&self) -> f64 {
        PI * self.turns * self.current_a * self.radius_m * self.radius_m
    }

    /// Dipole moment vector `m_i` in A·m² (eq. 2).
    pub fn moment(&self) -> DVec3 {
        self.axis() * self.moment_magnitude()
    }

    /// The minimum centre spacing `L_min = √(R_t² + (D_t/2)²)` of eq. 11, metres.
    pub fn min_spacing_m(&self) -> f64 {
        (self.radius_m * self.radius_m + 0.25 * self.height_m * self.height_m).sqrt()
    }
}

/// The sensor coil (eq. 3 and SPEC).
#[derive(Clone, Debug, PartialEq)]
pub struct SensorCoil {
    /// Radius R_s, metres.
    pub radius_m: f64,
    /// Turns N_s.
    pub turns: f64,
    /// Relative permeability of the core μ_core.
    pub core_permeability: f64,
    /// Amplifier gain G.
    pub amplifier_gain: f64,
}

impl Default for SensorCoil {
    fn default() -> Self {
        Self {
            radius_m: SENSOR_RADIUS_M,
            turns: SENSOR_TURNS,
            core_permeability: SENSOR_CORE_PERMEABILITY,
            amplifier_gain: SENSOR_AMPLIFIER_GAIN,
        }
    }
}

impl SensorCoil {
    /// Cross-section `A_s = π R_s²`, m².
    pub fn area_m2(&self) -> f64 {
        PI * self.radius_m * self.radius_m
    }

    /// The factor `−ω μ_core N_s A_s G` (V per T) that turns `B·n_s` into the amplified
    /// signed voltage (eq. 3 with SPEC's core and gain).
    pub fn volts_per_tesla(&self, frequency_hz: f64) -> f64 {
        -2.0 * PI
            * frequency_hz
            * self.core_permeability
            * self.turns
            * self.area_m2()
            * self.amplifier_gain
    }
}

/// A complete system: transmitters, sensor, excitation frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Short name, e.g. `b`.
    pub name: String,
    /// One line describing the arrangement.
    pub description: String,
    /// The transmitter coils, in channel order.
    pub coils: Vec<TransmitterCoil>,
    /// The sensor coil.
    pub sensor: SensorCoil,
    /// Excitation frequency f, Hz.
    pub frequency_hz: f64,
}

impl Layout {
    /// A layout with default sensor and frequency from `(x, y, z, φ, θ)` rows in mm and degrees.
    pub fn from_rows_mm_deg(name: &str, description: &str, rows: &[[f64; 5]]) -> Self {
        let coils = rows
            .iter()
            .map(|r| {
                TransmitterCoil::with_defaults(
                    DVec3::new(r[0], r[1], r[2]) * 1e-3,
                    r[3].to_radians(),
                    r[4].to_radians(),
                )
            })
            .collect();
        Self {
            name: name.into(),
            description: description.into(),
            coils,
            sensor: SensorCoil::default(),
            frequency_hz: FREQUENCY_HZ,
        }
    }

    /// Angular frequency ω = 2πf, rad/s.
    pub fn omega(&self) -> f64 {
        2.0 * PI * self.frequency_hz
    }

    /// Checks every value against its physical domain: finite numbers, positive sizes, at least
    /// five coils, no two coil centres within 1 µm. The error names the coil (1-based) and field.
    pub fn validate(&self) -> Result<()> {
        if self.coils.len() < 5 {
            return Err(SimError::TooFewCoils(self.coils.len()));
        }
        let positive = |field: String, v: f64| -> Result<()> {
            if !v.is_finite() {
                Err(SimError::invalid(
                    field,
                    format!("{v} is not a finite number"),
                ))
            } else if v <= 0.0 {
                Err(SimError::invalid(field, format!("{v} must be positive")))
            } else {
                Ok(())
            }
        };
        let finite = |field: String, v: f64| -> Result<()> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SimError::invalid(
                    field,
                    format!("{v} is not a finite number"),
                ))
            }
        };
        positive("frequency_hz".into(), self.frequency_hz)?;
        positive("sensor: radius_mm".into(), self.sensor.radius_m)?;
        positive("sensor: turns".into(), self.sensor.turns)?;
        positive(
            "sensor: core_permeability".into(),
            self.sensor.core_permeability,
        )?;
        positive("sensor: amplifier_gain".into(), self.sensor.amplifier_gain)?;
        for (i, c) in self.coils.iter().enumerate() {
            // A coil's error carries its index (SimError::InvalidCoilValue).
            let in_coil = |e: SimError| match e {
                SimError::InvalidValue { field, reason } => SimError::InvalidCoilValue {
                    coil: i + 1,
                    field,
                    reason,
                },
                other => other,
            };
            let check = || -> Result<()> {
                finite("x_mm".into(), c.position.x)?;
                finite("y_mm".into(), c.position.y)?;
                finite("z_mm".into(), c.position.z)?;
                finite("phi_deg".into(), c.phi)?;
                finite("theta_deg".into(), c.theta)?;
                positive("radius_mm".into(), c.radius_m)?;
                positive("height_mm".into(), c.height_m)?;
                positive("turns".into(), c.turns)?;
                positive("current_a".into(), c.current_a)
            };
            check().map_err(in_coil)?;
        }
        for i in 0..self.coils.len() {
            for j in i + 1..self.coils.len() {
                if self.coils[i].position.distance(self.coils[j].position)
                    < super::dipole::MIN_DISTANCE_M
                {
                    return Err(SimError::CoincidentCoils(i + 1, j + 1));
                }
            }
        }
        Ok(())
    }

    /// The layout with each coil shifted by `shifts[i] = [Δx, Δy, Δz (m), Δφ, Δθ (rad)]`
    /// (eqs. 5, 6, 10).
    pub fn shifted(&self, shifts: &[[f64; 5]]) -> Layout {
        let mut out = self.clone();
        for (c, s) in out.coils.iter_mut().zip(shifts) {
            c.position += DVec3::new(s[0], s[1], s[2]);
            c.phi += s[3];
            c.theta += s[4];
        }
        out
    }
}
