//! The paper's experiments beyond the accuracy sweep (sections 2.2, 2.3, 4.2, 4.3): calibration of
//! the transmitter poses and Kalman filtering of a tracked trajectory. Headless core: nothing here
//! depends on a GUI. Every iterative procedure advances one iteration per `step()` call so that a
//! caller can show progress and cancel between steps.

pub mod calibration;
pub mod calibration_experiment;
pub mod constant_velocity_kalman;
pub mod kalman_experiment;
pub mod rts_smoother;
