//! Trajectory files (feature `std`): the Crazyswarm `uav_trajectories` CSV and a waypoint CSV.
//!
//! ## uav_trajectories CSV
//! Header `Duration,x^0,...,x^7,y^0,...,y^7,z^0,...,z^7,yaw^0,...,yaw^7` (names compared without
//! case; a header written as `# duration,x^0,...` is accepted too), then one row per polynomial
//! piece: its duration in s and 8 ascending coefficients per axis in the piece's local time.
//! At least 1 piece, any number on the host ([`load`], [`parse`]: a [`PiecewisePolyVec`]; at most
//! [`MAX_PIECES`] into a fixed-capacity [`PiecewisePoly`]; the Crazyflie firmware's trajectory
//! memory holds [`crate::FIRMWARE_MAX_PIECES`]); every duration positive; each piece must start
//! within [`CONTINUITY_TOL`] (1 mm, 1 mrad for yaw) of where the previous one ends.
//!
//! ## Waypoint CSV
//! Header `t,x,y,z` or `t,x,y,z,yaw`, then one row per waypoint: time in s (strictly increasing),
//! position in m, yaw in rad (0 without the column). At least 2 rows, any number on the host (at
//! most [`MAX_WAYPOINTS`] into a fixed-capacity [`PiecewisePoly`]). The waypoints become the
//! minimum-snap trajectory through them ([`crate::min_snap`]), starting and ending at rest,
//! starting at the first row's time.
//!
//! ## Limits ([`Limits`])
//! A file must be something a quadrotor can fly (module docs of the limits): times in
//! `[0, MAX_DURATION_S]` (3600 s, the longest run; the end of the last piece too), pieces and
//! waypoint intervals at least [`crate::MIN_INTERVAL_S`] (1 ms), `|x|, |y|, |z|` at most
//! [`crate::MAX_POSITION_M`] (1000 m), `|yaw|` at most [`crate::MAX_YAW_RAD`], and along the
//! trajectory (checked at [`crate::SAMPLES_PER_PIECE`] points per piece and both ends) speed at
//! most [`crate::MAX_SPEED_M_S`] (20 m/s) and acceleration at most
//! [`crate::MAX_ACCELERATION_M_S2`] (50 m/s^2). With a floor ([`Limits::floor`]), no waypoint may
//! be below it, and no polynomial more than [`crate::FLOOR_TOL_M`] below it.
//!
//! ## Both
//! Blank lines and, after the header, lines starting with `#` are skipped; cells are trimmed;
//! trailing empty cells (a trailing comma) are ignored. Every error is a [`FileError`] naming the
//! file, the 1-based line and the 1-based column with its header name: the cell at fault, or for
//! a limit reached along the trajectory, the row of the piece (the waypoint ending the segment)
//! and the column of the axis.

use crate::poly::first_gap;
use crate::{
    CONTINUITY_TOL, FLOOR_TOL_M, MAX_ACCELERATION_M_S2, MAX_DURATION_S, MAX_PIECES, MAX_POSITION_M,
    MAX_SPEED_M_S, MAX_WAYPOINTS, MAX_YAW_RAD, MIN_INTERVAL_S, Piece, PiecewisePoly,
    PiecewisePolyVec, Readable, SAMPLES_PER_PIECE, TrajError, Waypoint, min_snap, min_snap_vec,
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

/// A floor the reference must keep above: its height and what it is (for messages).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Floor {
    /// Lowest z in m.
    pub z_m: f64,
    /// What the floor is, e.g. "the ground" or "constraints.z_min_m".
    pub what: &'static str,
}

/// A quantity a trajectory file is checked for along the trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Quantity {
    /// A position component, m.
    Position,
    /// Yaw, rad.
    Yaw,
    /// Speed, m/s.
    Speed,
    /// Acceleration, m/s^2.
    Acceleration,
}

impl Quantity {
    /// `position`, `yaw`, `speed`, `acceleration`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Yaw => "yaw",
            Self::Speed => "speed",
            Self::Acceleration => "acceleration",
        }
    }

    /// The unit.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Position => "m",
            Self::Yaw => "rad",
            Self::Speed => "m/s",
            Self::Acceleration => "m/s^2",
        }
    }
}

/// What a trajectory file may ask (module docs); [`Limits::default`] is what a Crazyflie can fly,
/// without a floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Latest waypoint time or piece end, s.
    pub end_s: f64,
    /// Shortest piece or waypoint interval, s.
    pub min_interval_s: f64,
    /// Largest `|x|`, `|y|`, `|z|`, m.
    pub position_m: f64,
    /// Largest speed, m/s.
    pub speed_m_s: f64,
    /// Largest acceleration, m/s^2.
    pub acceleration_m_s2: f64,
    /// Largest `|yaw|`, rad.
    pub yaw_rad: f64,
    /// The floor, if any.
    pub floor: Option<Floor>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            end_s: MAX_DURATION_S,
            min_interval_s: MIN_INTERVAL_S,
            position_m: MAX_POSITION_M,
            speed_m_s: MAX_SPEED_M_S,
            acceleration_m_s2: MAX_ACCELERATION_M_S2,
            yaw_rad: MAX_YAW_RAD,
            floor: None,
        }
    }
}

impl Limits {
    /// These limits with `floor`.
    #[must_use]
    pub fn with_floor(mut self, floor: Option<Floor>) -> Self {
        self.floor = floor;
        self
    }
}

/// What is wrong with a trajectory file.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum FileErrorKind {
    /// The file could not be read (line and column 0).
    Io(String),
    /// The file is not UTF-8 text (the column counts characters before the first bad byte).
    NotUtf8,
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
    /// More data rows than a fixed-capacity [`PiecewisePoly`] holds (the line is the first row
    /// too many); [`load`] and [`parse`] take any number.
    TooManyRows {
        /// The capacity.
        max: usize,
    },
    /// A cell's value is outside its allowed range.
    OutOfRange {
        /// The value found.
        value: f64,
        /// The smallest value allowed.
        min: f64,
        /// The largest value allowed.
        max: f64,
        /// The unit of all three.
        unit: &'static str,
    },
    /// The trajectory ends later than [`Limits::end_s`] (the line is the row where it passes it).
    EndsTooLate {
        /// Where it ends (or has reached so far), s.
        end_s: f64,
        /// The latest end allowed, s.
        max_s: f64,
    },
    /// A piece or the interval to the previous waypoint is shorter than allowed.
    IntervalTooShort {
        /// The interval, s.
        value_s: f64,
        /// The shortest allowed, s.
        min_s: f64,
    },
    /// Along the trajectory a position, speed, acceleration or yaw is beyond what a vehicle can
    /// fly ([`Limits`]).
    NotFlyable {
        /// What is too large.
        quantity: Quantity,
        /// The value reached (the component for position and yaw, the norm otherwise).
        value: f64,
        /// The largest magnitude allowed.
        max: f64,
        /// When, s.
        t_s: f64,
    },
    /// The reference goes below the floor ([`Limits::floor`]).
    BelowFloor {
        /// The height reached, m.
        z_m: f64,
        /// When, s.
        t_s: f64,
        /// The floor.
        floor: Floor,
    },
    /// The trajectory could not be built from valid rows.
    Trajectory(TrajError),
}

impl fmt::Display for FileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "cannot read the file: {e}"),
            Self::NotUtf8 => write!(f, "not UTF-8 text"),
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
                write!(f, "duration {} s is not positive", Readable(*value))
            }
            Self::Discontinuous { gap, tolerance } => write!(
                f,
                "piece starts {gap:.3e} away from where the previous piece ends \
                 (tolerance {tolerance:e})"
            ),
            Self::TimeNotIncreasing { previous, value } => write!(
                f,
                "time {} s is not later than the previous waypoint's {} s",
                Readable(*value),
                Readable(*previous)
            ),
            Self::TooFewRows { found, min } => {
                write!(f, "too few rows: {found}, at least {min} needed")
            }
            Self::TooManyRows { max } => write!(
                f,
                "too many rows: at most {max} fit a fixed-capacity trajectory (file::load takes \
                 any number)"
            ),
            Self::OutOfRange {
                value,
                min,
                max,
                unit,
            } => write!(
                f,
                "{} {unit} is out of range: allowed [{}, {}] {unit}",
                Readable(*value),
                Readable(*min),
                Readable(*max)
            ),
            Self::EndsTooLate { end_s, max_s } => write!(
                f,
                "the trajectory reaches t = {} s: allowed at most {} s (the longest run)",
                Readable(*end_s),
                Readable(*max_s)
            ),
            Self::IntervalTooShort { value_s, min_s } => write!(
                f,
                "an interval of {} s: allowed at least {} s",
                Readable(*value_s),
                Readable(*min_s)
            ),
            Self::NotFlyable {
                quantity,
                value,
                max,
                t_s,
            } => {
                let unit = quantity.unit();
                write!(
                    f,
                    "the trajectory reaches {} {} {unit} at t = {} s: allowed at most {} {unit} \
                 in magnitude (what a quadrotor can fly)",
                    quantity.name(),
                    Readable(*value),
                    Readable(*t_s),
                    Readable(*max)
                )
            }
            Self::BelowFloor { z_m, t_s, floor } => write!(
                f,
                "the trajectory reaches z = {} m at t = {} s, below the floor z = {} m ({})",
                Readable(*z_m),
                Readable(*t_s),
                Readable(floor.z_m),
                floor.what
            ),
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

/// Reads the trajectory file at `path`, either format (told by the header), any length, checked
/// against [`Limits::default`].
pub fn load(path: impl AsRef<Path>) -> Result<PiecewisePolyVec, FileError> {
    load_with(path, &Limits::default())
}

/// [`load`] with `limits`.
pub fn load_with(path: impl AsRef<Path>, limits: &Limits) -> Result<PiecewisePolyVec, FileError> {
    let (name, text) = read(path.as_ref())?;
    parse_with(&text, &name, limits)
}

/// Parses trajectory text of either format; `file_name` is used in errors.
pub fn parse(text: &str, file_name: &str) -> Result<PiecewisePolyVec, FileError> {
    parse_with(text, file_name, &Limits::default())
}

/// [`parse`] of the bytes of a file (the first byte that is not UTF-8 is an error at its line
/// and column).
pub fn parse_bytes(bytes: &[u8], file_name: &str) -> Result<PiecewisePolyVec, FileError> {
    parse(&decode(bytes, file_name)?, file_name)
}

/// [`parse`] with `limits`.
pub fn parse_with(
    text: &str,
    file_name: &str,
    limits: &Limits,
) -> Result<PiecewisePolyVec, FileError> {
    match detect_or_error(text, file_name)? {
        FileFormat::UavTrajectories => {
            let (pieces, lines) = read_pieces(text, file_name, limits)?;
            PiecewisePolyVec::from_pieces(pieces).map_err(|e| FileError {
                file: file_name.to_string(),
                line: lines[0].saturating_sub(1).max(1),
                column: 1,
                column_name: "Duration".to_string(),
                kind: FileErrorKind::Trajectory(e),
            })
        }
        FileFormat::Waypoints => {
            let rows = read_waypoints(text, file_name, limits)?;
            let poly = min_snap_vec(&rows.waypoints).map_err(|e| rows.error_at_header(e))?;
            rows.check_flyable(poly.pieces(), poly.start_s(), limits)?;
            Ok(poly)
        }
    }
}

/// Reads the timed waypoints of a waypoint CSV (validated as the file format says, without
/// building the trajectory).
pub fn parse_waypoints(text: &str, file_name: &str) -> Result<Vec<Waypoint>, FileError> {
    Ok(read_waypoints(text, file_name, &Limits::default())?.waypoints)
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
    /// Reads a `uav_trajectories` CSV file (module docs) of at most [`MAX_PIECES`] pieces.
    pub fn from_uav_trajectories_csv(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (name, text) = read(path.as_ref())?;
        Self::from_uav_trajectories_str(&text, &name)
    }

    /// Parses `uav_trajectories` CSV text of at most [`MAX_PIECES`] pieces; `file_name` is used
    /// in errors.
    pub fn from_uav_trajectories_str(text: &str, file_name: &str) -> Result<Self, FileError> {
        let (pieces, lines) = read_pieces(text, file_name, &Limits::default())?;
        let err = |line: usize, kind: FileErrorKind| FileError {
            file: file_name.to_string(),
            line,
            column: 1,
            column_name: "Duration".to_string(),
            kind,
        };
        if pieces.len() > MAX_PIECES {
            return Err(err(
                lines[MAX_PIECES],
                FileErrorKind::TooManyRows { max: MAX_PIECES },
            ));
        }
        PiecewisePoly::from_pieces(&pieces).map_err(|e| {
            err(
                lines[0].saturating_sub(1).max(1),
                FileErrorKind::Trajectory(e),
            )
        })
    }

    /// Reads a waypoint CSV file (module docs) of at most [`MAX_WAYPOINTS`] rows into its
    /// minimum-snap trajectory.
    pub fn from_waypoints_csv(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (name, text) = read(path.as_ref())?;
        Self::from_waypoints_str(&text, &name)
    }

    /// Parses waypoint CSV text of at most [`MAX_WAYPOINTS`] rows into its minimum-snap
    /// trajectory; `file_name` is used in errors.
    pub fn from_waypoints_str(text: &str, file_name: &str) -> Result<Self, FileError> {
        let limits = Limits::default();
        let rows = read_waypoints(text, file_name, &limits)?;
        if rows.waypoints.len() > MAX_WAYPOINTS {
            return Err(rows.error(
                MAX_WAYPOINTS,
                0,
                FileErrorKind::TooManyRows { max: MAX_WAYPOINTS },
            ));
        }
        let poly = min_snap(&rows.waypoints).map_err(|e| rows.error_at_header(e))?;
        rows.check_flyable(poly.pieces(), poly.start_s(), &limits)?;
        Ok(poly)
    }
}

impl<const N: usize> PiecewisePoly<N> {
    /// The trajectory as `uav_trajectories` CSV (header `Duration,x^0,...,yaw^7`), numbers in
    /// the shortest form that reads back exactly, so parse -> write -> parse is lossless. The
    /// format has no start time: the file starts at t = 0.
    pub fn to_uav_trajectories_csv(&self) -> String {
        uav_csv(self.pieces())
    }
}

impl PiecewisePolyVec {
    /// As [`PiecewisePoly::to_uav_trajectories_csv`].
    pub fn to_uav_trajectories_csv(&self) -> String {
        uav_csv(self.pieces())
    }
}

fn uav_csv(pieces: &[Piece]) -> String {
    let mut out = uav_names().join(",");
    out.push('\n');
    for p in pieces {
        let mut cells = [0.0; 33];
        cells[0] = p.duration_s;
        for a in 0..4 {
            cells[1 + 8 * a..9 + 8 * a].copy_from_slice(&p.coeffs[a]);
        }
        push_row(&mut out, &cells);
    }
    out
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
    match std::fs::read(path) {
        Ok(bytes) => {
            let text = decode(&bytes, &name)?;
            Ok((name, text))
        }
        Err(e) => Err(FileError {
            file: name,
            line: 0,
            column: 0,
            column_name: String::new(),
            kind: FileErrorKind::Io(e.to_string()),
        }),
    }
}

/// `bytes` as text; the first byte that is not UTF-8 is an error at its line and column.
fn decode(bytes: &[u8], file_name: &str) -> Result<String, FileError> {
    match std::str::from_utf8(bytes) {
        Ok(t) => Ok(t.to_string()),
        Err(e) => {
            // Valid up to the bad byte by construction.
            let good = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or("");
            let line = good.matches('\n').count() + 1;
            let column = good.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            Err(FileError {
                file: file_name.to_string(),
                line,
                column,
                column_name: String::new(),
                kind: FileErrorKind::NotUtf8,
            })
        }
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

/// The pieces of `uav_trajectories` text and the line of each, checked against `limits`.
fn read_pieces(
    text: &str,
    file_name: &str,
    limits: &Limits,
) -> Result<(Vec<Piece>, Vec<usize>), FileError> {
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
    let mut pieces = Vec::new();
    let mut lines = Vec::new();
    let mut end_s = 0.0;
    let mut last_line = header_no;
    for (line_no, cells) in data_rows(text, header_no) {
        last_line = line_no;
        let v = numbers(&cells, names.len(), line_no, &err)?;
        if !(v[0] > 0.0) {
            return Err(err(
                line_no,
                0,
                FileErrorKind::NonPositiveDuration { value: v[0] },
            ));
        }
        if v[0] < limits.min_interval_s {
            return Err(err(
                line_no,
                0,
                FileErrorKind::IntervalTooShort {
                    value_s: v[0],
                    min_s: limits.min_interval_s,
                },
            ));
        }
        // The sum so far is at most `limits.end_s`: adding a finite duration cannot overflow.
        end_s += v[0];
        if !(end_s <= limits.end_s) {
            return Err(err(
                line_no,
                0,
                FileErrorKind::EndsTooLate {
                    end_s,
                    max_s: limits.end_s,
                },
            ));
        }
        let mut piece = Piece::hold([0.0; 3], 0.0, v[0]);
        for a in 0..4 {
            piece.coeffs[a].copy_from_slice(&v[1 + 8 * a..9 + 8 * a]);
        }
        pieces.push(piece);
        lines.push(line_no);
    }
    if pieces.is_empty() {
        return Err(err(
            last_line + 1,
            0,
            FileErrorKind::TooFewRows { found: 0, min: 1 },
        ));
    }
    if let Some(TrajError::Discontinuous { piece, axis, gap }) = first_gap(&pieces) {
        return Err(err(
            lines[piece],
            1 + 8 * axis,
            FileErrorKind::Discontinuous {
                gap,
                tolerance: CONTINUITY_TOL,
            },
        ));
    }
    if let Some(v) = first_violation(&pieces, 0.0, limits) {
        // The coefficient column of the axis and the derivative at fault.
        return Err(err(lines[v.piece], 1 + 8 * v.axis + v.order, v.kind));
    }
    Ok((pieces, lines))
}

/// A limit reached along a trajectory.
struct Violation {
    /// The piece.
    piece: usize,
    /// 0 x, 1 y, 2 z, 3 yaw: the (largest) component at fault.
    axis: usize,
    /// 0 position or yaw, 1 speed, 2 acceleration.
    order: usize,
    kind: FileErrorKind,
}

/// The index of the largest component of `v` in magnitude.
fn largest(v: &[f64; 3]) -> usize {
    (0..3).fold(0, |b, a| if v[a].abs() > v[b].abs() { a } else { b })
}

/// The first place where the trajectory of `pieces` (from `start_s` on) leaves `limits`:
/// positions, yaw, speed, acceleration and the floor at [`SAMPLES_PER_PIECE`] points per piece
/// and both ends.
fn first_violation(pieces: &[Piece], start_s: f64, limits: &Limits) -> Option<Violation> {
    let mut t0 = start_s;
    for (i, p) in pieces.iter().enumerate() {
        for j in 0..=SAMPLES_PER_PIECE {
            let tau = p.duration_s * j as f64 / SAMPLES_PER_PIECE as f64;
            let s = p.eval(tau);
            let t_s = t0 + tau;
            let at = |axis, order, quantity, value, max| Violation {
                piece: i,
                axis,
                order,
                kind: FileErrorKind::NotFlyable {
                    quantity,
                    value,
                    max,
                    t_s,
                },
            };
            for a in 0..3 {
                if !(s.pos[a].abs() <= limits.position_m) {
                    return Some(at(a, 0, Quantity::Position, s.pos[a], limits.position_m));
                }
            }
            if !(s.yaw.abs() <= limits.yaw_rad) {
                return Some(at(3, 0, Quantity::Yaw, s.yaw, limits.yaw_rad));
            }
            let speed = norm(&s.vel);
            if !(speed <= limits.speed_m_s) {
                let a = largest(&s.vel);
                return Some(at(a, 1, Quantity::Speed, speed, limits.speed_m_s));
            }
            let acc = norm(&s.acc);
            if !(acc <= limits.acceleration_m_s2) {
                let (a, max) = (largest(&s.acc), limits.acceleration_m_s2);
                return Some(at(a, 2, Quantity::Acceleration, acc, max));
            }
            if let Some(floor) = limits.floor
                && !(s.pos[2] >= floor.z_m - FLOOR_TOL_M)
            {
                return Some(Violation {
                    piece: i,
                    axis: 2,
                    order: 0,
                    kind: FileErrorKind::BelowFloor {
                        z_m: s.pos[2],
                        t_s,
                        floor,
                    },
                });
            }
        }
        t0 += p.duration_s;
    }
    None
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The header names of a waypoint CSV with a yaw column.
const WAYPOINT_NAMES: [&str; 5] = ["t", "x", "y", "z", "yaw"];

/// The rows of a waypoint CSV.
struct WaypointRows {
    file: String,
    /// The header's columns.
    columns: usize,
    header_no: usize,
    waypoints: Vec<Waypoint>,
    lines: Vec<usize>,
}

impl WaypointRows {
    /// An error at waypoint `index`'s row, 0-based column `col`.
    fn error(&self, index: usize, col: usize, kind: FileErrorKind) -> FileError {
        located(&self.file, self.lines[index], col, kind)
    }

    /// A trajectory that could not be built, at the header.
    fn error_at_header(&self, e: TrajError) -> FileError {
        located(&self.file, self.header_no, 0, FileErrorKind::Trajectory(e))
    }

    /// [`first_violation`] of the trajectory through the waypoints, at the row of the waypoint
    /// ending the segment and the column of the axis (`t` for yaw without a yaw column).
    fn check_flyable(
        &self,
        pieces: &[Piece],
        start_s: f64,
        limits: &Limits,
    ) -> Result<(), FileError> {
        match first_violation(pieces, start_s, limits) {
            None => Ok(()),
            Some(v) => {
                let col = if 1 + v.axis < self.columns {
                    1 + v.axis
                } else {
                    0
                };
                Err(self.error(v.piece + 1, col, v.kind))
            }
        }
    }
}

/// An error of a waypoint CSV at 1-based `line`, 0-based column `col`.
fn located(file: &str, line: usize, col: usize, kind: FileErrorKind) -> FileError {
    FileError {
        file: file.to_string(),
        line,
        column: col + 1,
        column_name: WAYPOINT_NAMES.get(col).map_or(BEYOND, |n| *n).to_string(),
        kind,
    }
}

/// The waypoints of a waypoint CSV, each cell checked against `limits`.
fn read_waypoints(text: &str, file_name: &str, limits: &Limits) -> Result<WaypointRows, FileError> {
    let err = |line: usize, col: usize, kind: FileErrorKind| located(file_name, line, col, kind);
    let (header_no, header) = header_line(text)
        .ok_or_else(|| err(1, 0, FileErrorKind::TooFewRows { found: 0, min: 2 }))?;
    let with_yaw = header.len() >= 5;
    let columns = if with_yaw { 5 } else { 4 };
    let names: Vec<String> = WAYPOINT_NAMES[..columns]
        .iter()
        .map(|s| s.to_string())
        .collect();
    check_header(&header, &names, header_no, &err)?;
    let mut out: Vec<Waypoint> = Vec::new();
    let mut lines = Vec::new();
    let mut last_line = header_no;
    for (line_no, cells) in data_rows(text, header_no) {
        last_line = line_no;
        let v = numbers(&cells, columns, line_no, &err)?;
        let range = |col: usize, min: f64, max: f64, unit| {
            if (min..=max).contains(&v[col]) {
                Ok(())
            } else {
                Err(err(
                    line_no,
                    col,
                    FileErrorKind::OutOfRange {
                        value: v[col],
                        min,
                        max,
                        unit,
                    },
                ))
            }
        };
        range(0, 0.0, limits.end_s, "s")?;
        for col in 1..4 {
            range(col, -limits.position_m, limits.position_m, "m")?;
        }
        if with_yaw {
            range(4, -limits.yaw_rad, limits.yaw_rad, "rad")?;
        }
        if let Some(floor) = limits.floor
            && v[3] < floor.z_m
        {
            return Err(err(
                line_no,
                3,
                FileErrorKind::BelowFloor {
                    z_m: v[3],
                    t_s: v[0],
                    floor,
                },
            ));
        }
        if let Some(prev) = out.last() {
            if !(v[0] > prev.t_s) {
                return Err(err(
                    line_no,
                    0,
                    FileErrorKind::TimeNotIncreasing {
                        previous: prev.t_s,
                        value: v[0],
                    },
                ));
            }
            if v[0] - prev.t_s < limits.min_interval_s {
                return Err(err(
                    line_no,
                    0,
                    FileErrorKind::IntervalTooShort {
                        value_s: v[0] - prev.t_s,
                        min_s: limits.min_interval_s,
                    },
                ));
            }
        }
        out.push(Waypoint {
            t_s: v[0],
            pos: [v[1], v[2], v[3]],
            yaw: if with_yaw { v[4] } else { 0.0 },
        });
        lines.push(line_no);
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
    Ok(WaypointRows {
        file: file_name.to_string(),
        columns,
        header_no,
        waypoints: out,
        lines,
    })
}
