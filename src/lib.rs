//! emtsim — a simulator and workbench for 5-DOF electromagnetic tracking systems, after
//! Li, Hansen and Rose, "A Simulator for Advanced Analysis of a 5-DOF EM Tracking Systems in use
//! for Image-guided Surgery".
//!
//! [`sim`] is the headless physics core (no GUI dependency); [`experiments`] holds the paper's
//! further experiments built on it (also headless).

pub mod sim;
pub mod experiments;
pub mod cli;

#[cfg(feature = "gui")]
pub mod gui;
