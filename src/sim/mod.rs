//! The headless physics core of emtsim: the paper's forward model (eqs. 1–3), the pose solver
//! (eq. 4), test volumes, error measures (eqs. 7–8) and parallel accuracy sweeps.
//!
//! Everything here is in SI units (metres, radians, volts, tesla, amperes); conversion to mm and
//! degrees happens only at the file and display boundary. Nothing in this module depends on a GUI.

pub mod accuracy_sweep;
pub mod atomic_write;
mod chain_window;
pub mod channel_buf;
pub mod coil_field;
pub mod coil_validation;
pub mod constants;
pub mod csv_fast_path;
pub mod csv_io;
pub mod csv_stream;
pub mod dipole;
mod dipole_lanes;
pub mod direction;
pub mod discrete_gauss;
pub mod distorted_model;
pub mod distorter;
pub mod distorter_file;
pub mod early_writeback;
pub mod electronics_file;
pub mod error;
pub mod error_metrics;
pub mod field_model;
pub mod fisher_inverse;
pub mod float_format;
pub mod forward_model;
pub mod global_search;
pub mod layout;
pub mod layout_file;
pub mod loop_channel_lanes;
pub mod loop_field;
mod loop_lanes;
pub mod measurement_chain;
pub mod measurement_simulator;
pub mod member_lanes;
#[cfg(target_arch = "x86_64")]
mod member_lanes_avx2;
pub mod noise;
pub mod ordered_pipeline;
pub mod pose;
pub mod pose6;
pub mod pose6_csv;
pub mod pose6_solver;
pub mod pose_solver;
pub mod presets;
pub mod rectilinear_lanes;
#[cfg(target_arch = "x86_64")]
mod rectilinear_lanes_avx2;
pub mod search_lattice;
pub mod search_scan;
pub mod segment_family;
pub mod sensor_coils;
pub mod size_limits;
pub mod solenoid;
pub mod sphere_polarizability;
pub mod spiral;
pub mod test_volume;
pub mod valid_range;
pub mod xoshiro_lanes;
pub mod ziggurat;

pub use accuracy_sweep::{AccuracySweep, PoseResult, SweepResult};
pub use error::SimError;
pub use error_metrics::{ErrorSummary, PoseErrors, Stats};
pub use field_model::{CoilGeometry, FieldModel};
pub use forward_model::ForwardModel;
pub use layout::{Layout, SensorCoil, TransmitterCoil};
pub use noise::NoiseModel;
pub use pose::Pose;
pub use pose_solver::{PoseSolver, SolveReport, SolverOptions};
pub use test_volume::TestVolume;
