//! The crate's error type.

use std::fmt;
use std::path::PathBuf;

/// Everything that can go wrong reading a log or writing a figure.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// Reading or writing a file failed.
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A required column is absent from the header.
    MissingColumn {
        /// File (or source name) of the log.
        file: String,
        /// 1-based line number of the header (1 unless comment lines precede it).
        line: usize,
        /// Name of the missing column.
        column: String,
    },
    /// A cell or the header is malformed.
    Parse {
        /// File (or source name) of the log.
        file: String,
        /// 1-based line number.
        line: usize,
        /// 1-based column number, with the column's name when known, e.g. `4 (pz)`.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// The file has no header or no data rows.
    Empty {
        /// File (or source name) of the log.
        file: String,
        /// What is missing.
        message: String,
    },
    /// A [`crate::LogData`] built by hand is inconsistent (columns of different lengths).
    InvalidLog {
        /// [`crate::LogData::name`].
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A world description ([`crate::WorldData`]) holds a value out of range.
    InvalidWorld {
        /// File (or source name) of the world description.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// An option is out of range.
    InvalidOptions(String),
    /// The drawing backend failed.
    Draw(String),
    /// PNG or GIF encoding failed.
    Encode(String),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            PlotError::MissingColumn { file, line, column } => write!(
                f,
                "{file}:{line}: missing required column '{column}' in the header"
            ),
            PlotError::Parse {
                file,
                line,
                column,
                message,
            } => write!(f, "{file}:{line}: column {column}: {message}"),
            PlotError::Empty { file, message } => write!(f, "{file}: {message}"),
            PlotError::InvalidLog { name, message } => write!(f, "log '{name}': {message}"),
            PlotError::InvalidWorld { file, message } => write!(f, "{file}: {message}"),
            PlotError::InvalidOptions(m) => write!(f, "invalid plot options: {m}"),
            PlotError::Draw(m) => write!(f, "drawing failed: {m}"),
            PlotError::Encode(m) => write!(f, "encoding failed: {m}"),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Maps a plotters drawing error into [`PlotError::Draw`].
pub(crate) fn draw_err<E: std::error::Error + Send + Sync>(
    e: plotters::drawing::DrawingAreaErrorKind<E>,
) -> PlotError {
    PlotError::Draw(e.to_string())
}
