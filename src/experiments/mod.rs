//! The paper's experiments beyond the accuracy sweep (issue 3), built on the core in
//! [`crate::sim`]. Headless: nothing here depends on a GUI. Every iterative procedure advances one
//! iteration per `step()` call so that a caller can show progress and cancel between steps.
//!
//! - [`calibration`], [`calibration_experiment`]: calibration of the transmitter poses (paper
//!   sections 2.2, 4.2).
//! - [`constant_velocity_kalman`], [`rts_smoother`], [`kalman_experiment`]: Kalman filtering of a
//!   tracked trajectory (sections 2.3, 4.3) and the offline smoother.
//! - [`error_state_kalman6`], [`kalman6_experiment`]: the same with a 6-DOF sensor (a
//!   multiplicative filter with a rotation-vector error on SO(3), and its smoother).
//! - [`pattern_search`]: a generic generalised pattern search (bounds, constraint callback).
//! - [`layout_objective`], [`layout_constraints`], [`layout_optimizer`]: the layout optimisation
//!   of section 3.3 (objectives F1, F2; eq. 11 and the region constraints);
//!   [`layout_objective6`]: the objectives of a 6-DOF sensor (orientation with the roll).
//! - [`crlb`]: Cramér–Rao lower bounds of the pose (beyond the paper).
//! - [`model_mismatch`]: the error of a field model against another (the dipole's own error).
//! - [`sixdof_accuracy`], [`roll_experiment`]: 6-DOF sensors (two or more coils): accuracy and
//!   the roll error against the angle between the coils.
//! - [`distortion_experiment`]: accuracy with metal against without, and its detection;
//!   [`distortion_experiment6`] the same with a 6-DOF sensor.
//! - [`accuracy_protocol`]: the standard accuracy protocol of trackers (Hummel et al. 2005);
//!   [`protocol_rotation6`]: its rotation test for 6-DOF sensors (about z and about the own axis).
//! - [`stepper`]: the one stepping interface ([`Stepper`]: one step, progress; [`Cancel`];
//!   [`run_steps`]) that the CLI and the workbench drive every iterative experiment through.

pub mod accuracy_protocol;
pub mod calibration;
pub mod calibration_experiment;
pub mod constant_velocity_kalman;
pub mod crlb;
pub mod distortion_experiment;
pub mod distortion_experiment6;
pub mod error_state_kalman6;
pub mod kalman6_experiment;
pub mod kalman_experiment;
pub mod layout_constraints;
pub mod layout_objective;
pub mod layout_objective6;
pub mod layout_optimizer;
pub mod model_mismatch;
pub mod model_mismatch6;
pub mod pattern_search;
pub mod pose_measurement;
pub mod protocol_csv;
pub mod protocol_rotation6;
pub mod roll_experiment;
pub mod rts_smoother;
pub mod sixdof_accuracy;
pub mod stepper;

pub use crlb::{Crlb6Std, CrlbStd, crlb_at, crlb_map, crlb6_map};
pub use layout_constraints::{LayoutConstraints, Region};
pub use layout_objective::{Objective, evaluate_objective};
pub use layout_optimizer::{LayoutOptimizer, OptimizerOptions, OptimizerRecord};
pub use stepper::{Cancel, Progress, Stepper, run_steps};
