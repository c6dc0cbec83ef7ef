//! The uploaded trajectory ahead of the setpoint: the high-level commander's trajectory memory
//! read back (`crtpCommanderHighLevelReadTrajectory`, public in an unmodified firmware) and the
//! current setpoint located on its pieces.
//!
//! The firmware keeps which trajectory runs, from when and with which offset to itself
//! (`crtp_commander_high_level.c`); what it does publish is the memory a client's
//! `upload_trajectory` wrote (`poly4d` pieces, 132 B each, from offset 0) and, every 10 ms, the
//! setpoint: the planner's polynomials and their derivatives at this instant. [`Tracker`] finds
//! the piece, local time, rate and direction whose velocity, acceleration and jerk are the
//! setpoint's. `start_trajectory`'s time scale `s` stretches time (velocity `p'(tau) / s`,
//! acceleration `p''(tau) / s^2`, jerk `p'''(tau) / s^3`), so the local time and the rate `1 / s`
//! are fitted to the setpoint's velocity and acceleration (Gauss-Newton); a reversed trajectory
//! plays the pieces from the last backwards (velocity and jerk change sign). The match is
//! offset-free: a trajectory started relative to the current position differs only by a
//! constant, which becomes the position offset. On a shape that repeats, the place at the
//! trajectory's own coordinates is taken, else the one nearest the start of its run of joined
//! pieces (a trajectory is located at its first moving setpoint). From then on it is followed
//! from one NMPC period to the next (the elapsed time at the rate found, then a refinement).
//! Ahead of the setpoint the horizon is the polynomials themselves as the planner plays them,
//! through consecutive pieces that join, held at the end.
//!
//! A setpoint that matches no piece (the commander's own takeoff, go-to and land plans, a stream
//! from a PC, a trajectory started with `relative_yaw`, which rotates it) leaves the tracker
//! unlocked; the caller then builds the horizon from the setpoint itself ([`crate::horizon`]).

use crate::horizon::FlatSetpoint;
use nanompc_onboard::reference::Poly4d;

/// Bytes of one piece in the trajectory memory.
pub const PIECE_BYTES: usize = 132;
/// Pieces the 4,096 B trajectory memory holds.
pub const MEM_PIECES: usize = 31;

/// Locking tolerances: velocity (m/s), acceleration (m/s^2), jerk (m/s^3) between the setpoint
/// and the piece (f32 polynomials of the same coefficients agree far better; a go-to or another
/// trajectory does not come this close).
const TOL_V: f32 = 0.01;
const TOL_A: f32 = 0.05;
const TOL_J: f32 = 0.5;
/// Below this speed a setpoint is not located (a hover matches any stationary point).
const MIN_SPEED_M_S: f32 = 0.05;
/// A setpoint at rest is still where the located trajectory stopped within this, m.
const REST_M: f32 = 0.01;
/// Pieces join when the end of one is the start of the next within this, m.
const JOIN_M: f32 = 1e-3;

/// Where the pieces come from.
pub trait PieceSource {
    /// Piece `k` of the memory, if it reads and its duration is a plausible one (0 to 100 s).
    fn piece(&self, k: usize) -> Option<Poly4d>;
}

/// Value and the first three derivatives of axis `axis` of `p` at local time `tau`. Not
/// inlined: it is called from many places, and one copy is enough on the MCU.
#[inline(never)]
pub fn eval3(p: &Poly4d, axis: usize, tau: f32) -> [f32; 4] {
    let c = &p.p[axis];
    let mut d = [0.0f32; 4];
    // Horner for the value and each derivative (falling factorials k!/(k-m)!).
    for (m, out) in d.iter_mut().enumerate() {
        let mut acc = 0.0f32;
        for k in (m..8).rev() {
            let f: f32 = (0..m).map(|i| (k - i) as f32).product();
            acc = acc * tau + f * c[k];
        }
        *out = acc;
    }
    d
}

#[inline(never)]
fn flat_at(p: &Poly4d, tau: f32) -> FlatSetpoint {
    let mut s = FlatSetpoint::default();
    for i in 0..3 {
        let d = eval3(p, i, tau);
        s.pos[i] = d[0];
        s.vel[i] = d[1];
        s.acc[i] = d[2];
        s.jerk[i] = d[3];
    }
    let y = eval3(p, 3, tau);
    s.yaw_rad = y[0];
    s.yaw_rate_rad_s = y[1];
    s
}

fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|i| (a[i] - b[i]) * (a[i] - b[i])).sum()
}

/// `f` (a piece's flat output at `tau`) as the planner plays it: in direction `sign` (1
/// forward, -1 reversed) at `rate` pieces' seconds per second (`1 / time_scale`): velocity
/// `sign rate p'`, acceleration `rate^2 p''`, jerk `sign rate^3 p'''`, yaw rate `sign rate yaw'`.
fn played(mut f: FlatSetpoint, sign: f32, rate: f32) -> FlatSetpoint {
    let (v, a, j) = (sign * rate, rate * rate, sign * rate * rate * rate);
    for i in 0..3 {
        f.vel[i] *= v;
        f.acc[i] *= a;
        f.jerk[i] *= j;
    }
    f.yaw_rate_rad_s *= v;
    f
}

/// The rates (`1 / time_scale`) the tracker accepts: time scales 0.05 to 20.
const RATE_MIN: f32 = 0.05;
const RATE_MAX: f32 = 20.0;
/// Weight of the acceleration residual against the velocity's in the fit of `(tau, rate)`, s.
const W_ACC: f32 = 0.3;
/// An offset below this (m) is a trajectory started at its own coordinates (not relative):
/// preferred where a repeating shape matches in several places.
const EXACT_M: f32 = 5e-3;

/// The setpoint's place on the uploaded pieces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracker {
    /// Located.
    pub locked: bool,
    /// The piece.
    pub piece: usize,
    /// Local time on it (the piece's own time, unscaled), s.
    pub tau: f32,
    /// The pieces' seconds per second of flight: `1 / time_scale` of `start_trajectory`,
    /// estimated from the setpoints.
    pub rate: f32,
    /// Played backwards (`start_trajectory(.., reversed=True)`).
    pub reversed: bool,
    /// Position offset (setpoint minus polynomial), m.
    pub offset: [f32; 3],
    /// Yaw offset, rad.
    pub yaw_offset: f32,
    /// Stamp (ms) of the setpoint last located.
    pub stamp: u32,
}

impl Default for Tracker {
    fn default() -> Self {
        Self {
            locked: false,
            piece: 0,
            tau: 0.0,
            rate: 1.0,
            reversed: false,
            offset: [0.0; 3],
            yaw_offset: 0.0,
            stamp: 0,
        }
    }
}

/// A place on the pieces: piece, local time, rate, direction.
#[derive(Clone, Copy, Debug)]
struct Place {
    k: usize,
    tau: f32,
    rate: f32,
    sign: f32,
}

impl Place {
    fn flat(&self, p: &Poly4d) -> FlatSetpoint {
        played(flat_at(p, self.tau), self.sign, self.rate)
    }

    /// Gauss-Newton steps on the velocity and acceleration residuals in `(tau, rate)`, `tau`
    /// kept in `[0, duration]` and `rate` in the accepted range.
    fn refine(mut self, p: &Poly4d, s: &FlatSetpoint) -> Self {
        for _ in 0..4 {
            let f = flat_at(p, self.tau);
            let (d, r) = (self.sign, self.rate);
            let (mut a11, mut a12, mut a22, mut g1, mut g2) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
            for i in 0..3 {
                // Velocity row: d r p' - v; acceleration row: W (r^2 p'' - a); with their
                // derivatives in tau and in r.
                let rows = [
                    (d * r * f.vel[i] - s.vel[i], d * r * f.acc[i], d * f.vel[i]),
                    (
                        W_ACC * (r * r * f.acc[i] - s.acc[i]),
                        W_ACC * r * r * f.jerk[i],
                        W_ACC * 2.0 * r * f.acc[i],
                    ),
                ];
                for (e, jt, jr) in rows {
                    a11 += jt * jt;
                    a12 += jt * jr;
                    a22 += jr * jr;
                    g1 += jt * e;
                    g2 += jr * e;
                }
            }
            // A little damping: along a straight, steady segment `tau` is not determined and
            // stays where the elapsed time put it.
            let damp = 1e-6 * (a11 + a22) + 1e-12;
            let (a11, a22) = (a11 + damp, a22 + damp);
            let det = a11 * a22 - a12 * a12;
            if !(det > 0.0) {
                break;
            }
            let dt = -(a22 * g1 - a12 * g2) / det;
            let dr = -(a11 * g2 - a12 * g1) / det;
            self.tau = (self.tau + dt).clamp(0.0, p.duration);
            self.rate = (self.rate + dr).clamp(RATE_MIN, RATE_MAX);
        }
        self
    }

    /// Whether this place on `p` is the setpoint `s` (velocity, acceleration and jerk).
    fn matches(&self, p: &Poly4d, s: &FlatSetpoint) -> bool {
        let f = self.flat(p);
        dist2(f.vel, s.vel) < TOL_V * TOL_V
            && dist2(f.acc, s.acc) < TOL_A * TOL_A
            && dist2(f.jerk, s.jerk) < TOL_J * TOL_J
    }

    /// Moves on by `dt_s` of flight through the pieces (forward: the next ones; reversed: the
    /// previous ones; with `join` only through pieces that join). Past the end: false, and the
    /// place is the end.
    fn advance<S: PieceSource + ?Sized>(
        &mut self,
        src: &S,
        p: &mut Poly4d,
        dt_s: f32,
        join: bool,
    ) -> bool {
        self.tau += self.sign * self.rate * dt_s;
        loop {
            if self.sign > 0.0 && self.tau > p.duration {
                let next = src.piece(self.k + 1);
                match next.filter(|n| !join || joins(p, n)) {
                    Some(n) => {
                        self.tau -= p.duration;
                        self.k += 1;
                        *p = n;
                    }
                    None => {
                        self.tau = p.duration;
                        return false;
                    }
                }
            } else if self.sign < 0.0 && self.tau < 0.0 {
                let prev = self.k.checked_sub(1).and_then(|k| src.piece(k));
                match prev.filter(|n| !join || joins(n, p)) {
                    Some(n) => {
                        self.tau += n.duration;
                        self.k -= 1;
                        *p = n;
                    }
                    None => {
                        self.tau = 0.0;
                        return false;
                    }
                }
            } else {
                return true;
            }
        }
    }

    /// Seconds of the pieces' own time from the start of the run of joined pieces this place is
    /// on, in its direction (forward: from the run's first piece; reversed: from its last
    /// piece's end).
    fn since_start<S: PieceSource + ?Sized>(&self, src: &S, p: &Poly4d) -> f32 {
        let forward = self.sign > 0.0;
        let mut t = if forward {
            self.tau
        } else {
            p.duration - self.tau
        };
        let (mut cur, mut k) = (*p, self.k);
        loop {
            let kn = if forward {
                k.checked_sub(1)
            } else {
                Some(k + 1)
            };
            let Some((kn, n)) = kn.and_then(|kn| src.piece(kn).map(|n| (kn, n))) else {
                break;
            };
            if !(if forward {
                joins(&n, &cur)
            } else {
                joins(&cur, &n)
            }) {
                break;
            }
            t += n.duration;
            (cur, k) = (n, kn);
        }
        t
    }
}

/// Whether `b` starts where `a` ends.
fn joins(a: &Poly4d, b: &Poly4d) -> bool {
    let end = flat_at(a, a.duration).pos;
    dist2(end, flat_at(b, 0.0).pos) < JOIN_M * JOIN_M
}

impl Tracker {
    fn place(&self) -> Place {
        Place {
            k: self.piece,
            tau: self.tau,
            rate: self.rate,
            sign: if self.reversed { -1.0 } else { 1.0 },
        }
    }

    fn lock_at(&mut self, p: &Poly4d, at: &Place, s: &FlatSetpoint, stamp: u32) {
        let f = flat_at(p, at.tau);
        self.locked = true;
        self.piece = at.k;
        self.tau = at.tau;
        self.rate = at.rate;
        self.reversed = at.sign < 0.0;
        self.offset = core::array::from_fn(|i| s.pos[i] - f.pos[i]);
        self.yaw_offset = s.yaw_rad - f.yaw_rad;
        self.stamp = stamp;
    }

    /// Locates the setpoint `s` of stamp `stamp` (ms): from the last place moved on by the time
    /// elapsed (at the rate and in the direction found), else by a search over every piece,
    /// fitting the local time and the rate to the setpoint's velocity and acceleration, in the
    /// direction its velocity gives. Where several places match (a shape that repeats), one at
    /// the trajectory's own coordinates is taken, else the one nearest the start of its run of
    /// joined pieces: a trajectory is located at its first moving setpoint and followed from
    /// there, not one period on. Returns whether it is located.
    #[inline(never)]
    pub fn update<S: PieceSource + ?Sized>(
        &mut self,
        src: &S,
        s: &FlatSetpoint,
        stamp: u32,
    ) -> bool {
        let speed2 = s.vel.iter().map(|v| v * v).sum::<f32>();
        if self.locked {
            let mut at = self.place();
            if let Some(mut p) = src.piece(at.k) {
                let dt_s = stamp.wrapping_sub(self.stamp) as f32 * 1e-3;
                let on = at.advance(src, &mut p, dt_s, false);
                if on {
                    let t = at.refine(&p, s);
                    if t.matches(&p, s) {
                        self.lock_at(&p, &t, s, stamp);
                        return true;
                    }
                }
                // At rest at the end of the trajectory: stay where it ended, while the setpoint
                // is still and there (a landing that starts from there is not: its
                // acceleration and jerk grow at once).
                let end = self.shifted(flat_at(&p, at.tau)).pos;
                let still = dist2(s.acc, [0.0; 3]) < TOL_A * TOL_A
                    && dist2(s.jerk, [0.0; 3]) < TOL_J * TOL_J;
                if speed2 < MIN_SPEED_M_S * MIN_SPEED_M_S
                    && still
                    && dist2(end, s.pos) < REST_M * REST_M
                {
                    (self.piece, self.tau, self.stamp) = (at.k, at.tau, stamp);
                    return true;
                }
            }
            self.locked = false;
        }
        if speed2 < MIN_SPEED_M_S * MIN_SPEED_M_S {
            return false;
        }
        // (off its own coordinates, time from the start of its run, the place)
        let mut best: Option<(bool, f32, Place)> = None;
        for k in 0..MEM_PIECES {
            let Some(p) = src.piece(k) else { break };
            for m in 0..=16 {
                let tau = p.duration * m as f32 / 16.0;
                let f = flat_at(&p, tau);
                let v2: f32 = f.vel.iter().map(|v| v * v).sum();
                if v2 < 1e-8 {
                    continue;
                }
                // The direction from the velocity's sense, the rate from its length; a sample
                // whose velocity points more than 45 degrees off the setpoint's (either sense)
                // is not refined (16 samples a piece: the nearest one is far closer).
                let dot: f32 = (0..3).map(|i| f.vel[i] * s.vel[i]).sum();
                if dot * dot < 0.5 * v2 * speed2 {
                    continue;
                }
                let sign = if dot >= 0.0 { 1.0 } else { -1.0 };
                let rate = (sign * dot / v2).clamp(RATE_MIN, RATE_MAX);
                let at = Place { k, tau, rate, sign }.refine(&p, s);
                if !at.matches(&p, s) {
                    continue;
                }
                let off = dist2(s.pos, flat_at(&p, at.tau).pos) >= EXACT_M * EXACT_M;
                let key = (off, at.since_start(src, &p));
                if best.is_none_or(|b| key < (b.0, b.1)) {
                    best = Some((key.0, key.1, at));
                }
            }
        }
        if let Some((_, _, at)) = best
            && let Some(p) = src.piece(at.k)
        {
            self.lock_at(&p, &at, s, stamp);
            return true;
        }
        false
    }

    /// The trajectory `ahead_s` of flight after the located setpoint, with the offsets, as the
    /// planner plays it (direction and rate): through the pieces that join, held at rest at the
    /// end.
    #[inline(never)]
    pub fn ahead<S: PieceSource + ?Sized>(&self, src: &S, ahead_s: f32) -> Option<FlatSetpoint> {
        let mut at = self.place();
        let mut p = src.piece(at.k)?;
        if at.advance(src, &mut p, ahead_s, true) {
            return Some(self.shifted(at.flat(&p)));
        }
        let mut f = flat_at(&p, at.tau);
        f.vel = [0.0; 3];
        f.acc = [0.0; 3];
        f.jerk = [0.0; 3];
        f.yaw_rate_rad_s = 0.0;
        Some(self.shifted(f))
    }

    fn shifted(&self, mut f: FlatSetpoint) -> FlatSetpoint {
        for i in 0..3 {
            f.pos[i] += self.offset[i];
        }
        f.yaw_rad += self.yaw_offset;
        f
    }
}

/// `crtpCommanderHighLevelReadTrajectory(offset, length, destination)`: whether it copied
/// `length` bytes of the trajectory memory from `offset` to `destination`.
///
/// # Safety
/// `destination` valid for `length` bytes of writes.
pub type ReadFn = unsafe fn(u32, u32, *mut u8) -> bool;

/// Reads pieces through a function with `crtpCommanderHighLevelReadTrajectory`'s signature.
#[derive(Clone, Copy, Debug)]
pub struct MemReader(pub ReadFn);

impl PieceSource for MemReader {
    fn piece(&self, k: usize) -> Option<Poly4d> {
        if k >= MEM_PIECES {
            return None;
        }
        let mut p = Poly4d::default();
        // SAFETY: `p` is PIECE_BYTES of plain f32s (asserted below); any bytes are a value.
        let ok = unsafe {
            (self.0)(
                (k * PIECE_BYTES) as u32,
                PIECE_BYTES as u32,
                (&mut p as *mut Poly4d).cast(),
            )
        };
        (ok && p.duration > 0.0 && p.duration < 100.0).then_some(p)
    }
}

impl PieceSource for [Poly4d] {
    fn piece(&self, k: usize) -> Option<Poly4d> {
        self.get(k)
            .copied()
            .filter(|p| p.duration > 0.0 && p.duration < 100.0)
    }
}

const _: () = assert!(core::mem::size_of::<Poly4d>() == PIECE_BYTES);

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` joined pieces of `h` s: a circle of radius 1 at `w` rad/s about the origin at 1 m
    /// height, climbing `climb` m/s, each piece the Taylor polynomial about its start (within
    /// 4e-6 m of the circle for `w h` up to 0.8, so consecutive pieces join).
    fn circle(w: f32, h: f32, n: usize, climb: f32) -> std::vec::Vec<Poly4d> {
        let piece = |t0: f32| {
            let mut p = Poly4d {
                duration: h,
                ..Poly4d::default()
            };
            let (s, c) = (libm::sinf(w * t0), libm::cosf(w * t0));
            let mut fact = 1.0;
            for k in 0..8 {
                if k > 0 {
                    fact *= k as f32;
                }
                let wk = libm::powf(w, k as f32);
                // d^k/dt^k of cos and sin at t0.
                let (dc, ds) = match k % 4 {
                    0 => (c, s),
                    1 => (-s, c),
                    2 => (-c, -s),
                    _ => (s, -c),
                };
                p.p[0][k] = wk * dc / fact;
                p.p[1][k] = wk * ds / fact;
            }
            p.p[2][0] = 1.0 + climb * t0;
            p.p[2][1] = climb;
            p
        };
        (0..n).map(|i| piece(i as f32 * h)).collect()
    }

    fn circle_pieces() -> std::vec::Vec<Poly4d> {
        circle(2.0, 0.5, 2, 0.0)
    }

    /// The firmware's `poly4d_stretchtime` (pptraj.c): `c_k / s^k`, duration `s` times.
    fn stretched(p: &Poly4d, scale: f32) -> Poly4d {
        let mut q = *p;
        for axis in &mut q.p {
            let mut f = 1.0;
            for c in axis.iter_mut() {
                *c *= f;
                f /= scale;
            }
        }
        q.duration *= scale;
        q
    }

    /// The setpoint of `pieces` started with `time_scale` (and `reversed`), `t` s after the
    /// start, as pptraj.c's `piecewise_eval` / `piecewise_eval_reversed` compute it: the piece
    /// stretched, and for the reverse reflected (odd coefficients negated) and evaluated at
    /// `t - duration`.
    fn planner(pieces: &[Poly4d], time_scale: f32, reversed: bool, mut t: f32) -> FlatSetpoint {
        let order: std::vec::Vec<&Poly4d> = if reversed {
            pieces.iter().rev().collect()
        } else {
            pieces.iter().collect()
        };
        for p in order {
            let mut q = stretched(p, time_scale);
            if t <= q.duration {
                if !reversed {
                    return flat_at(&q, t);
                }
                for axis in &mut q.p {
                    for c in axis.iter_mut().skip(1).step_by(2) {
                        *c = -*c;
                    }
                }
                return flat_at(&q, t - q.duration);
            }
            t -= q.duration;
        }
        panic!("past the end");
    }

    fn assert_flat_close(a: &FlatSetpoint, b: &FlatSetpoint, tol_pos: f32, tol_vel: f32) {
        for i in 0..3 {
            assert!((a.pos[i] - b.pos[i]).abs() < tol_pos, "{a:?}\n{b:?}");
            assert!((a.vel[i] - b.vel[i]).abs() < tol_vel, "{a:?}\n{b:?}");
            assert!((a.acc[i] - b.acc[i]).abs() < 4.0 * tol_vel, "{a:?}\n{b:?}");
        }
    }

    #[test]
    fn a_setpoint_on_the_pieces_is_located_followed_and_looked_ahead() {
        let pieces = circle_pieces();
        let mut t = Tracker::default();
        // The setpoint at 0.3 s on the first piece, of a trajectory started 0.2 m off in x.
        let mut s = flat_at(&pieces[0], 0.3);
        s.pos[0] += 0.2;
        assert!(t.update(&pieces[..], &s, 1000));
        assert_eq!((t.piece, t.reversed), (0, false));
        assert!((t.tau - 0.3).abs() < 1e-4, "{t:?}");
        assert!((t.rate - 1.0).abs() < 1e-4, "{t:?}");
        assert!((t.offset[0] - 0.2).abs() < 1e-5);
        // 0.4 s later (onto the second piece): followed from the elapsed time.
        let mut s2 = flat_at(&pieces[1], 0.2);
        s2.pos[0] += 0.2;
        assert!(t.update(&pieces[..], &s2, 1400));
        assert_eq!(t.piece, 1);
        assert!((t.tau - 0.2).abs() < 1e-4, "{t:?}");
        // Ahead: the circle itself, with the offset; past the end, held at rest.
        let a = t.ahead(&pieces[..], 0.1).unwrap();
        let want = flat_at(&pieces[1], 0.3);
        assert!((a.pos[0] - want.pos[0] - 0.2).abs() < 1e-5);
        assert!((a.vel[1] - want.vel[1]).abs() < 1e-5);
        let end = t.ahead(&pieces[..], 5.0).unwrap();
        assert_eq!(end.vel, [0.0; 3]);
        assert!((end.pos[1] - flat_at(&pieces[1], 0.5).pos[1]).abs() < 1e-6);
        // The planner's rest at the end, 0.3 s after the last lock: still located, held there;
        // a landing from there, 2 cm lower at 1 cm/s: not.
        let mut rest = flat_at(&pieces[1], 0.5);
        rest.pos[0] += 0.2;
        rest.vel = [0.0; 3];
        rest.acc = [0.0; 3];
        rest.jerk = [0.0; 3];
        let mut u = t;
        assert!(u.update(&pieces[..], &rest, 1700));
        assert!(u.update(&pieces[..], &rest, 1800));
        let mut landing = rest;
        landing.pos[2] -= 0.02;
        landing.vel[2] = -0.01;
        assert!(!u.update(&pieces[..], &landing, 1900));
        assert!(!u.locked);
    }

    /// `start_trajectory(time_scale = 2)` (twice as slow) and 0.5 (twice as fast): the rate is
    /// found from the setpoints, the place followed across the pieces at that rate, and the
    /// horizon ahead is the planner's own setpoint there (velocity `p'/s`, acceleration
    /// `p''/s^2`).
    #[test]
    fn a_time_scaled_trajectory_is_located_and_followed_at_its_rate() {
        let pieces = circle_pieces();
        for scale in [2.0f32, 0.5, 1.37] {
            let mut t = Tracker::default();
            // 0.35 of piece 0's own 0.5 s: flight time 0.35 scale.
            let t0 = 0.35 * scale;
            assert!(
                t.update(&pieces[..], &planner(&pieces, scale, false, t0), 2000),
                "{scale}"
            );
            assert_eq!((t.piece, t.reversed), (0, false));
            assert!((t.tau - 0.35).abs() < 1e-4, "{scale}: {t:?}");
            assert!((t.rate - 1.0 / scale).abs() < 1e-4, "{scale}: {t:?}");
            // 0.3 s of the pieces' time later, on piece 1 at 0.15 s.
            let t1 = t0 + 0.3 * scale;
            let ms = 2000 + libm::roundf(0.3 * scale * 1000.0) as u32;
            assert!(t.update(&pieces[..], &planner(&pieces, scale, false, t1), ms));
            assert_eq!(t.piece, 1, "{scale}");
            assert!((t.tau - 0.15).abs() < 1e-4, "{scale}: {t:?}");
            for ahead in [0.05f32, 0.2] {
                let a = t.ahead(&pieces[..], ahead * scale).unwrap();
                let want = planner(&pieces, scale, false, t1 + ahead * scale);
                assert_flat_close(&a, &want, 1e-4, 1e-3);
            }
        }
    }

    /// `start_trajectory(reversed = True)`, also time-scaled: the last piece played backwards
    /// first; followed back onto the previous piece; held at rest at the start of the first.
    #[test]
    fn a_reversed_trajectory_is_located_and_followed_backwards() {
        let pieces = circle_pieces();
        for scale in [1.0f32, 1.5] {
            let mut t = Tracker::default();
            let t0 = 0.2 * scale;
            assert!(t.update(&pieces[..], &planner(&pieces, scale, true, t0), 500));
            assert_eq!((t.piece, t.reversed), (1, true), "{scale}: {t:?}");
            assert!((t.tau - 0.3).abs() < 1e-4, "{scale}: {t:?}");
            assert!((t.rate - 1.0 / scale).abs() < 1e-4, "{scale}: {t:?}");
            assert!(t.offset.iter().all(|o| o.abs() < 1e-5), "{t:?}");
            // 0.5 s of the pieces' time on: piece 0 at 0.3 s.
            let t1 = t0 + 0.5 * scale;
            let ms = 500 + libm::roundf(0.5 * scale * 1000.0) as u32;
            assert!(t.update(&pieces[..], &planner(&pieces, scale, true, t1), ms));
            assert_eq!((t.piece, t.reversed), (0, true), "{scale}: {t:?}");
            assert!((t.tau - 0.3).abs() < 1e-4, "{scale}: {t:?}");
            let a = t.ahead(&pieces[..], 0.1 * scale).unwrap();
            assert_flat_close(
                &a,
                &planner(&pieces, scale, true, t1 + 0.1 * scale),
                1e-4,
                1e-3,
            );
            // Past the start of the first piece: at rest there.
            let end = t.ahead(&pieces[..], 2.0 * scale).unwrap();
            assert_eq!(end.vel, [0.0; 3]);
            assert!((end.pos[0] - 1.0).abs() < 1e-5 && end.pos[1].abs() < 1e-5);
        }
    }

    /// A shape that repeats: two turns of a circle (16 pieces of 0.25 s at pi rad/s). The
    /// setpoint of the first turn matches the second turn's pieces too: located on the first,
    /// near the start of the run, started where it is or 0.5 m off; on a climbing helix the
    /// place at the trajectory's own coordinates (the second turn) wins.
    #[test]
    fn a_repeating_shape_is_located_from_the_start_not_one_period_on() {
        let w = core::f32::consts::PI;
        let flat = circle(w, 0.25, 16, 0.0);
        // The two turns' pieces are the same polynomials (to rounding).
        assert!((flat[1].p[0][1] - flat[9].p[0][1]).abs() < 1e-5);
        for off in [0.0f32, 0.5] {
            let mut s = flat_at(&flat[0], 0.1);
            s.pos[1] += off;
            let mut t = Tracker::default();
            assert!(t.update(&flat[..], &s, 0));
            assert_eq!(t.piece, 0, "offset {off}: {t:?}");
            assert!((t.tau - 0.1).abs() < 1e-4, "{t:?}");
            assert!((t.offset[1] - off).abs() < 1e-4, "{t:?}");
        }
        let helix = circle(w, 0.25, 16, 0.2);
        let mut t = Tracker::default();
        assert!(t.update(&helix[..], &flat_at(&helix[9], 0.1), 0));
        assert_eq!(t.piece, 9, "{t:?}");
        assert!(t.offset.iter().all(|o| o.abs() < 1e-4), "{t:?}");
    }

    #[test]
    fn a_setpoint_off_the_pieces_or_at_rest_is_not_located() {
        let pieces = circle_pieces();
        let mut t = Tracker::default();
        let mut s = flat_at(&pieces[0], 0.3);
        s.vel[0] += 0.1;
        assert!(!t.update(&pieces[..], &s, 0));
        assert!(!t.update(&pieces[..], &FlatSetpoint::default(), 0));
        assert!(!t.update(&[][..], &flat_at(&pieces[0], 0.3), 0));
        // Located, then a setpoint from elsewhere (a go-to): unlocked.
        assert!(t.update(&pieces[..], &flat_at(&pieces[0], 0.1), 0));
        let mut off = flat_at(&pieces[0], 0.12);
        off.acc[2] = 1.0;
        assert!(!t.update(&pieces[..], &off, 20));
        assert!(!t.locked);
    }

    #[test]
    fn derivatives_of_a_piece() {
        let mut p = Poly4d::default();
        p.p[0] = [1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0];
        let d = eval3(&p, 0, 2.0);
        assert_eq!(
            d,
            [
                1.0 + 4.0 + 12.0 + 32.0 + 128.0,
                2.0 + 12.0 + 48.0 + 448.0,
                6.0 + 48.0 + 1344.0,
                24.0 + 3360.0
            ]
        );
    }
}
