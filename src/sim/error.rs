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
    /// A value of one transmitter coil is outside its physical domain; `coil` says which, so a
    /// user interface can mark its row without reading the message.
    #[error("coil {coil}: {field}: {reason}")]
    InvalidCoilValue {
        /// The coil (1-based, as shown to users).
        coil: usize,
        /// The field in user units, e.g. `radius_mm`.
        field: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// A value of one distorter is outside its domain (or the distorter overlaps a coil);
    /// `distorter` says which, so a user interface can mark its row without reading the message.
    #[error("distorter {distorter}: {field}: {reason}")]
    InvalidDistorterValue {
        /// The distorter (1-based, as shown to users).
        distorter: usize,
        /// The field in user units, e.g. `radius_mm`.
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
        "pose {} is on coil {coil} (at its centre for the dipole model, within 1 um of a filament otherwise), where the field is singular",
        pose + 1
    )]
    PoseOnCoil {
        /// Index of the pose (0-based; shown 1-based).
        pose: usize,
        /// Index of the coil (1-based, as shown to users).
        coil: usize,
    },
    /// A file could not be read or parsed.
    #[error("{}", file_message(path, *line, field, reason))]
    File {
        /// The file.
        path: PathBuf,
        /// The 1-based line (0 when the whole file is concerned: then no line is shown).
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

/// `file:line: field: reason`, or `file: field: reason` without a line.
fn file_message(path: &std::path::Path, line: usize, field: &str, reason: &str) -> String {
    if line == 0 {
        format!("{}: {field}: {reason}", path.display())
    } else {
        format!("{}:{line}: {field}: {reason}", path.display())
    }
}

impl SimError {
    /// The transmitter coils (1-based) an error is about: the coil of an invalid coil value,
    /// both coils of a coincident pair, the coil a pose sits on; empty for the others.
    pub fn coils(&self) -> Vec<usize> {
        match self {
            SimError::InvalidCoilValue { coil, .. } => vec![*coil],
            SimError::CoincidentCoils(a, b) => vec![*a, *b],
            SimError::PoseOnCoil { coil, .. } => vec![*coil],
            _ => Vec::new(),
        }
    }

    /// The distorters an error names (1-based; empty for other errors).
    pub fn distorters(&self) -> Vec<usize> {
        match self {
            SimError::InvalidDistorterValue { distorter, .. } => vec![*distorter],
            _ => Vec::new(),
        }
    }

    /// This error with a per-distorter [`SimError::InvalidValue`] (field `distorter K: key`)
    /// turned into [`SimError::InvalidDistorterValue`]; the message stays the same.
    pub fn with_distorter_index(self) -> SimError {
        if let SimError::InvalidValue { field, reason } = &self
            && let Some(rest) = field.strip_prefix("distorter ")
            && let Some((k, key)) = rest.split_once(": ")
            && let Ok(distorter) = k.parse::<usize>()
        {
            return SimError::InvalidDistorterValue {
                distorter,
                field: key.to_string(),
                reason: reason.clone(),
            };
        }
        self
    }

    /// This error with a per-coil [`SimError::InvalidValue`] (field `coil K: key`) turned into
    /// [`SimError::InvalidCoilValue`], so that the coil's index travels as a number. The message
    /// stays the same.
    pub fn with_coil_index(self) -> SimError {
        if let SimError::InvalidValue { field, reason } = &self
            && let Some(rest) = field.strip_prefix("coil ")
            && let Some((k, key)) = rest.split_once(": ")
            && let Ok(coil) = k.parse::<usize>()
        {
            return SimError::InvalidCoilValue {
                coil,
                field: key.to_string(),
                reason: reason.clone(),
            };
        }
        self
    }
}

/// Result type of the core.
pub type Result<T> = std::result::Result<T, SimError>;

/// The most characters of a user's value that an error message quotes.
pub const QUOTE_MAX_CHARS: usize = 60;

/// A user's value for an error message: in single quotes, at most [`QUOTE_MAX_CHARS`] characters
/// of it (then `…` and the full length), control characters (a NUL, a newline) escaped as `\0`,
/// `\n`, `\u{1b}`, so that an error stays one readable line whatever the input held.
pub fn quote(value: &str) -> String {
    let n = value.chars().count();
    let shown: String = value.chars().take(QUOTE_MAX_CHARS).collect();
    let escaped = escape_controls(&shown);
    if n > QUOTE_MAX_CHARS {
        format!("'{escaped}…' ({n} characters)")
    } else {
        format!("'{escaped}'")
    }
}

/// `text` with line breaks as spaces, other control characters escaped (`\0`, `\u{1b}`) and cut
/// to `max_chars` characters (then `…`): the last guard that keeps an error one printable line.
pub fn one_printable_line(text: &str, max_chars: usize) -> String {
    let n = text.chars().count();
    let shown: String = text
        .chars()
        .take(max_chars)
        .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
        .collect();
    let mut out = escape_controls(&shown);
    if n > max_chars {
        out.push('…');
    }
    out
}

fn escape_controls(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\0' => out.push_str("\\0"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&c.escape_unicode().to_string()),
            c => out.push(c),
        }
    }
    out
}

/// `message` with every double-quoted run longer than [`QUOTE_MAX_CHARS`] cut to that many
/// characters (then `…`), and control characters escaped: for the messages of parsers that quote
/// the input (`invalid type: string "…", expected f64`).
pub fn shorten_quotes(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(512));
    let mut rest = message;
    while let Some(start) = rest.find('"') {
        out.push_str(&escape_controls(&rest[..=start]));
        let after = &rest[start + 1..];
        let (inner, tail) = match after.find('"') {
            Some(end) => (&after[..end], &after[end..]),
            None => (after, ""),
        };
        let n = inner.chars().count();
        let shown: String = inner.chars().take(QUOTE_MAX_CHARS).collect();
        out.push_str(&escape_controls(&shown));
        if n > QUOTE_MAX_CHARS {
            out.push('…');
        }
        match tail.strip_prefix('"') {
            Some(t) => {
                out.push('"');
                rest = t;
            }
            None => rest = tail,
        }
    }
    out.push_str(&escape_controls(rest));
    out
}
