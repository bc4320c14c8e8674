//! The transmitter layout: coils, sensor and excitation (paper section 2.1, Table 1).

use super::constants::*;
use super::direction::axis_from_angles;
use super::error::{Result, SimError};
use super::field_model::{CoilGeometry, FieldModel};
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
    /// Field model (README "Field models"); the paper's dipole by default.
    pub model: FieldModel,
    /// Winding geometry used by the `solenoid` and `spiral` models.
    pub geometry: CoilGeometry,
    /// Drive frequency of this coil (frequency multiplexing), Hz; `None`: the layout's f.
    pub frequency_hz: Option<f64>,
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
            model: FieldModel::Dipole,
            geometry: CoilGeometry::default(),
            frequency_hz: None,
        }
    }

    /// The magnitude of the moment of the coil's own field model (A·m²): `π N_t I_t R_t²` for the
    /// dipole, the loop and a thin solenoid, `Σ π R_l² I_t` over the turns of a thick one, and
    /// `I_t` times the track's vector area for the spiral.
    pub fn model_moment_magnitude(&self) -> f64 {
        match self.model {
            FieldModel::Dipole | FieldModel::Loop => self.moment_magnitude(),
            _ => super::coil_field::CoilField::new(self)
                .moment_local()
                .length(),
        }
    }

    /// This coil under another field model with the same moment: switching to the dipole or the
    /// loop from a model whose moment differs from `π N_t I_t R_t²` (a spiral, a thick solenoid)
    /// scales N_t so that the moments agree. Used by the model-mismatch experiment to compare
    /// models of the same coil.
    pub fn with_model(&self, model: FieldModel) -> Self {
        let mut out = self.clone();
        out.model = model;
        if matches!(model, FieldModel::Dipole | FieldModel::Loop) {
            let own = self.model_moment_magnitude();
            let base = self.moment_magnitude();
            if base > 0.0 && (own - base).abs() > 1e-12 * base {
                out.turns = self.turns * own / base;
            }
        }
        out
    }

    /// Unit axis `n_i` (eq. 2, 6).
    pub fn axis(&self) -> DVec3 {
        axis_from_angles(self.phi, self.theta)
    }

    /// Moment magnitude `π N_t I_t R_t²` in A·m² (eq. 2 without the typo factor, docs/MODEL.md).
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

/// The sensor coil (eq. 3 and docs/MODEL.md).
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
    /// signed voltage (eq. 3 with the model's (docs/MODEL.md) core and gain).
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
    /// The coils of a 6-DOF sensor in the sensor frame (`[[sensor.coil]]`); empty for a 5-DOF
    /// sensor. Each coil has the electrical parameters of [`Self::sensor`].
    pub sensor_coils: Vec<super::sensor_coils::SensorCoilPlacement>,
    /// Excitation frequency f, Hz.
    pub frequency_hz: f64,
    /// Metal near the tracker (docs/MODEL.md "Beyond the paper"); empty: none.
    pub distorters: Vec<super::distorter::Distorter>,
    /// The measurement chain (`[electronics]`); `None`: the paper's AWGN on the amplitudes.
    pub electronics: Option<super::measurement_chain::Electronics>,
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
            sensor_coils: Vec::new(),
            frequency_hz: FREQUENCY_HZ,
            distorters: Vec::new(),
            electronics: None,
        }
    }

    /// The field model of the coils for summaries (JSON `"model"`): its name when every coil
    /// has the same one, else `mixed`.
    pub fn model_name(&self) -> String {
        match self.coils.first() {
            Some(c) if self.coils.iter().all(|o| o.model == c.model) => c.model.name().into(),
            Some(_) => "mixed".into(),
            None => FieldModel::Dipole.name().into(),
        }
    }

    /// The layout with every coil under `model` (same moments, see
    /// [`TransmitterCoil::with_model`]).
    pub fn with_model(&self, model: FieldModel) -> Layout {
        let mut out = self.clone();
        for c in &mut out.coils {
            *c = c.with_model(model);
        }
        out
    }

    /// Drive frequency of coil `i` (0-based), Hz: its own `frequency_hz` or the layout's f.
    pub fn coil_frequency_hz(&self, i: usize) -> f64 {
        self.coils[i].frequency_hz.unwrap_or(self.frequency_hz)
    }

    /// Angular frequency ω = 2πf, rad/s.
    pub fn omega(&self) -> f64 {
        2.0 * PI * self.frequency_hz
    }

    /// Checks every value against its physical domain: at most [`super::size_limits::COILS`] and
    /// at least five coils, every value within its range of [`super::valid_range`], no two coil
    /// centres within 1 µm. The error names the coil (1-based) and field, in the user's units.
    pub fn validate(&self) -> Result<()> {
        self.validate_values().map_err(SimError::with_coil_index)
    }

    fn validate_values(&self) -> Result<()> {
        if self.coils.len() < 5 {
            return Err(SimError::TooFewCoils(self.coils.len()));
        }
        super::size_limits::COILS.check(self.coils.len() as u64)?;
        super::valid_range::check_layout(self)?;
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
        super::sensor_coils::SensorCoilPlacement::check_all(&self.sensor_coils)?;
        for (i, c) in self.coils.iter().enumerate() {
            let k = i + 1;
            finite(format!("coil {k}: x_mm"), c.position.x)?;
            finite(format!("coil {k}: y_mm"), c.position.y)?;
            finite(format!("coil {k}: z_mm"), c.position.z)?;
            finite(format!("coil {k}: phi_deg"), c.phi)?;
            finite(format!("coil {k}: theta_deg"), c.theta)?;
            positive(format!("coil {k}: radius_mm"), c.radius_m)?;
            positive(format!("coil {k}: height_mm"), c.height_m)?;
            positive(format!("coil {k}: turns"), c.turns)?;
            positive(format!("coil {k}: current_a"), c.current_a)?;
            super::coil_validation::validate_coil_model(k, c)?;
            if let Some(f) = c.frequency_hz {
                positive(format!("coil {k}: frequency_hz"), f)?;
            }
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
        super::distorter::validate_distorters(self).map_err(SimError::with_distorter_index)?;
        if let Some(e) = &self.electronics {
            e.validate()?;
        }
        Ok(())
    }

    /// Checks coil `i` (0-based) alone: its values against their ranges and its distance to every
    /// other coil (O(n), for a layout that differs from a validated one only in this coil).
    pub fn validate_coil(&self, i: usize) -> Result<()> {
        self.validate_coil_values(i)
            .map_err(SimError::with_coil_index)
    }

    fn validate_coil_values(&self, i: usize) -> Result<()> {
        let c = self.coils.get(i).ok_or_else(|| {
            SimError::invalid("coil", format!("{} is not a coil of the layout", i + 1))
        })?;
        super::valid_range::check_coil(i, c)?;
        for (j, other) in self.coils.iter().enumerate() {
            if j != i && c.position.distance(other.position) < super::dipole::MIN_DISTANCE_M {
                return Err(SimError::CoincidentCoils(i.min(j) + 1, i.max(j) + 1));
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
