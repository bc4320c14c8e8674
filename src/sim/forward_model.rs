//! The forward model: induced sensor voltages for every transmitter (paper eqs. 1–3, docs/MODEL.md).
//!
//! `U_i = −ω μ_core N_s A_s G · (B_i(x) · n_s)` with the dipole field `B_i` of eq. 1 and the moment
//! `m_i = π N_t I_t R_t² n_i` of eq. 2. All constants are folded into one scaled moment per coil,
//! `k_i = −ω μ_core N_s A_s G · μ0/4π · m_i` (V·m³), so that
//! `U_i = 3 (n·d)(k_i·d)/|d|⁵ − (n·k_i)/|d|³`, `d = x − r_i`.
//!
//! Voltages are signed amplitudes (synchronous demodulation), so `n` and `−n` differ in sign.
//! The model is singular at a coil centre; every function returns
//! [`SimError::PoseOnCoil`] there.
//!
//! Coils whose [`FieldModel`] is not the dipole (README "Field models") are evaluated per channel
//! by their [`CoilField`]: `U_i = −ω μ_core N_s A_s G (B_i(x) · n_s)` with the model's exact field
//! and its analytic gradient; such a model is singular on its filaments ([`SimError::PoseOnCoil`]
//! within 1 µm of one). The dipole channels keep the closed form above.

use super::coil_field::CoilField;
use super::constants::MU0_OVER_4PI;
use super::dipole::MIN_DISTANCE_M;
use super::dipole_lanes::DipoleLanes;
use super::direction::{axis_derivatives, axis_from_angles};
use super::error::{Result, SimError};
use super::field_model::FieldModel;
use super::layout::Layout;
use super::loop_channel_lanes::LoopChannelLanes;
use super::pose::Pose;
use glam::DVec3;
use std::sync::Arc;

/// One transmitter channel, precomputed.
#[derive(Clone, Debug)]
struct Channel {
    centre: DVec3,
    /// Scaled moment `k_i` (V·m³).
    k: DVec3,
    /// |k_i|, for the coil-angle derivatives.
    k_norm: f64,
    phi: f64,
    theta: f64,
    /// The coil's field model when it is not the dipole.
    field: Option<Arc<CoilField>>,
    /// `−ω_i μ_core N_s A_s G` at this coil's own frequency, V/T.
    volts_per_tesla: f64,
}

/// Precomputed forward model of a [`Layout`]; cheap to evaluate (a few ns per channel).
#[derive(Clone, Debug)]
pub struct ForwardModel {
    channels: Vec<Channel>,
    volts_per_tesla: f64,
    /// The channels four at a time, when every one is a dipole and the CPU has AVX2
    /// ([`DipoleLanes`]; the same bits as the loop over the channels).
    lanes: Option<DipoleLanes>,
    /// The channels four at a time when every one is a loop ([`LoopChannelLanes`]; the same
    /// bits as the loop over the channels).
    loop_lanes: Option<LoopChannelLanes>,
    /// When some coil has an exact field model: the same coils as dipoles (their moments), whose
    /// curvature the solver's geodesic acceleration uses ([`Self::curvature_surrogate`]).
    surrogate: Option<Box<ForwardModel>>,
}

/// Per-channel derivatives of the voltage at one field point.
#[derive(Clone, Copy, Debug, Default)]
pub struct ChannelDerivatives {
    /// `U_i`, volts.
    pub voltage: f64,
    /// `∂U_i/∂x` (V/m), the gradient with respect to the sensor position.
    pub d_position: DVec3,
    /// `∂U_i/∂n` (V), the derivative with respect to the sensor axis vector (U is linear in n:
    /// this is the channel's scaled field `−ω μ_core N_s A_s G · B_i`).
    pub d_axis: DVec3,
}

impl ChannelDerivatives {
    /// The Jacobian row of this channel in the tangent parametrisation of the pose used by the
    /// solver and the Cramér–Rao bound: `(∂U/∂x, ∂U/∂y, ∂U/∂z, ∂U/∂a, ∂U/∂b)` where the axis moves
    /// as `n + a e1 + b e2` (`e1`, `e2` from [`super::direction::tangent_basis`]).
    #[inline]
    pub fn tangent_row(&self, e1: DVec3, e2: DVec3) -> [f64; 5] {
        let p = self.d_position;
        [p.x, p.y, p.z, self.d_axis.dot(e1), self.d_axis.dot(e2)]
    }
}

impl ForwardModel {
    /// Builds the model of a validated layout.
    pub fn new(layout: &Layout) -> Result<Self> {
        layout.validate()?;
        Ok(Self::build(layout))
    }

    /// The model of `layout`, which differs from an already validated layout only in coil
    /// `coil`: only that coil is checked ([`Layout::validate_coil`], O(n) rather than the O(n²)
    /// of a full validation), for solvers that try one coil's moves many times.
    pub fn for_moved_coil(layout: &Layout, coil: usize) -> Result<Self> {
        layout.validate_coil(coil)?;
        Ok(Self::build(layout))
    }

    fn build(layout: &Layout) -> Self {
        let volts_per_tesla = layout.sensor.volts_per_tesla(layout.frequency_hz);
        let channels = layout
            .coils
            .iter()
            .enumerate()
            .map(|(i, c)| {
                // Each coil's voltage scales with its own ω (frequency multiplexing).
                let vpt_i = layout.sensor.volts_per_tesla(layout.coil_frequency_hz(i));
                let scale = vpt_i * MU0_OVER_4PI;
                let k = c.moment() * scale;
                Channel {
                    centre: c.position,
                    k,
                    k_norm: c.moment_magnitude() * scale,
                    phi: c.phi,
                    theta: c.theta,
                    field: (c.model != FieldModel::Dipole).then(|| Arc::new(CoilField::new(c))),
                    volts_per_tesla: vpt_i,
                }
            })
            .collect::<Vec<Channel>>();
        let surrogate = channels.iter().any(|c| c.field.is_some()).then(|| {
            // Each coil as the dipole its exact field tends to far away: the model's own moment
            // (a spiral's vector area, a thick solenoid's turns), not `π N_t I_t R_t²`.
            let dipoles = channels
                .iter()
                .map(|c| Channel {
                    k: c.field
                        .as_ref()
                        .map_or(c.k, |f| f.moment() * (c.volts_per_tesla * MU0_OVER_4PI)),
                    field: None,
                    ..c.clone()
                })
                .collect();
            Box::new(Self::of_channels(dipoles, volts_per_tesla, None))
        });
        Self::of_channels(channels, volts_per_tesla, surrogate)
    }

    fn of_channels(
        channels: Vec<Channel>,
        volts_per_tesla: f64,
        surrogate: Option<Box<ForwardModel>>,
    ) -> Self {
        let lanes = channels
            .iter()
            .all(|c| c.field.is_none())
            .then(|| DipoleLanes::new(channels.iter().map(|c| (c.centre, c.k))))
            .flatten();
        let loop_lanes = LoopChannelLanes::new(
            channels
                .iter()
                .map(|c| (c.field.as_deref(), c.volts_per_tesla)),
        );
        Self {
            channels,
            volts_per_tesla,
            lanes,
            loop_lanes,
            surrogate,
        }
    }

    /// The layout's coils as point dipoles of their models' own moments ([`CoilField::moment`]),
    /// when some coil has an exact field model (`None` for an all-dipole model, and for a model
    /// with a plane's image channels, which no coil of the layout describes). Its voltages differ
    /// from the exact ones by the dipole's model error, which falls as (R/d)² (README "Field
    /// models"); the pose solver takes from it only the curvature of its geodesic acceleration,
    /// where that error matters little, at a few per cent of an exact evaluation's cost.
    pub fn curvature_surrogate(&self) -> Option<&ForwardModel> {
        self.surrogate.as_deref()
    }

    /// Whether the channels are evaluated four at a time ([`DipoleLanes`]).
    #[cfg(test)]
    pub(crate) fn has_lanes(&self) -> bool {
        self.lanes.is_some()
    }

    /// Whether the channels are loops evaluated four at a time ([`LoopChannelLanes`]).
    #[cfg(test)]
    pub(crate) fn has_loop_lanes(&self) -> bool {
        self.loop_lanes.is_some()
    }

    /// The model without its [`DipoleLanes`] and [`LoopChannelLanes`], for the tests that
    /// compare them with the loop over the channels.
    #[cfg(test)]
    pub(crate) fn without_lanes(mut self) -> Self {
        self.lanes = None;
        self.loop_lanes = None;
        self
    }

    /// Replaces channel `i`'s field by `field` (a coil's exact image in a plane, which no coil of
    /// a layout describes; see [`CoilField::mirrored`]). Its voltage is then
    /// `U_i = −ω_i μ_core N_s A_s G (B(x) · n_s)` with that field.
    pub(crate) fn set_channel_field(&mut self, i: usize, field: CoilField) {
        self.channels[i].field = Some(Arc::new(field));
        self.lanes = None;
        self.loop_lanes = None;
        self.surrogate = None;
    }

    /// Whether any channel has an exact field model (`loop`, `solenoid`, `spiral`, or a plane's
    /// image): its derivatives cost about 2–2.5 field evaluations, against a few dipole ones, which
    /// is what [`super::pose_solver::PoseSolver`] weighs when it evaluates a trial step.
    pub fn has_exact_channels(&self) -> bool {
        self.channels.iter().any(|c| c.field.is_some())
    }

    /// Number of channels (transmitter coils).
    pub fn n_coils(&self) -> usize {
        self.channels.len()
    }

    /// The centre of transmitter coil `i` (0-based), metres.
    pub fn coil_centre(&self, i: usize) -> DVec3 {
        self.channels[i].centre
    }

    /// Volts per tesla of flux density along the sensor axis, `−ω μ_core N_s A_s G`, at the
    /// layout's f (a coil with its own `frequency_hz` scales by `f_i/f`).
    pub fn volts_per_tesla(&self) -> f64 {
        self.volts_per_tesla
    }

    #[inline]
    fn offset(&self, i: usize, position: DVec3) -> Result<(DVec3, f64)> {
        let d = position - self.channels[i].centre;
        let r2 = d.length_squared();
        if r2 < MIN_DISTANCE_M * MIN_DISTANCE_M || !r2.is_finite() {
            return Err(SimError::PoseOnCoil {
                pose: 0,
                coil: i + 1,
            });
        }
        Ok((d, r2))
    }

    /// Voltages (V) of all channels for a sensor at `position` (m) with unit axis `axis`.
    pub fn voltages_at(&self, position: DVec3, axis: DVec3, out: &mut [f64]) -> Result<()> {
        if let Some(lanes) = &self.lanes
            && lanes.voltages(position, axis, out)
        {
            return Ok(());
        }
        if let Some(lanes) = &self.loop_lanes
            && lanes.voltages(position, axis, out)
        {
            return Ok(());
        }
        self.each_voltage(position, axis, out, |o, u| *o = u)
    }

    /// Adds the voltages (V) of [`Self::voltages_at`] to `out`: the distorted model sums a
    /// plane's image channels into the direct ones this way, without a buffer and a second pass
    /// (benches/metal.rs `forward_plane_8ch`).
    pub fn add_voltages_at(&self, position: DVec3, axis: DVec3, out: &mut [f64]) -> Result<()> {
        self.each_voltage(position, axis, out, |o, u| *o += u)
    }

    /// Calls `put(out_i, U_i)` for every channel (eq. 3, or the channel's field model).
    #[inline(always)]
    fn each_voltage(
        &self,
        position: DVec3,
        axis: DVec3,
        out: &mut [f64],
        put: impl Fn(&mut f64, f64),
    ) -> Result<()> {
        debug_assert_eq!(out.len(), self.channels.len());
        for (i, o) in out.iter_mut().enumerate() {
            let ch = &self.channels[i];
            if let Some(f) = &ch.field {
                put(
                    o,
                    ch.volts_per_tesla * axis.dot(self.model_field(i, f, position)?),
                );
                continue;
            }
            let (d, r2) = self.offset(i, position)?;
            let inv_r2 = 1.0 / r2;
            let inv_r3 = inv_r2 * inv_r2.sqrt();
            put(
                o,
                inv_r3 * (3.0 * axis.dot(d) * ch.k.dot(d) * inv_r2 - axis.dot(ch.k)),
            );
        }
        Ok(())
    }

    /// The field of a non-dipole channel, or the error of a point on its filaments.
    #[inline]
    fn model_field(&self, i: usize, f: &CoilField, position: DVec3) -> Result<DVec3> {
        f.field(position).ok_or(SimError::PoseOnCoil {
            pose: 0,
            coil: i + 1,
        })
    }

    /// Derivatives of a non-dipole channel: `U = c B·n`, `∂U/∂n = c B`, `∂U/∂x = c (∂B/∂x)ᵀ n`.
    #[inline]
    fn model_derivatives(
        &self,
        i: usize,
        f: &CoilField,
        position: DVec3,
        axis: DVec3,
    ) -> Result<ChannelDerivatives> {
        let (b, gn) = f
            .field_and_axis_gradient(position, axis)
            .ok_or(SimError::PoseOnCoil {
                pose: 0,
                coil: i + 1,
            })?;
        let c = self.channels[i].volts_per_tesla;
        let d_axis = b * c;
        Ok(ChannelDerivatives {
            voltage: axis.dot(d_axis),
            d_position: gn * c,
            d_axis,
        })
    }

    /// The field model of every channel (`dipole`, `loop`, `solenoid`, `spiral`) in order.
    pub fn channel_models(&self) -> Vec<FieldModel> {
        self.channels
            .iter()
            .map(|c| c.field.as_ref().map_or(FieldModel::Dipole, |f| f.model()))
            .collect()
    }

    /// Voltages (V) of all channels at a pose.
    pub fn voltages(&self, pose: &Pose, out: &mut [f64]) -> Result<()> {
        self.voltages_at(pose.position, pose.axis(), out)
    }

    /// Voltages as a new vector.
    pub fn voltages_vec(&self, pose: &Pose) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n_coils()];
        self.voltages(pose, &mut out)?;
        Ok(out)
    }

    /// Scaled field `∂U_i/∂n` (V) of every channel at `position`: the voltage each channel would
    /// induce per unit of the axis vector. Equal to `−ω_i μ_core N_s A_s G · B_i` (coil i's own ω).
    pub fn axis_gradients_at(&self, position: DVec3, out: &mut [DVec3]) -> Result<()> {
        for (i, o) in out.iter_mut().enumerate() {
            let ch = &self.channels[i];
            if let Some(f) = &ch.field {
                *o = self.model_field(i, f, position)? * ch.volts_per_tesla;
                continue;
            }
            let (d, r2) = self.offset(i, position)?;
            let inv_r2 = 1.0 / r2;
            let inv_r3 = inv_r2 * inv_r2.sqrt();
            *o = inv_r3 * (3.0 * ch.k.dot(d) * inv_r2 * d - ch.k);
        }
        Ok(())
    }

    /// Voltage and its derivatives with respect to sensor position and axis vector, per channel.
    ///
    /// `∂U/∂x = 3 [n (k·d) + k (n·d) + d (n·k)]/|d|⁵ − 15 d (k·d)(n·d)/|d|⁷` (the contraction of the
    /// symmetric dipole gradient with n), `∂U/∂n = 3 d (k·d)/|d|⁵ − k/|d|³`.
    pub fn derivatives_at(
        &self,
        position: DVec3,
        axis: DVec3,
        out: &mut [ChannelDerivatives],
    ) -> Result<()> {
        if let Some(lanes) = &self.lanes
            && lanes.derivatives(position, axis, out)
        {
            return Ok(());
        }
        if let Some(lanes) = &self.loop_lanes
            && lanes.derivatives(position, axis, out)
        {
            return Ok(());
        }
        for (i, o) in out.iter_mut().enumerate() {
            if let Some(f) = &self.channels[i].field {
                *o = self.model_derivatives(i, f, position, axis)?;
                continue;
            }
            let (d, r2) = self.offset(i, position)?;
            let k = self.channels[i].k;
            let inv_r2 = 1.0 / r2;
            let inv_r3 = inv_r2 * inv_r2.sqrt();
            let inv_r5 = inv_r3 * inv_r2;
            let kd = k.dot(d);
            let nd = axis.dot(d);
            let nk = axis.dot(k);
            let d_axis = inv_r3 * (3.0 * kd * inv_r2 * d - k);
            let d_position =
                inv_r5 * (3.0 * (axis * kd + k * nd + d * nk) - d * (15.0 * kd * nd * inv_r2));
            *o = ChannelDerivatives {
                voltage: axis.dot(d_axis),
                d_position,
                d_axis,
            };
        }
        Ok(())
    }

    /// Voltages and the analytic Jacobian `∂U_i/∂(x, y, z, φ, θ)` at a pose (units V/m and V/rad).
    /// At θ = 0 or π the φ column vanishes: the yaw is undefined there.
    pub fn jacobian(&self, pose: &Pose, voltages: &mut [f64], jac: &mut [[f64; 5]]) -> Result<()> {
        let axis = axis_from_angles(pose.phi, pose.theta);
        let (n_phi, n_theta) = axis_derivatives(pose.phi, pose.theta);
        let mut buf = super::channel_buf::ChannelBuf::<ChannelDerivatives>::new(self.n_coils());
        self.derivatives_at(pose.position, axis, &mut buf)?;
        for ((u, j), c) in voltages.iter_mut().zip(jac.iter_mut()).zip(buf.iter()) {
            *u = c.voltage;
            *j = [
                c.d_position.x,
                c.d_position.y,
                c.d_position.z,
                c.d_axis.dot(n_phi),
                c.d_axis.dot(n_theta),
            ];
        }
        Ok(())
    }

    /// Derivatives of channel `coil`'s voltage with respect to that coil's own pose parameters
    /// `(X_i, Y_i, Z_i, Φ_i, Θ_i)` (V/m, V/rad): the Jacobian block of the calibration problem
    /// (eqs. 5, 6). Position: `∂U/∂r_i = −∂U/∂x`. Angles: `∂U/∂Φ_i = |k_i| (∂n_i/∂Φ_i) · ∂U/∂k`,
    /// with `∂U/∂k = 3 d (n·d)/|d|⁵ − n/|d|³`.
    ///
    /// For the other field models, from the field's gradient and a rotation of the coil:
    /// `world_from_coil = R_z(Φ) R_y(Θ)` turns with angular velocity `ω_Φ = ẑ`,
    /// `ω_Θ = (−sin Φ, cos Φ, 0)`, and `∂B/∂α = ω × B − (∂B/∂x)(ω × d)`, so
    /// `∂U/∂α = n·(ω × ∂U/∂n) − ∂U/∂x · (ω × d)`, `d = x − r_i`.
    pub fn coil_parameter_gradient(
        &self,
        coil: usize,
        position: DVec3,
        axis: DVec3,
    ) -> Result<(f64, [f64; 5])> {
        let ch = &self.channels[coil];
        if let Some(f) = &ch.field {
            let c = self.model_derivatives(coil, f, position, axis)?;
            let d = position - ch.centre;
            let (sp, cp) = ch.phi.sin_cos();
            let rate = |w: DVec3| axis.dot(w.cross(c.d_axis)) - c.d_position.dot(w.cross(d));
            let p = c.d_position;
            return Ok((
                c.voltage,
                [
                    -p.x,
                    -p.y,
                    -p.z,
                    rate(DVec3::Z),
                    rate(DVec3::new(-sp, cp, 0.0)),
                ],
            ));
        }
        let (d, r2) = self.offset(coil, position)?;
        let inv_r2 = 1.0 / r2;
        let inv_r3 = inv_r2 * inv_r2.sqrt();
        let inv_r5 = inv_r3 * inv_r2;
        let kd = ch.k.dot(d);
        let nd = axis.dot(d);
        let nk = axis.dot(ch.k);
        let d_position =
            inv_r5 * (3.0 * (axis * kd + ch.k * nd + d * nk) - d * (15.0 * kd * nd * inv_r2));
        let d_k = inv_r3 * (3.0 * nd * inv_r2 * d - axis);
        let (t_phi, t_theta) = axis_derivatives(ch.phi, ch.theta);
        let u = inv_r3 * (3.0 * nd * kd * inv_r2 - nk);
        Ok((
            u,
            [
                -d_position.x,
                -d_position.y,
                -d_position.z,
                ch.k_norm * t_phi.dot(d_k),
                ch.k_norm * t_theta.dot(d_k),
            ],
        ))
    }
}
