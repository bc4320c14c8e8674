//! emtsim — a simulator and workbench for 5-DOF electromagnetic tracking systems, after
//! Li, Hansen and Rose, "A Simulator for Advanced Analysis of a 5-DOF EM Tracking Systems in use
//! for Image-guided Surgery".
//!
//! - [`sim`]: the headless physics core (no GUI dependency): forward model, pose solver, test
//!   volumes, error measures, accuracy sweeps, file formats.
//! - [`experiments`]: the paper's calibration, Kalman filtering, layout optimisation and
//!   Cramér–Rao bounds (headless, step-wise).
//! - [`cli`]: the command line that runs every experiment headless.
//! - [`igtl`]: OpenIGTLink messages and the virtual tracker of `emtsim stream`.
//! - [`figures`]: PNG figures (plotters, headless) and the figures of `emtsim report`.
//! - `gui` (feature `gui`): the workbench.

// Index loops are the clearest form of the small dense linear algebra in the solvers.
#![allow(clippy::needless_range_loop)]

pub mod cli;
pub mod experiments;
pub mod figures;
pub mod igtl;
pub mod sim;

#[cfg(feature = "gui")]
pub mod gui;
