//! The simulated measurement of a tracker: the true system's voltages at a pose, as its
//! electronics deliver them to the pose solver.
//!
//! 1. The clean complex voltages `Ũ_i`: eq. 3 from the layout's [`ForwardModel`], with the
//!    distorters of the layout added by [`DistortedModel`] (in-phase and quadrature parts).
//! 2. The noise, one of
//!    - the paper's white Gaussian noise per amplitude ([`NoiseModel`], the default): σ on each
//!      in-phase amplitude, then σ on each quadrature amplitude, from the same stream (so the
//!      in-phase noise is the paper's draw whether or not the quadrature is used);
//!    - the layout's measurement chain (`[electronics]`, [`MeasurementChain`]): the signal
//!      sampled with its noise, ADC and mains, and demodulated. The chain replaces the AWGN; with
//!      [`NoiseModel::None`] the measurement is noise-free (the chain is bypassed).
//!
//! A 6-DOF sensor (several coils at a fixed pose to each other, [`SensorCoilPlacement`]) is
//! measured coil by coil ([`MeasurementSimulator::measure6_with`]): coil c's channels are those of
//! a 5-DOF coil at its world position and axis, coil-major (`C·N` channels); the AWGN is drawn
//! over all `C·N` in-phase amplitudes and then all quadrature ones from the sample's stream (the
//! in-phase draw that of [`NoiseModel::apply_indexed`] over the `C·N` values), and with a chain
//! each sensor coil is its own receive channel, sampled and demodulated coil after coil from the
//! same stream.
//!
//! The solver fits the in-phase amplitudes with the tracker's own model: the undistorted,
//! noise-free [`ForwardModel`] of the same layout. Sample `index` of a run draws its noise from
//! its own stream ([`NoiseModel::stream`]), so runs are repeatable for a seed whatever the thread
//! count.

use super::distorted_model::DistortedModel;
use super::error::{Result, SimError};
use super::forward_model::ForwardModel;
use super::layout::Layout;
use super::measurement_chain::{ChainScratch, MeasurementChain};
use super::noise::NoiseModel;
use super::pose::Pose;
use super::pose6::Pose6;
use super::sensor_coils::SensorCoilPlacement;
use glam::DVec3;

/// The noise model that turns a layout's measurement chain on (with a chain, any level other
/// than [`NoiseModel::None`] means "the chain's own noise"; the level itself is not used).
pub const CHAIN_NOISE: NoiseModel = NoiseModel::Dbw(0.0);

/// The noise of a run: `requested` (the `--noise-dbw`/`--no-noise` choice, `None` when neither was
/// given) against the layout's chain. With `[electronics]`: [`CHAIN_NOISE`], or no noise when
/// `requested` is `Some(NoiseModel::None)`; an explicit level is an error (the chain sets the
/// noise). Without: `requested`, else `default`.
pub fn noise_for_layout(
    layout: &Layout,
    requested: Option<NoiseModel>,
    default: NoiseModel,
) -> Result<NoiseModel> {
    match (layout.electronics.is_some(), requested) {
        (true, Some(NoiseModel::None)) => Ok(NoiseModel::None),
        (true, Some(NoiseModel::Dbw(_))) => Err(SimError::invalid(
            "--noise-dbw",
            "the layout's [electronics] sets the noise (its measurement chain); drop --noise-dbw or use --no-noise",
        )),
        (true, None) => Ok(CHAIN_NOISE),
        (false, r) => Ok(r.unwrap_or(default)),
    }
}

/// One simulated measurement and its scratch space.
#[derive(Clone, Debug, Default)]
pub struct Measured {
    /// In-phase amplitude per channel (V): what the solver fits.
    pub in_phase: Vec<f64>,
    /// Quadrature amplitude per channel (V), reported only.
    pub quadrature: Vec<f64>,
    scratch: ChainScratch,
}

impl Measured {
    /// Zeroed buffers for `n` channels.
    pub fn zeros(n: usize) -> Self {
        Self {
            in_phase: vec![0.0; n],
            quadrature: vec![0.0; n],
            scratch: ChainScratch::default(),
        }
    }

    /// `√(Σ q_i²)`, volts: the magnitude of the quadrature part.
    pub fn quadrature_norm_v(&self) -> f64 {
        self.quadrature.iter().map(|q| q * q).sum::<f64>().sqrt()
    }
}

#[derive(Clone, Debug)]
enum Truth {
    Plain(ForwardModel),
    Distorted(DistortedModel),
}

/// The true system of a layout and its noise.
#[derive(Clone, Debug)]
pub struct MeasurementSimulator {
    truth: Truth,
    chain: Option<MeasurementChain>,
    /// The white Gaussian noise per amplitude (without a chain), or `None` for noise-free.
    pub noise: NoiseModel,
    /// Seed of the noise streams.
    pub seed: u64,
}

impl MeasurementSimulator {
    /// The measurement of `layout` (with its distorters and chain) with `noise` under `seed`.
    pub fn new(layout: &Layout, noise: NoiseModel, seed: u64) -> Result<Self> {
        let truth = if layout.distorters.is_empty() {
            Truth::Plain(ForwardModel::new(layout)?)
        } else {
            Truth::Distorted(DistortedModel::new(layout)?)
        };
        let chain = MeasurementChain::new(layout)?;
        Ok(Self {
            truth,
            chain,
            noise,
            seed,
        })
    }

    /// Number of channels.
    pub fn n_coils(&self) -> usize {
        match &self.truth {
            Truth::Plain(m) => m.n_coils(),
            Truth::Distorted(m) => m.n_coils(),
        }
    }

    /// Whether the layout has distorters.
    pub fn is_distorted(&self) -> bool {
        matches!(self.truth, Truth::Distorted(_))
    }

    /// The chain in use: the layout's, unless the noise is off.
    pub fn chain(&self) -> Option<&MeasurementChain> {
        self.chain
            .as_ref()
            .filter(|_| self.noise != NoiseModel::None)
    }

    /// The white-noise standard deviation of each amplitude (V): the chain's prediction
    /// `σ √(2/N)` or the AWGN σ.
    pub fn amplitude_sigma_v(&self) -> f64 {
        match self.chain() {
            Some(c) => c.amplitude_sigma_v(),
            None => self.noise.sigma_v(),
        }
    }

    /// The noise scale of the solver's convergence test (V): with a chain, its white noise with
    /// quantisation and mains ([`MeasurementChain::solver_sigma_v`]).
    pub fn solver_sigma_v(&self) -> f64 {
        match self.chain() {
            Some(c) => c.solver_sigma_v(),
            None => self.noise.sigma_v(),
        }
    }

    /// The AWGN level (dBW) of the amplitude noise: the noise model's, or with a chain the level
    /// whose σ equals the chain's white-noise prediction, `20 log10 σ_amp`. `None`: noise-free.
    pub fn noise_dbw(&self) -> Option<f64> {
        match self.chain() {
            Some(c) if c.amplitude_sigma_v() > 0.0 => Some(20.0 * c.amplitude_sigma_v().log10()),
            Some(_) => None,
            None => self.noise.dbw(),
        }
    }

    /// `{"update_rate_hz", "amplitude_sigma_v"}` of the chain in use, for JSON summaries.
    pub fn electronics_json(&self) -> Option<serde_json::Value> {
        self.chain().map(|c| {
            serde_json::json!({
                "update_rate_hz": c.update_rate_hz(),
                "amplitude_sigma_v": c.amplitude_sigma_v(),
            })
        })
    }

    /// The noise-free measurement at `pose` into `out`.
    pub fn clean(&self, pose: &Pose, out: &mut Measured) -> Result<()> {
        self.clean_at(pose.position, pose.axis(), out)
    }

    /// The noise-free measurement of a coil at `position` (m) with unit `axis` into `out`.
    pub fn clean_at(&self, position: DVec3, axis: DVec3, out: &mut Measured) -> Result<()> {
        let n = self.n_coils();
        out.in_phase.resize(n, 0.0);
        out.quadrature.resize(n, 0.0);
        match &self.truth {
            Truth::Plain(m) => {
                m.voltages_at(position, axis, &mut out.in_phase)?;
                out.quadrature.iter_mut().for_each(|q| *q = 0.0);
                Ok(())
            }
            Truth::Distorted(m) => {
                m.voltages_at(position, axis, &mut out.in_phase, &mut out.quadrature)
            }
        }
    }

    /// [`Self::measure_in_phase`] of a sensor at `position` (m) with unit `axis`, for callers that
    /// hold the axis rather than its angles (the stream): the plain model's `voltages_at` with
    /// [`NoiseModel::apply_indexed`], without allocating, where the layout has no distorters and
    /// no chain is in use; [`Self::clean_at`] and the sample's noise otherwise.
    pub fn measure_at_in_phase(
        &self,
        noise: NoiseModel,
        seed: u64,
        position: DVec3,
        axis: DVec3,
        index: u64,
        u: &mut [f64],
    ) -> Result<()> {
        match &self.truth {
            Truth::Plain(m) if self.chain.is_none() || noise == NoiseModel::None => {
                m.voltages_at(position, axis, u)
                    .map_err(|e| at_pose(e, index))?;
                noise.apply_indexed(u, seed, index);
                Ok(())
            }
            _ => {
                let mut out = Measured::zeros(u.len());
                self.clean_at(position, axis, &mut out)
                    .map_err(|e| at_pose(e, index))?;
                self.add_noise(noise, seed, index, &mut out)?;
                u.copy_from_slice(&out.in_phase);
                Ok(())
            }
        }
    }

    /// Sample `index` of the run at `pose` into `out`, with this simulator's noise and seed.
    pub fn measure(&self, pose: &Pose, index: u64, out: &mut Measured) -> Result<()> {
        self.measure_with(self.noise, self.seed, pose, index, out)
    }

    /// The in-phase part of [`Self::measure_with`] into `u` (one value per channel), the same
    /// numbers: without allocating when the layout has no distorters and no chain is in use (the
    /// sweeps' common case), through a [`Measured`] otherwise.
    #[inline]
    pub fn measure_in_phase(
        &self,
        noise: NoiseModel,
        seed: u64,
        pose: &Pose,
        index: u64,
        u: &mut [f64],
    ) -> Result<()> {
        self.measure_at_in_phase(noise, seed, pose.position, pose.axis(), index, u)
    }

    /// Sample `index` at `pose` with the given noise model and seed (a chain, if any, is used
    /// unless `noise` is `None`). A pose on a coil centre is [`SimError::PoseOnCoil`] with
    /// `pose = index`.
    pub fn measure_with(
        &self,
        noise: NoiseModel,
        seed: u64,
        pose: &Pose,
        index: u64,
        out: &mut Measured,
    ) -> Result<()> {
        self.clean(pose, out).map_err(|e| at_pose(e, index))?;
        self.add_noise(noise, seed, index, out)
    }

    /// The noise of sample `index` on the clean amplitudes of `out` (one receive channel of
    /// [`Self::n_coils`] amplitudes, or a 6-DOF sensor's coil after coil): the AWGN over all
    /// in-phase amplitudes, then all quadrature ones, or the chain (unless `noise` is `None`) on
    /// each receive channel in turn, from the one stream of the sample.
    fn add_noise(
        &self,
        noise: NoiseModel,
        seed: u64,
        index: u64,
        out: &mut Measured,
    ) -> Result<()> {
        if noise == NoiseModel::None {
            return Ok(());
        }
        let mut rng = NoiseModel::stream(seed, index);
        match &self.chain {
            Some(c) => {
                let n = self.n_coils();
                let channels = out
                    .in_phase
                    .chunks_exact_mut(n)
                    .zip(out.quadrature.chunks_exact_mut(n));
                for (u, q) in channels {
                    c.apply(u, q, &mut rng, &mut out.scratch)?;
                }
                Ok(())
            }
            None => {
                noise.apply(&mut out.in_phase, &mut rng);
                noise.apply(&mut out.quadrature, &mut rng);
                Ok(())
            }
        }
    }

    /// The noise-free measurement of a 6-DOF sensor with `coils` at `pose` into `out`: `C·N`
    /// channels, coil-major, coil c's those of a 5-DOF coil at its world position and axis
    /// ([`Pose6::coil_in_world`]; module documentation).
    pub fn clean6(
        &self,
        coils: &[SensorCoilPlacement],
        pose: &Pose6,
        out: &mut Measured,
    ) -> Result<()> {
        let n = self.n_coils();
        out.in_phase.resize(n * coils.len(), 0.0);
        out.quadrature.resize(n * coils.len(), 0.0);
        let blocks = out
            .in_phase
            .chunks_exact_mut(n)
            .zip(out.quadrature.chunks_exact_mut(n));
        for (coil, (u, q)) in coils.iter().zip(blocks) {
            let (p, a) = pose.coil_in_world(coil);
            match &self.truth {
                Truth::Plain(m) => {
                    m.voltages_at(p, a, u)?;
                    q.fill(0.0);
                }
                Truth::Distorted(m) => m.voltages_at(p, a, u, q)?,
            }
        }
        Ok(())
    }

    /// Sample `index` of a 6-DOF sensor with `coils` at `pose` into `out` (`C·N` channels,
    /// coil-major) with the given noise model and seed: the AWGN over all in-phase amplitudes, then
    /// all quadrature ones, or the chain (unless `noise` is `None`) on each sensor coil's channels
    /// in turn, from the one stream of the sample (module documentation). A sensor coil on a
    /// transmitter's centre is [`SimError::PoseOnCoil`] with `pose = index`.
    pub fn measure6_with(
        &self,
        noise: NoiseModel,
        seed: u64,
        coils: &[SensorCoilPlacement],
        pose: &Pose6,
        index: u64,
        out: &mut Measured,
    ) -> Result<()> {
        self.clean6(coils, pose, out)
            .map_err(|e| at_pose(e, index))?;
        self.add_noise(noise, seed, index, out)
    }

    /// [`Self::measure6_with`] with this simulator's noise and seed.
    pub fn measure6(
        &self,
        coils: &[SensorCoilPlacement],
        pose: &Pose6,
        index: u64,
        out: &mut Measured,
    ) -> Result<()> {
        self.measure6_with(self.noise, self.seed, coils, pose, index, out)
    }

    /// The in-phase part of [`Self::measure6_with`] into `u` (`C·N` values), the same numbers:
    /// without allocating when the layout has no distorters and no chain is in use (then those of
    /// [`super::pose6_solver::voltages6`] with [`NoiseModel::apply_indexed`]), through a
    /// [`Measured`] otherwise.
    pub fn measure6_in_phase(
        &self,
        noise: NoiseModel,
        seed: u64,
        coils: &[SensorCoilPlacement],
        pose: &Pose6,
        index: u64,
        u: &mut [f64],
    ) -> Result<()> {
        match &self.truth {
            Truth::Plain(m) if self.chain.is_none() || noise == NoiseModel::None => {
                super::pose6_solver::voltages6(m, coils, pose, u).map_err(|e| at_pose(e, index))?;
                noise.apply_indexed(u, seed, index);
                Ok(())
            }
            _ => {
                let mut m = Measured::zeros(u.len());
                self.measure6_with(noise, seed, coils, pose, index, &mut m)?;
                u.copy_from_slice(&m.in_phase);
                Ok(())
            }
        }
    }
}

/// `e` with the index of the sample as its pose, where it is a pose on a coil.
fn at_pose(e: SimError, index: u64) -> SimError {
    match e {
        SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil {
            pose: index as usize,
            coil,
        },
        other => other,
    }
}
