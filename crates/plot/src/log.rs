//! The simulation log as column vectors, parsed from the simulator's CSV by header name.

use crate::error::PlotError;
use std::path::Path;

/// Columns every log must have.
pub const REQUIRED_COLUMNS: [&str; 18] = [
    "t", "px", "py", "pz", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "T", "wx", "wy", "wz",
    "px_ref", "py_ref", "pz_ref",
];

/// One flight log: one entry per control step in every column.
///
/// Required columns are [`REQUIRED_COLUMNS`]. Optional columns, used when present:
/// `vx_ref,vy_ref,vz_ref` (velocity reference), `pos_err_m` (computed from position and reference
/// when absent), `solve_us,prepare_us,feedback_us,qp_iters,status` (solver statistics),
/// `qw_ref,qx_ref,qy_ref,qz_ref` (reference attitude), `T_min,T_max` (thrust bounds in N) and
/// `w_max` (body-rate bound in rad/s). Other columns are ignored; order is free.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogData {
    /// Where the log came from (file name or a caller's label), used in messages.
    pub name: String,
    /// Time in s.
    pub t: Vec<f64>,
    /// Position in m (x, y, z, world frame, z up).
    pub pos: [Vec<f64>; 3],
    /// Attitude quaternion (w, x, y, z), body to world.
    pub quat: [Vec<f64>; 4],
    /// Velocity in m/s, world frame.
    pub vel: [Vec<f64>; 3],
    /// Collective thrust command in N.
    pub thrust_n: Vec<f64>,
    /// Body-rate command in rad/s (x, y, z).
    pub rates_rad_s: [Vec<f64>; 3],
    /// Reference position in m.
    pub pos_ref: [Vec<f64>; 3],
    /// Reference velocity in m/s, when logged.
    pub vel_ref: Option<[Vec<f64>; 3]>,
    /// Reference attitude quaternion (w, x, y, z), when logged.
    pub quat_ref: Option<[Vec<f64>; 4]>,
    /// Euclidean position error in m (logged, or computed from `pos` and `pos_ref`).
    pub pos_err_m: Vec<f64>,
    /// Total solver time per step in us, when logged.
    pub solve_us: Option<Vec<f64>>,
    /// RTI preparation time per step in us, when logged.
    pub prepare_us: Option<Vec<f64>>,
    /// RTI feedback time per step in us, when logged.
    pub feedback_us: Option<Vec<f64>>,
    /// QP iterations per step, when logged.
    pub qp_iters: Option<Vec<f64>>,
    /// Solver status per step, when logged.
    pub status: Option<Vec<String>>,
    /// Lower thrust bound per step in N, when logged.
    pub thrust_min_n: Option<Vec<f64>>,
    /// Upper thrust bound per step in N, when logged.
    pub thrust_max_n: Option<Vec<f64>>,
    /// Symmetric body-rate bound per step in rad/s, when logged.
    pub rate_max_rad_s: Option<Vec<f64>>,
}

/// Column positions found in a header.
struct Header<'a> {
    names: Vec<&'a str>,
}

impl<'a> Header<'a> {
    fn parse(line: &'a str, file: &str) -> Result<Self, PlotError> {
        let names: Vec<&str> = line.split(',').map(str::trim).collect();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(PlotError::Parse {
                    file: file.to_string(),
                    line: 1,
                    column: format!("{}", i + 1),
                    message: "empty column name in header".into(),
                });
            }
            if names[..i].contains(n) {
                return Err(PlotError::Parse {
                    file: file.to_string(),
                    line: 1,
                    column: format!("{} ({n})", i + 1),
                    message: "duplicate column name in header".into(),
                });
            }
        }
        Ok(Self { names })
    }

    fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| *n == name)
    }

    fn require(&self, name: &str, file: &str, line: usize) -> Result<usize, PlotError> {
        self.find(name).ok_or_else(|| PlotError::MissingColumn {
            file: file.to_string(),
            line,
            column: name.to_string(),
        })
    }
}

fn numeric(
    cells: &[&str],
    idx: usize,
    name: &str,
    file: &str,
    line: usize,
) -> Result<f64, PlotError> {
    let cell = cells[idx];
    cell.parse::<f64>().map_err(|_| PlotError::Parse {
        file: file.to_string(),
        line,
        column: format!("{} ({name})", idx + 1),
        message: format!("'{cell}' is not a number"),
    })
}

impl LogData {
    /// Reads and parses a CSV log file; messages name the file by its path.
    pub fn from_csv(path: impl AsRef<Path>) -> Result<Self, PlotError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_csv_str(&text, &path.display().to_string())
    }

    /// Parses CSV text; `name` names the source in errors and becomes [`LogData::name`].
    ///
    /// The first non-empty line is the header. Lines that are empty or start with `#` are
    /// skipped. Every data row must have as many cells as the header; every used column must
    /// hold numbers (`status` may hold any text). Errors give the file, the 1-based line and the
    /// 1-based column with its name.
    pub fn from_csv_str(text: &str, name: &str) -> Result<Self, PlotError> {
        let file = name;
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((header_line, header_text)) = lines.next() else {
            return Err(PlotError::Empty {
                file: file.to_string(),
                message: "no header line".into(),
            });
        };
        let header = Header::parse(header_text, file).map_err(|e| match e {
            PlotError::Parse {
                file,
                column,
                message,
                ..
            } => PlotError::Parse {
                file,
                line: header_line,
                column,
                message,
            },
            other => other,
        })?;

        let mut required = Vec::with_capacity(REQUIRED_COLUMNS.len() + 1);
        for name in REQUIRED_COLUMNS {
            required.push((name, header.require(name, file, header_line)?));
        }
        let optional_names = [
            "vx_ref",
            "vy_ref",
            "vz_ref",
            "qw_ref",
            "qx_ref",
            "qy_ref",
            "qz_ref",
            "pos_err_m",
            "solve_us",
            "prepare_us",
            "feedback_us",
            "qp_iters",
            "T_min",
            "T_max",
            "w_max",
        ];
        let optional: Vec<(&str, Option<usize>)> = optional_names
            .iter()
            .map(|n| (*n, header.find(n)))
            .collect();
        let status_idx = header.find("status");

        let mut req_cols: Vec<Vec<f64>> = vec![Vec::new(); required.len()];
        let mut opt_cols: Vec<Option<Vec<f64>>> = optional
            .iter()
            .map(|(_, i)| i.map(|_| Vec::new()))
            .collect();
        let mut status: Option<Vec<String>> = status_idx.map(|_| Vec::new());

        for (line, row) in lines {
            let cells: Vec<&str> = row.split(',').map(str::trim).collect();
            if cells.len() != header.names.len() {
                return Err(PlotError::Parse {
                    file: file.to_string(),
                    line,
                    column: format!("{}", cells.len().min(header.names.len()) + 1),
                    message: format!(
                        "expected {} cells as in the header, found {}",
                        header.names.len(),
                        cells.len()
                    ),
                });
            }
            for (k, (name, idx)) in required.iter().enumerate() {
                req_cols[k].push(numeric(&cells, *idx, name, file, line)?);
            }
            for (k, (name, idx)) in optional.iter().enumerate() {
                if let (Some(idx), Some(col)) = (idx, opt_cols[k].as_mut()) {
                    col.push(numeric(&cells, *idx, name, file, line)?);
                }
            }
            if let (Some(idx), Some(col)) = (status_idx, status.as_mut()) {
                col.push(cells[idx].to_string());
            }
        }
        if req_cols[0].is_empty() {
            return Err(PlotError::Empty {
                file: file.to_string(),
                message: "no data rows after the header".into(),
            });
        }

        let mut req = req_cols.into_iter();
        let mut next = || req.next().unwrap_or_default();
        let t = next();
        let pos = [next(), next(), next()];
        let quat = [next(), next(), next(), next()];
        let vel = [next(), next(), next()];
        let thrust_n = next();
        let rates_rad_s = [next(), next(), next()];
        let (px_ref, py_ref, pz_ref) = (next(), next(), next());
        let pos_ref = [px_ref, py_ref, pz_ref];

        let mut opt = opt_cols.into_iter();
        let mut take = || opt.next().flatten();
        let vel_ref = triple(take(), take(), take());
        let quat_ref = match (take(), take(), take(), take()) {
            (Some(w), Some(x), Some(y), Some(z)) => Some([w, x, y, z]),
            _ => None,
        };
        let pos_err_m = take().unwrap_or_else(|| {
            (0..t.len())
                .map(|i| {
                    (0..3)
                        .map(|a| (pos[a][i] - pos_ref[a][i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect()
        });
        let solve_us = take();
        let prepare_us = take();
        let feedback_us = take();
        let qp_iters = take();
        let thrust_min_n = take();
        let thrust_max_n = take();
        let rate_max_rad_s = take();

        Ok(Self {
            name: name.to_string(),
            t,
            pos,
            quat,
            vel,
            thrust_n,
            rates_rad_s,
            pos_ref,
            vel_ref,
            quat_ref,
            pos_err_m,
            solve_us,
            prepare_us,
            feedback_us,
            qp_iters,
            status,
            thrust_min_n,
            thrust_max_n,
            rate_max_rad_s,
        })
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Roll, pitch and yaw in degrees (ZYX Euler angles of [`LogData::quat`]); yaw is unwrapped
    /// so that it has no 360-degree jumps.
    pub fn euler_deg(&self) -> [Vec<f64>; 3] {
        euler_series_deg(&self.quat)
    }

    /// Reference roll, pitch and yaw in degrees, when the reference attitude is logged.
    pub fn euler_ref_deg(&self) -> Option<[Vec<f64>; 3]> {
        self.quat_ref.as_ref().map(euler_series_deg)
    }

    /// Checks that every column has [`LogData::len`] entries.
    pub fn validate(&self) -> Result<(), PlotError> {
        let n = self.len();
        let bad = |what: &str, len: usize| PlotError::InvalidLog {
            name: self.name.clone(),
            message: format!("column {what} has {len} entries, t has {n}"),
        };
        let mut cols: Vec<(&str, usize)> = vec![
            ("thrust_n", self.thrust_n.len()),
            ("pos_err_m", self.pos_err_m.len()),
        ];
        for a in 0..3 {
            cols.push(("pos", self.pos[a].len()));
            cols.push(("vel", self.vel[a].len()));
            cols.push(("rates_rad_s", self.rates_rad_s[a].len()));
            cols.push(("pos_ref", self.pos_ref[a].len()));
            if let Some(v) = &self.vel_ref {
                cols.push(("vel_ref", v[a].len()));
            }
        }
        for a in 0..4 {
            cols.push(("quat", self.quat[a].len()));
            if let Some(q) = &self.quat_ref {
                cols.push(("quat_ref", q[a].len()));
            }
        }
        for (what, c) in [
            ("solve_us", &self.solve_us),
            ("prepare_us", &self.prepare_us),
            ("feedback_us", &self.feedback_us),
            ("qp_iters", &self.qp_iters),
            ("thrust_min_n", &self.thrust_min_n),
            ("thrust_max_n", &self.thrust_max_n),
            ("rate_max_rad_s", &self.rate_max_rad_s),
        ] {
            if let Some(c) = c {
                cols.push((what, c.len()));
            }
        }
        if let Some(s) = &self.status {
            cols.push(("status", s.len()));
        }
        match cols.into_iter().find(|(_, len)| *len != n) {
            Some((what, len)) => Err(bad(what, len)),
            None if n == 0 => Err(PlotError::InvalidLog {
                name: self.name.clone(),
                message: "no rows".into(),
            }),
            None => Ok(()),
        }
    }
}

fn triple(a: Option<Vec<f64>>, b: Option<Vec<f64>>, c: Option<Vec<f64>>) -> Option<[Vec<f64>; 3]> {
    match (a, b, c) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    }
}

/// ZYX Euler angles (roll, pitch, yaw) in rad of the unit quaternion `(w, x, y, z)`.
pub fn quat_to_euler_rad(q: [f64; 4]) -> [f64; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = if n > 0.0 {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    };
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

/// Rotation matrix columns of the unit quaternion `(w, x, y, z)`: the body x, y and z axes
/// expressed in the world frame.
pub fn quat_body_axes(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = if n > 0.0 {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    };
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ],
        [
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ],
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn euler_series_deg(q: &[Vec<f64>; 4]) -> [Vec<f64>; 3] {
    let n = q[0].len();
    let mut out = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    let mut prev_yaw: Option<f64> = None;
    for i in 0..n {
        let e = quat_to_euler_rad([q[0][i], q[1][i], q[2][i], q[3][i]]);
        out[0].push(e[0].to_degrees());
        out[1].push(e[1].to_degrees());
        let mut yaw = e[2].to_degrees();
        if let Some(p) = prev_yaw
            && p.is_finite()
            && yaw.is_finite()
        {
            yaw += 360.0 * ((p - yaw) / 360.0).round();
        }
        prev_yaw = Some(yaw);
        out[2].push(yaw);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_of_known_rotations() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let yaw90 = quat_to_euler_rad([h, 0.0, 0.0, h]);
        assert!((yaw90[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let roll90 = quat_to_euler_rad([h, h, 0.0, 0.0]);
        assert!((roll90[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let pitch30 = quat_to_euler_rad([(0.25f64).cos(), 0.0, (0.25f64).sin(), 0.0]);
        assert!((pitch30[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn body_axes_of_yaw_90() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let ax = quat_body_axes([h, 0.0, 0.0, h]);
        // Body x points along world y, body y along world -x.
        assert!((ax[0][1] - 1.0).abs() < 1e-12 && ax[0][0].abs() < 1e-12);
        assert!((ax[1][0] + 1.0).abs() < 1e-12);
        assert!((ax[2][2] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn yaw_is_unwrapped() {
        let mut q: [Vec<f64>; 4] = Default::default();
        for k in 0..40 {
            let yaw = 0.3 * k as f64; // passes +-pi
            q[0].push((yaw / 2.0).cos());
            q[1].push(0.0);
            q[2].push(0.0);
            q[3].push((yaw / 2.0).sin());
        }
        let e = euler_series_deg(&q);
        for k in 1..40 {
            assert!((e[2][k] - e[2][k - 1] - 0.3f64.to_degrees()).abs() < 1e-9);
        }
    }
}
