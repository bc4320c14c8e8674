//! Physical constants and the paper's default system parameters (docs/MODEL.md "Default constants"). All values SI.

/// Vacuum permeability μ0 = 4π·10⁻⁷ H/m (docs/MODEL.md; the classical value, not the 2019 SI re-measurement).
pub const MU0: f64 = 4.0e-7 * std::f64::consts::PI;

/// μ0 / 4π, the prefactor of the dipole field (eq. 1), in H/m.
pub const MU0_OVER_4PI: f64 = 1.0e-7;

/// Transmitter coil radius R_t, 15 mm.
pub const TRANSMITTER_RADIUS_M: f64 = 0.015;
/// Transmitter coil height D_t, 30 mm (used only for the spacing rule, eq. 11).
pub const TRANSMITTER_HEIGHT_M: f64 = 0.030;
/// Transmitter turns N_t (the paper's text rounds to 200).
pub const TRANSMITTER_TURNS: f64 = 207.0;

/// Driver output amplitude, 1 V.
pub const DRIVER_VOLTAGE_V: f64 = 1.0;
/// Driver gain, ×10.9.
pub const DRIVER_GAIN: f64 = 10.9;
/// Transmitter coil resistance, 14.8 Ω.
pub const TRANSMITTER_RESISTANCE_OHM: f64 = 14.8;
/// Transmitter coil inductance, 1.165 mH.
pub const TRANSMITTER_INDUCTANCE_H: f64 = 1.165e-3;

/// Excitation frequency f, 1 kHz.
pub const FREQUENCY_HZ: f64 = 1000.0;

/// Transmitter current amplitude I_t = 10.9 V / |14.8 Ω + jω·1.165 mH| at 1 kHz ≈ 0.66016 A.
pub fn transmitter_current_a() -> f64 {
    let omega = 2.0 * std::f64::consts::PI * FREQUENCY_HZ;
    let reactance = omega * TRANSMITTER_INDUCTANCE_H;
    DRIVER_VOLTAGE_V * DRIVER_GAIN
        / (TRANSMITTER_RESISTANCE_OHM * TRANSMITTER_RESISTANCE_OHM + reactance * reactance).sqrt()
}

/// Sensor coil radius R_s, 0.2832 mm.
pub const SENSOR_RADIUS_M: f64 = 0.2832e-3;
/// Sensor turns N_s.
pub const SENSOR_TURNS: f64 = 500.0;
/// Relative permeability μ_core of the sensor's ferrite core.
pub const SENSOR_CORE_PERMEABILITY: f64 = 898.4;
/// Sensor amplifier gain G = 1573.9432025625 / 10.9.
pub const SENSOR_AMPLIFIER_GAIN: f64 = 1573.9432025625 / 10.9;

/// The noise level of the paper's accuracy and Kalman experiments, −100 dBW.
pub const PAPER_NOISE_DBW: f64 = -100.0;
