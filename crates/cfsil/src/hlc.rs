//! The firmware's high-level commander in the loop (`crtp_commander_high_level.c`, `planner.c`,
//! `pptraj.c`): a trajectory uploaded as `poly4d` pieces, as cflib's `upload_trajectory`,
//! `define_trajectory` and `start_trajectory` send it, evaluated by the firmware's planner into
//! the full-state setpoints the stabilizer hands to the controller.
//!
//! [`pieces_of`] turns any reference into pieces: on each piece, per axis, the degree-7
//! polynomial that matches position, velocity, acceleration and jerk at both ends (the
//! two-point Hermite interpolant; 8 conditions, 8 coefficients), so consecutive pieces join with
//! continuous jerk, as a minimum-snap planner's pieces do. Yaw matches yaw, its rate and its
//! acceleration (jerk 0).

use crate::{Error, Firmware};
use nanompc_cf::types::{Setpoint, State};
use nanompc_traj::Trajectory;

/// `struct poly4d` (`pptraj.h`): `float p[4][8]`, coefficients ascending in local time for x, y,
/// z (m) and yaw (rad), then the duration (s).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Poly4d {
    /// `p[axis][k]` multiplies `tau^k`.
    pub p: [[f32; 8]; 4],
    /// Length of the piece, s.
    pub duration: f32,
}

/// Pieces the firmware's trajectory memory holds (4,096 B of 132 B pieces).
pub const MAX_PIECES: usize = 31;

/// The coefficients `c4..c7` of the degree-7 polynomial on `[0, d]` with value and first three
/// derivatives `start` at 0 and `end` at `d` (`c0..c3` follow from `start`).
fn hermite7(start: [f64; 4], end: [f64; 4], d: f64) -> [f64; 8] {
    let c03 = [start[0], start[1], start[2] / 2.0, start[3] / 6.0];
    // In s = tau / d, with e_k = c_k d^k: the k-th derivative conditions at s = 1 are
    // sum_j (j!/(j-k)!) e_j = end[k] d^k.
    let falling = |j: usize, k: usize| (0..k).map(|i| (j - i) as f64).product::<f64>();
    let mut a = [[0.0f64; 5]; 4];
    for (k, row) in a.iter_mut().enumerate() {
        let known: f64 = (k..4)
            .map(|j| falling(j, k) * c03[j] * d.powi(j as i32))
            .sum();
        for j in 4..8 {
            row[j - 4] = falling(j, k);
        }
        row[4] = end[k] * d.powi(k as i32) - known;
    }
    // Gaussian elimination with partial pivoting on the 4 x 4 system.
    for col in 0..4 {
        let piv = (col..4)
            .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        for r in col + 1..4 {
            let f = a[r][col] / a[col][col];
            for c in col..5 {
                a[r][c] -= f * a[col][c];
            }
        }
    }
    let mut e = [0.0f64; 4];
    for r in (0..4).rev() {
        let s: f64 = (r + 1..4).map(|c| a[r][c] * e[c]).sum();
        e[r] = (a[r][4] - s) / a[r][r];
    }
    let mut c = [0.0; 8];
    c[..4].copy_from_slice(&c03);
    for j in 4..8 {
        c[j] = e[j - 4] / d.powi(j as i32);
    }
    c
}

/// Where `reference` jumps in velocity or acceleration over `[0, duration_s]` (sampled every
/// millisecond: more than 0.05 m/s or 5 m/s^2 from one sample to the next), as times.
fn jumps(reference: &dyn Trajectory, duration_s: f64) -> Vec<f64> {
    let step = 1e-3;
    let n = (duration_s / step) as usize;
    let mut prev = reference.sample(0.0);
    let mut out = Vec::new();
    for k in 1..n {
        let t = k as f64 * step;
        let s = reference.sample(t);
        let dv = (0..3)
            .map(|i| (s.vel[i] - prev.vel[i]).abs())
            .fold(0.0, f64::max);
        let da = (0..3)
            .map(|i| (s.acc[i] - prev.acc[i]).abs())
            .fold(0.0, f64::max);
        if dv > 0.05 || da > 5.0 {
            out.push(t);
        }
        prev = s;
    }
    out
}

/// `reference` over `[0, duration_s]` as at most `n` pieces (1..=[`MAX_PIECES`]): a knot at
/// every jump of the reference's velocity or acceleration (a scenario's shape may start at
/// speed), the pieces spread over the segments between in proportion to their lengths, of equal
/// length within a segment. A piece's end conditions are the reference's just inside it, so a
/// jump stays a jump.
pub fn pieces_of(reference: &dyn Trajectory, duration_s: f64, n: usize) -> Vec<Poly4d> {
    let n = n.clamp(1, MAX_PIECES);
    let mut knots = vec![0.0];
    knots.extend(jumps(reference, duration_s).into_iter().take(n - 1));
    knots.push(duration_s);
    knots.dedup_by(|b, a| *b - *a < 1e-3);
    let segments: Vec<(f64, f64)> = knots.windows(2).map(|w| (w[0], w[1])).collect();
    // Pieces per segment: one each, the rest by length.
    let spare = n - segments.len();
    let mut counts: Vec<usize> = segments
        .iter()
        .map(|(a, b)| 1 + ((b - a) / duration_s * spare as f64).floor() as usize)
        .collect();
    while counts.iter().sum::<usize>() < n {
        let longest = (0..segments.len())
            .max_by(|&i, &j| {
                let per = |k: usize| (segments[k].1 - segments[k].0) / counts[k] as f64;
                per(i).total_cmp(&per(j))
            })
            .unwrap_or(0);
        counts[longest] += 1;
    }
    let inside = 1e-7;
    let ends = |t: f64| {
        let s = reference.sample(t);
        let mut e = [[0.0; 4]; 4];
        for (i, ax) in e.iter_mut().enumerate().take(3) {
            *ax = [s.pos[i], s.vel[i], s.acc[i], s.jerk[i]];
        }
        e[3] = [s.yaw, s.yaw_rate, s.yaw_acc, 0.0];
        e
    };
    let mut pieces = Vec::with_capacity(n);
    for ((t0, t1), count) in segments.iter().zip(counts) {
        let d = (t1 - t0) / count as f64;
        for k in 0..count {
            let a = ends(t0 + k as f64 * d + inside);
            let b = ends(t0 + (k + 1) as f64 * d - inside);
            let mut piece = Poly4d {
                duration: d as f32,
                ..Poly4d::default()
            };
            for axis in 0..4 {
                piece.p[axis] = hermite7(a[axis], b[axis], d).map(|v| v as f32);
            }
            pieces.push(piece);
        }
    }
    pieces
}

/// The high-level commander's entry points.
#[derive(Clone, Copy)]
pub(crate) struct HlcApi {
    set_time_us: unsafe extern "C" fn(u64),
    init: unsafe extern "C" fn(),
    upload: unsafe extern "C" fn(u8, *const Poly4d, u8) -> i32,
    start: unsafe extern "C" fn(u8, f32, i32, i32) -> i32,
    takeoff: unsafe extern "C" fn(f32, f32) -> i32,
    land: unsafe extern "C" fn(f32, f32) -> i32,
    go_to: unsafe extern "C" fn(f32, f32, f32, f32, f32, i32) -> i32,
    setpoint: unsafe extern "C" fn(*mut Setpoint, *const State, u32) -> i32,
    poly4d_size: unsafe extern "C" fn() -> usize,
    read_trajectory: nanompc_cf::ffi::firmware::ReadTrajectory,
}

impl HlcApi {
    /// The entry points of `lib`.
    pub(crate) fn load(lib: &libloading::Library, path: &std::path::Path) -> Result<Self, Error> {
        use crate::app::symbol;
        let api = Self {
            set_time_us: symbol(lib, path, "nsil_set_time_us")?,
            init: symbol(lib, path, "nsil_hlc_init")?,
            upload: symbol(lib, path, "nsil_hlc_upload")?,
            start: symbol(lib, path, "nsil_hlc_start")?,
            takeoff: symbol(lib, path, "nsil_hlc_takeoff")?,
            land: symbol(lib, path, "nsil_hlc_land")?,
            go_to: symbol(lib, path, "nsil_hlc_go_to")?,
            setpoint: symbol(lib, path, "nsil_hlc_setpoint")?,
            poly4d_size: symbol(lib, path, "nsil_poly4d_size")?,
            read_trajectory: symbol(lib, path, "crtpCommanderHighLevelReadTrajectory")?,
        };
        // SAFETY: no arguments, returns a constant.
        let n = unsafe { (api.poly4d_size)() };
        if n != size_of::<Poly4d>() {
            return Err(Error::Interface {
                what: format!(
                    "struct poly4d is {n} B in the firmware, {} B in nanompc",
                    size_of::<Poly4d>()
                ),
            });
        }
        Ok(api)
    }
}

/// A command the high-level commander refused (its return code, an errno value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refused {
    /// The command.
    pub what: &'static str,
    /// The code.
    pub code: i32,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the high-level commander refused {} (code {})",
            self.what, self.code
        )
    }
}

impl std::error::Error for Refused {}

fn check(what: &'static str, code: i32) -> Result<(), Refused> {
    if code == 0 {
        Ok(())
    } else {
        Err(Refused { what, code })
    }
}

impl Firmware {
    /// The firmware's own `crtpCommanderHighLevelReadTrajectory`, for the out-of-tree
    /// controller's look at the uploaded trajectory
    /// (`nanompc_cf::ffi::firmware::set_host_trajectory_reader`). Valid while this library is
    /// loaded.
    pub fn host_trajectory_reader(&self) -> nanompc_cf::ffi::firmware::ReadTrajectory {
        self.hlc.read_trajectory
    }

    /// The firmware's clock (`usecTimestamp`), which the high-level commander reads.
    pub fn set_time_us(&mut self, t_us: u64) {
        // SAFETY: sets a static of the library.
        unsafe { (self.hlc.set_time_us)(t_us) }
    }

    /// `crtpCommanderHighLevelInit`.
    pub fn hlc_init(&mut self) {
        // SAFETY: no arguments; idempotent in the firmware.
        unsafe { (self.hlc.init)() }
    }

    /// cflib's `upload_trajectory` and `define_trajectory(id, 0, n)`: the pieces written to the
    /// trajectory memory and defined as trajectory `id`.
    pub fn hlc_upload(&mut self, id: u8, pieces: &[Poly4d]) -> Result<(), Refused> {
        if pieces.is_empty() || pieces.len() > MAX_PIECES {
            return Err(Refused {
                what: "the upload (1 to 31 pieces fit)",
                code: pieces.len() as i32,
            });
        }
        // SAFETY: `pieces` holds `len` structs of the firmware's layout (checked at load).
        let r = unsafe { (self.hlc.upload)(id, pieces.as_ptr(), pieces.len() as u8) };
        check("the upload", r)
    }

    /// `start_trajectory(id, time_scale, relative, reversed)`, at the firmware's current time.
    pub fn hlc_start(
        &mut self,
        id: u8,
        time_scale: f32,
        relative: bool,
        reversed: bool,
    ) -> Result<(), Refused> {
        // SAFETY: plain values.
        let r =
            unsafe { (self.hlc.start)(id, time_scale, i32::from(relative), i32::from(reversed)) };
        check("start_trajectory", r)
    }

    /// `land(height, duration)`.
    pub fn hlc_land(&mut self, height_m: f32, duration_s: f32) -> Result<(), Refused> {
        // SAFETY: plain values.
        check("land", unsafe { (self.hlc.land)(height_m, duration_s) })
    }

    /// `takeoff(height, duration)`.
    pub fn hlc_takeoff(&mut self, height_m: f32, duration_s: f32) -> Result<(), Refused> {
        // SAFETY: plain values.
        check("takeoff", unsafe {
            (self.hlc.takeoff)(height_m, duration_s)
        })
    }

    /// `go_to(x, y, z, yaw, duration, relative)`.
    pub fn hlc_go_to(
        &mut self,
        pos: [f32; 3],
        yaw_rad: f32,
        duration_s: f32,
        relative: bool,
    ) -> Result<(), Refused> {
        // SAFETY: plain values.
        let r = unsafe {
            (self.hlc.go_to)(
                pos[0],
                pos[1],
                pos[2],
                yaw_rad,
                duration_s,
                i32::from(relative),
            )
        };
        check("go_to", r)
    }

    /// `crtpCommanderHighLevelGetSetpoint` at stabilizer tick `tick`: whether it gave a new
    /// setpoint (at 100 Hz, while a plan runs) into `setpoint`.
    pub fn hlc_setpoint(&mut self, setpoint: &mut Setpoint, state: &State, tick: u32) -> bool {
        // SAFETY: live structs of the firmware's layout.
        unsafe { (self.hlc.setpoint)(setpoint, state, tick) != 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(c: &[f32; 8], tau: f64, deriv: usize) -> f64 {
        eval64(&c.map(f64::from), tau, deriv)
    }

    fn eval64(c: &[f64; 8], tau: f64, deriv: usize) -> f64 {
        (deriv..8)
            .map(|k| {
                let f: f64 = (0..deriv).map(|i| (k - i) as f64).product();
                f * c[k] * tau.powi((k - deriv) as i32)
            })
            .sum()
    }

    #[test]
    fn pieces_match_the_reference_and_its_derivatives() {
        let h = nanompc_traj::Helix::REFERENCE;
        let pieces = pieces_of(&h, 12.0, MAX_PIECES);
        assert_eq!(pieces.len(), 31);
        let d = 12.0 / 31.0;
        let mut worst = [0.0f64; 4];
        for (k, p) in pieces.iter().enumerate() {
            for m in 0..=10 {
                let tau = d * m as f64 / 10.0;
                let s = h.sample(k as f64 * d + tau);
                for i in 0..3 {
                    let want = [s.pos[i], s.vel[i], s.acc[i], s.jerk[i]];
                    for (o, w) in want.iter().enumerate() {
                        worst[o] = worst[o].max((eval(&p.p[i], tau, o) - w).abs());
                    }
                }
            }
        }
        // f32 coefficients: position to a few micrometres, derivatives to f32 rounding times
        // the powers of 1/d (the helix's own values are at most 1 m, 1.05 m/s, 1.1 m/s^2).
        assert!(worst[0] < 5e-6, "{worst:?}");
        assert!(worst[1] < 5e-5, "{worst:?}");
        assert!(worst[2] < 5e-4, "{worst:?}");
        assert!(worst[3] < 5e-3, "{worst:?}");
    }

    #[test]
    fn a_jump_in_velocity_gets_a_knot() {
        // At rest until 1 s, then at 1 m/s along x: the knot at the jump keeps both sides exact.
        struct Start;
        impl Trajectory for Start {
            fn sample(&self, t: f64) -> nanompc_traj::Sample {
                let mut s = nanompc_traj::Sample::at_rest([0.0, 0.0, 1.0], 0.0);
                if t >= 1.0 {
                    s.pos[0] = t - 1.0;
                    s.vel[0] = 1.0;
                }
                s
            }
        }
        let pieces = pieces_of(&Start, 3.0, 7);
        assert_eq!(pieces.len(), 7);
        let total: f32 = pieces.iter().map(|p| p.duration).sum();
        assert!((total - 3.0).abs() < 1e-5);
        // The pieces before the knot are at rest, those after move at 1 m/s.
        let mut t = 0.0f64;
        for p in &pieces {
            let mid = t + f64::from(p.duration) / 2.0;
            let v = eval(&p.p[0], f64::from(p.duration) / 2.0, 1);
            let want = if mid < 1.0 { 0.0 } else { 1.0 };
            assert!((v - want).abs() < 1e-5, "at {mid}: {v}");
            t += f64::from(p.duration);
        }
    }

    #[test]
    fn a_piece_interpolates_its_end_conditions() {
        let c = hermite7([1.0, -2.0, 3.0, 4.0], [0.5, 1.0, -1.0, 2.0], 0.7);
        for (o, w) in [1.0, -2.0, 3.0, 4.0].iter().enumerate() {
            assert!(
                (eval64(&c, 0.0, o) - w).abs() < 1e-12,
                "derivative {o} at 0"
            );
        }
        for (o, w) in [0.5, 1.0, -1.0, 2.0].iter().enumerate() {
            assert!(
                (eval64(&c, 0.7, o) - w).abs() < 1e-9,
                "derivative {o} at the end"
            );
        }
    }
}
