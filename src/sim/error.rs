//! Errors of the physics core. Every variant names what is wrong in words a user can act on; file
//! errors carry the path, line and field.

use std::path::PathBuf;

/// An error of the simulation core.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A layout or parameter value is outside its physical domain.
    #[error("{field}: {reason}")]
    InvalidValue {
        /// The field, e.g. `coil 3: radius_mm`.
        field: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// A layout needs at least five transmitters to determine the five pose unknowns (eq. 4).
    #[error(
        "the layout has {0} transmitter coils; at least 5 are needed to solve the 5 pose unknowns"
    )]
    TooFewCoils(usize),
    /// Two transmitter centres coincide.
    #[error("coil {0} and coil {1} are at the same place")]
    CoincidentCoils(usize, usize),
    /// The field point is at a coil centre, where the dipole field (eq. 1) is singular, or, for the
    /// other field models, within 1 µm of one of the coil's filaments.
    #[error(
        "pose {pose} is on coil {coil} (at its centre for the dipole model, within 1 um of a filament otherwise), where the field is singular"
    )]
    PoseOnCoil {
        /// Index of the pose (0-based).
        pose: usize,
        /// Index of the coil (1-based, as shown to users).
        coil: usize,
    },
    /// A file could not be read or parsed.
    #[error("{}:{line}: {field}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The 1-based line (0 when the whole file is concerned).
        line: usize,
        /// The field or column.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// An input/output error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Two inputs disagree in size (e.g. voltages and poses).
    #[error("{0}")]
    Mismatch(String),
    /// The run was cancelled between steps.
    #[error("cancelled")]
    Cancelled,
}

impl SimError {
    /// Shorthand for [`SimError::InvalidValue`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SimError::InvalidValue {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Result type of the core.
pub type Result<T> = std::result::Result<T, SimError>;
