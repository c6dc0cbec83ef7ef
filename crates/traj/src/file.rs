//! Trajectory files (feature `std`): the Crazyswarm `uav_trajectories` CSV and a waypoint CSV.
//!
//! ## uav_trajectories CSV
//! Header `Duration,x^0,...,x^7,y^0,...,y^7,z^0,...,z^7,yaw^0,...,yaw^7` (names compared without
//! case; a header written as `# duration,x^0,...` is accepted too), then one row per polynomial
//! piece: its duration in s and 8 ascending coefficients per axis in the piece's local time.
//! At least 1 and at most [`MAX_PIECES`] pieces; every duration positive; each piece must start
//! within [`CONTINUITY_TOL`] (1 mm, 1 mrad for yaw) of where the previous one ends.
//!
//! ## Waypoint CSV
//! Header `t,x,y,z` or `t,x,y,z,yaw`, then one row per waypoint: time in s (strictly increasing),
//! position in m, yaw in rad (0 without the column). 2 to [`MAX_WAYPOINTS`] rows. The waypoints
//! become the minimum-snap trajectory through them ([`crate::min_snap`]), starting and ending at
//! rest, starting at the first row's time.
//!
//! ## Both
//! Blank lines and, after the header, lines starting with `#` are skipped; cells are trimmed;
//! trailing empty cells (a trailing comma) are ignored. Every error is a [`FileError`] naming the
//! file, the 1-based line and the 1-based column with its header name.

use crate::poly::first_gap;
use crate::{
    CONTINUITY_TOL, MAX_PIECES, MAX_WAYPOINTS, Piece, PiecewisePoly, TrajError, Waypoint, min_snap,
};
use std::fmt::{self, Write as _};
use std::format;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

/// Column name given to cells beyond the header's columns.
const BEYOND: &str = "(beyond the header)";

/// The two trajectory file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FileFormat {
    /// Crazyswarm `uav_trajectories` piecewise polynomials (`Duration,x^0,...`).
    UavTrajectories,
    /// Timed waypoints (`t,x,y,z[,yaw]`).
    Waypoints,
}

impl FileFormat {
    /// The format of a file's text, told by its header's first cell (`duration` or `t`, without
    /// case, after an optional `#`); `None` if neither.
    pub fn detect(text: &str) -> Option<Self> {
        let (_, header) = header_line(text)?;
        match header.first().map(|c| c.to_ascii_lowercase()).as_deref() {
            Some("duration") => Some(Self::UavTrajectories),
            Some("t") => Some(Self::Waypoints),
            _ => None,
        }
    }

    /// The format of the file at `path` (error if it cannot be read or has neither header).
    pub fn of_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (name, text) = read(path.as_ref())?;
        detect_or_error(&text, &name)
    }
}

/// What is wrong with a trajectory file.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum FileErrorKind {
    /// The file could not be read (line and column 0).
    Io(String),
    /// The header is neither format's.
    UnknownFormat {
        /// The header's first cell.
        found: String,
    },
    /// A header name is not the expected one (the column names the expected header).
    BadHeader {
        /// The cell found.
        found: String,
    },
    /// A header or a row lacks this column.
    MissingColumn,
    /// A row has a non-empty cell beyond the header's columns.
    ExtraColumn {
        /// The cell found.
        found: String,
    },
    /// A cell is not a finite number.
    NotANumber {
        /// The cell found.
        cell: String,
    },
    /// A piece's duration is zero or negative.
    NonPositiveDuration {
        /// The duration found, s.
        value: f64,
    },
    /// This row's piece does not start where the previous row's piece ends.
    Discontinuous {
        /// The gap in m (rad for yaw).
        gap: f64,
        /// The largest gap accepted ([`CONTINUITY_TOL`]).
        tolerance: f64,
    },
    /// A waypoint's time is not later than the previous one's.
    TimeNotIncreasing {
        /// The previous time, s.
        previous: f64,
        /// This row's time, s.
        value: f64,
    },
    /// Too few data rows (the line is where the next row was expected).
    TooFewRows {
        /// Rows found.
        found: usize,
        /// Rows needed.
        min: usize,
    },
    /// More data rows than the fixed capacity (the line is the first row too many).
    TooManyRows {
        /// The capacity.
        max: usize,
    },
    /// The trajectory could not be built from valid rows.
    Trajectory(TrajError),
}

impl fmt::Display for FileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "cannot read the file: {e}"),
            Self::UnknownFormat { found } => write!(
                f,
                "unknown trajectory format: the header starts with `{found}`, expected \
                 `Duration,x^0,...` (uav_trajectories) or `t,x,y,z[,yaw]` (waypoints)"
            ),
            Self::BadHeader { found } => write!(f, "unexpected header `{found}`"),
            Self::MissingColumn => write!(f, "missing column"),
            Self::ExtraColumn { found } => write!(f, "unexpected extra cell `{found}`"),
            Self::NotANumber { cell } => write!(f, "`{cell}` is not a finite number"),
            Self::NonPositiveDuration { value } => {
                write!(f, "duration {value} s is not positive")
            }
            Self::Discontinuous { gap, tolerance } => write!(
                f,
                "piece starts {gap:.3e} away from where the previous piece ends \
                 (tolerance {tolerance:e})"
            ),
            Self::TimeNotIncreasing { previous, value } => write!(
                f,
                "time {value} s is not later than the previous waypoint's {previous} s"
            ),
            Self::TooFewRows { found, min } => {
                write!(f, "too few rows: {found}, at least {min} needed")
            }
            Self::TooManyRows { max } => write!(f, "too many rows: at most {max} fit"),
            Self::Trajectory(e) => write!(f, "{e}"),
        }
    }
}

/// A bad trajectory file: where and what.
#[derive(Clone, Debug, PartialEq)]
pub struct FileError {
    /// The file as given (path or name).
    pub file: String,
    /// 1-based line (0 if the file could not be read).
    pub line: usize,
    /// 1-based column (0 if the file could not be read).
    pub column: usize,
    /// The column's header name (expected name), empty if the file could not be read.
    pub column_name: String,
    /// What is wrong.
    pub kind: FileErrorKind,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.kind)
        } else {
            write!(
                f,
                "{}:{}:{} (column {} `{}`): {}",
                self.file, self.line, self.column, self.column, self.column_name, self.kind
            )
        }
    }
}

impl std::error::Error for FileError {}

/// Reads the trajectory file at `path`, either format (told by the header).
pub fn load(path: impl AsRef<Path>) -> Result<PiecewisePoly, FileError> {
    let (name, text) = read(path.as_ref())?;
    parse(&text, &name)
}

/// Parses trajectory text of either format; `file_name` is used in errors.
pub fn parse(text: &str, file_name: &str) -> Result<PiecewisePoly, FileError> {
    match detect_or_error(text, file_name)? {
        FileFormat::UavTrajectories => PiecewisePoly::from_uav_trajectories_str(text, file_name),
        FileFormat::Waypoints => PiecewisePoly::from_waypoints_str(text, file_name),
    }
}

/// Reads the timed waypoints of a waypoint CSV (validated as the file format says, without
/// building the trajectory).
pub fn parse_waypoints(text: &str, file_name: &str) -> Result<Vec<Waypoint>, FileError> {
    Ok(read_waypoints(text, file_name)?.0)
}

/// A waypoint CSV with a yaw column for `waypoints`.
pub fn waypoints_to_csv(waypoints: &[Waypoint]) -> String {
    let mut out = String::from("t,x,y,z,yaw\n");
    for w in waypoints {
        let cells = [w.t_s, w.pos[0], w.pos[1], w.pos[2], w.yaw];
        push_row(&mut out, &cells);
    }
    out
}

impl PiecewisePoly<MAX_PIECES> {
    /// Reads a `uav_trajectories` CSV file (module docs).
    pub fn from_uav_trajectories_csv(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (name, text) = read(path.as_ref())?;
        Self::from_uav_trajectories_str(&text, &name)
    }

    /// Parses `uav_trajectories` CSV text; `file_name` is used in errors.
    pub fn from_uav_trajectories_str(text: &str, file_name: &str) -> Result<Self, FileError> {
        let names = uav_names();
        let err = |line: usize, col: usize, kind: FileErrorKind| FileError {
            file: file_name.to_string(),
            line,
            column: col + 1,
            column_name: names
                .get(col)
                .cloned()
                .unwrap_or_else(|| BEYOND.to_string()),
            kind,
        };
        let (header_no, header) = header_line(text)
            .ok_or_else(|| err(1, 0, FileErrorKind::TooFewRows { found: 0, min: 1 }))?;
        check_header(&header, &names, header_no, &err)?;
        let mut pieces = [Piece::hold([0.0; 3], 0.0, 0.0); MAX_PIECES];
        let mut lines = [0usize; MAX_PIECES];
        let mut n = 0;
        let mut last_line = header_no;
        for (line_no, cells) in data_rows(text, header_no) {
            last_line = line_no;
            if n == MAX_PIECES {
                return Err(err(
                    line_no,
                    0,
                    FileErrorKind::TooManyRows { max: MAX_PIECES },
                ));
            }
            let v = numbers(&cells, names.len(), line_no, &err)?;
            if !(v[0] > 0.0) {
                return Err(err(
                    line_no,
                    0,
                    FileErrorKind::NonPositiveDuration { value: v[0] },
                ));
            }
            let mut piece = Piece::hold([0.0; 3], 0.0, v[0]);
            for a in 0..4 {
                piece.coeffs[a].copy_from_slice(&v[1 + 8 * a..9 + 8 * a]);
            }
            pieces[n] = piece;
            lines[n] = line_no;
            n += 1;
        }
        if n == 0 {
            return Err(err(
                last_line + 1,
                0,
                FileErrorKind::TooFewRows { found: 0, min: 1 },
            ));
        }
        if let Some(TrajError::Discontinuous { piece, axis, gap }) = first_gap(&pieces[..n]) {
            return Err(err(
                lines[piece],
                1 + 8 * axis,
                FileErrorKind::Discontinuous {
                    gap,
                    tolerance: CONTINUITY_TOL,
                },
            ));
        }
        PiecewisePoly::from_pieces(&pieces[..n])
            .map_err(|e| err(header_no, 0, FileErrorKind::Trajectory(e)))
    }

    /// Reads a waypoint CSV file (module docs) into its minimum-snap trajectory.
    pub fn from_waypoints_csv(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (name, text) = read(path.as_ref())?;
        Self::from_waypoints_str(&text, &name)
    }

    /// Parses waypoint CSV text into its minimum-snap trajectory; `file_name` is used in errors.
    pub fn from_waypoints_str(text: &str, file_name: &str) -> Result<Self, FileError> {
        let (waypoints, header_no) = read_waypoints(text, file_name)?;
        min_snap(&waypoints).map_err(|e| FileError {
            file: file_name.to_string(),
            line: header_no,
            column: 1,
            column_name: "t".to_string(),
            kind: FileErrorKind::Trajectory(e),
        })
    }
}

impl<const N: usize> PiecewisePoly<N> {
    /// The trajectory as `uav_trajectories` CSV (header `Duration,x^0,...,yaw^7`), numbers in
    /// the shortest form that reads back exactly, so parse -> write -> parse is lossless. The
    /// format has no start time: the file starts at t = 0.
    pub fn to_uav_trajectories_csv(&self) -> String {
        let mut out = uav_names().join(",");
        out.push('\n');
        for p in self.pieces() {
            let mut cells = [0.0; 33];
            cells[0] = p.duration_s;
            for a in 0..4 {
                cells[1 + 8 * a..9 + 8 * a].copy_from_slice(&p.coeffs[a]);
            }
            push_row(&mut out, &cells);
        }
        out
    }
}

fn push_row(out: &mut String, cells: &[f64]) {
    for (i, v) in cells.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        // Display is the shortest exact form but never uses an exponent; switch to one for very
        // small or large magnitudes. Writing to a String cannot fail.
        let a = v.abs();
        let _ = if *v != 0.0 && !(1e-4..1e16).contains(&a) {
            write!(out, "{v:e}")
        } else {
            write!(out, "{v}")
        };
    }
    out.push('\n');
}

fn uav_names() -> Vec<String> {
    let mut names = Vec::with_capacity(33);
    names.push("Duration".to_string());
    for axis in ["x", "y", "z", "yaw"] {
        for k in 0..8 {
            names.push(format!("{axis}^{k}"));
        }
    }
    names
}

fn read(path: &Path) -> Result<(String, String), FileError> {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((name, text)),
        Err(e) => Err(FileError {
            file: name,
            line: 0,
            column: 0,
            column_name: String::new(),
            kind: FileErrorKind::Io(e.to_string()),
        }),
    }
}

fn detect_or_error(text: &str, file_name: &str) -> Result<FileFormat, FileError> {
    FileFormat::detect(text).ok_or_else(|| {
        let (line, found) = header_line(text)
            .map(|(l, h)| (l, h.first().cloned().unwrap_or_default()))
            .unwrap_or((1, String::new()));
        FileError {
            file: file_name.to_string(),
            line,
            column: 1,
            column_name: found.clone(),
            kind: FileErrorKind::UnknownFormat { found },
        }
    })
}

/// Trimmed cells of a line, without trailing empty cells.
fn cells(line: &str) -> Vec<String> {
    let mut v: Vec<String> = line.split(',').map(|c| c.trim().to_string()).collect();
    while v.last().is_some_and(|c| c.is_empty()) {
        v.pop();
    }
    v
}

/// The first non-blank line (1-based number) as header cells, `#` prefix removed.
fn header_line(text: &str) -> Option<(usize, Vec<String>)> {
    text.lines().enumerate().find_map(|(i, l)| {
        let l = l.trim_start_matches('\u{feff}').trim();
        if l.is_empty() {
            None
        } else {
            Some((i + 1, cells(l.trim_start_matches('#'))))
        }
    })
}

/// Data rows after the header line: (1-based line number, cells); blank and `#` lines skipped.
fn data_rows(text: &str, header_no: usize) -> impl Iterator<Item = (usize, Vec<String>)> + '_ {
    text.lines()
        .enumerate()
        .skip(header_no)
        .filter_map(|(i, l)| {
            let l = l.trim();
            (!l.is_empty() && !l.starts_with('#')).then(|| (i + 1, cells(l)))
        })
}

fn check_header(
    header: &[String],
    names: &[String],
    line: usize,
    err: &dyn Fn(usize, usize, FileErrorKind) -> FileError,
) -> Result<(), FileError> {
    for (c, name) in names.iter().enumerate() {
        match header.get(c) {
            None => return Err(err(line, c, FileErrorKind::MissingColumn)),
            Some(h) if !h.eq_ignore_ascii_case(name) => {
                return Err(err(line, c, FileErrorKind::BadHeader { found: h.clone() }));
            }
            Some(_) => {}
        }
    }
    if let Some(extra) = header.get(names.len()) {
        return Err(err(
            line,
            names.len(),
            FileErrorKind::ExtraColumn {
                found: extra.clone(),
            },
        ));
    }
    Ok(())
}

/// The first `n` cells of a row as finite numbers.
fn numbers(
    cells: &[String],
    n: usize,
    line: usize,
    err: &dyn Fn(usize, usize, FileErrorKind) -> FileError,
) -> Result<Vec<f64>, FileError> {
    let mut out = Vec::with_capacity(n);
    for c in 0..n {
        let cell = match cells.get(c) {
            Some(cell) if !cell.is_empty() => cell,
            _ => return Err(err(line, c, FileErrorKind::MissingColumn)),
        };
        match cell.parse::<f64>() {
            Ok(v) if v.is_finite() => out.push(v),
            _ => {
                return Err(err(
                    line,
                    c,
                    FileErrorKind::NotANumber { cell: cell.clone() },
                ));
            }
        }
    }
    if let Some(extra) = cells.get(n) {
        return Err(err(
            line,
            n,
            FileErrorKind::ExtraColumn {
                found: extra.clone(),
            },
        ));
    }
    Ok(out)
}

/// The waypoints and the header's line number.
fn read_waypoints(text: &str, file_name: &str) -> Result<(Vec<Waypoint>, usize), FileError> {
    let all: Vec<String> = ["t", "x", "y", "z", "yaw"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let err = |line: usize, col: usize, kind: FileErrorKind| FileError {
        file: file_name.to_string(),
        line,
        column: col + 1,
        column_name: all.get(col).cloned().unwrap_or_else(|| BEYOND.to_string()),
        kind,
    };
    let (header_no, header) = header_line(text)
        .ok_or_else(|| err(1, 0, FileErrorKind::TooFewRows { found: 0, min: 2 }))?;
    let with_yaw = header.len() >= 5;
    let names = &all[..if with_yaw { 5 } else { 4 }];
    check_header(&header, names, header_no, &err)?;
    let mut out: Vec<Waypoint> = Vec::new();
    let mut last_line = header_no;
    for (line_no, cells) in data_rows(text, header_no) {
        last_line = line_no;
        if out.len() == MAX_WAYPOINTS {
            return Err(err(
                line_no,
                0,
                FileErrorKind::TooManyRows { max: MAX_WAYPOINTS },
            ));
        }
        let v = numbers(&cells, names.len(), line_no, &err)?;
        if let Some(prev) = out.last()
            && !(v[0] > prev.t_s)
        {
            return Err(err(
                line_no,
                0,
                FileErrorKind::TimeNotIncreasing {
                    previous: prev.t_s,
                    value: v[0],
                },
            ));
        }
        out.push(Waypoint {
            t_s: v[0],
            pos: [v[1], v[2], v[3]],
            yaw: if with_yaw { v[4] } else { 0.0 },
        });
    }
    if out.len() < 2 {
        return Err(err(
            last_line + 1,
            0,
            FileErrorKind::TooFewRows {
                found: out.len(),
                min: 2,
            },
        ));
    }
    Ok((out, header_no))
}
