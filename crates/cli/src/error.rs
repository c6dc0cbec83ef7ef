//! The command's errors: each names where it comes from (file, line, column, key or flag).

use nanompc_traj::FileError;
use std::fmt;

/// Why a command failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum CliError {
    /// A configuration value: bad syntax, unknown key, wrong type or out of range.
    Config {
        /// The configuration file, when the value came from one.
        file: Option<String>,
        /// 1-based line (0: unknown).
        line: usize,
        /// 1-based column (0: unknown).
        column: usize,
        /// The key (dotted, e.g. `horizon.n`), or the flag and the key it sets.
        key: Option<String>,
        /// What is wrong, with the allowed range.
        message: String,
    },
    /// A bad trajectory file (file, line and column inside).
    Trajectory(FileError),
    /// Plotting failed.
    Plot(nanompc_plot::PlotError),
    /// Anything else (an I/O failure with its path, a controller that cannot be built, ...).
    Msg(String),
}

impl CliError {
    /// A plain message.
    pub fn msg(m: impl Into<String>) -> Self {
        CliError::Msg(m.into())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Config {
                file,
                line,
                column,
                key,
                message,
            } => {
                if let Some(file) = file {
                    write!(f, "{file}")?;
                    if *line > 0 {
                        write!(f, ":{line}:{column}")?;
                    }
                    write!(f, ": ")?;
                }
                if let Some(k) = key {
                    write!(f, "{k}: ")?;
                }
                write!(f, "{message}")
            }
            CliError::Trajectory(e) => write!(f, "trajectory file {e}"),
            CliError::Plot(e) => write!(f, "plot: {e}"),
            CliError::Msg(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for CliError {}

impl From<nanompc_plot::PlotError> for CliError {
    fn from(e: nanompc_plot::PlotError) -> Self {
        CliError::Plot(e)
    }
}

/// `path: error` for an I/O failure.
pub fn io_err(path: &std::path::Path, e: std::io::Error) -> CliError {
    CliError::Msg(format!("{}: {e}", path.display()))
}
