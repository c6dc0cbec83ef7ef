//! The two halves of the controller and what passes between them.
//!
//! - [`callback`] runs inside `controllerOutOfTree` in the stabilizer task at 1 kHz: it publishes
//!   the estimator's state and the setpoint's reference, reads the newest solution, decides
//!   ([`crate::fallback`]) and builds the setpoint for the firmware's PID controller; no solver
//!   work.
//! - [`Glue::set_params`] runs in the firmware's parameter task when a parameter changes: it
//!   checks the whole set ([`crate::params`]) and publishes it; the app task applies it before its
//!   next step, the callback reads `enable` and the hover thrust at once.
//! - [`Task::step`] runs in the app task at the NMPC's rate: it reads the state, writes the stage
//!   references (the setpoint's third-order expansion over the horizon with the flatness
//!   attitude, thrust and rates, [`crate::horizon`]), runs `prepare`, reads the newest state
//!   again, runs `feedback` and publishes `[T, w]` stamped with the state's time.

use crate::convert::{is_position_setpoint, level_setpoint, rad, rate_setpoint, state_to_x0};
use crate::exchange::{Reader, SeqLock, Words};
use crate::fallback::{Decision, Limits, Solution, decide};
use crate::horizon::{FlatSetpoint, stage};
use crate::log_vars::LogVars;
use crate::obstacles::{MAX_OBSTACLES, ObstacleExchange};
use crate::params::{PARAM_WORDS, Params, Refused};
use crate::trajmem::{MemReader, ReadFn, Tracker};
use crate::types::{Setpoint, State, mode};
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use nanompc_ocp::NoConstraints;
use nanompc_onboard::OnboardNmpc;
use nanompc_onboard::constraints::OnboardRows;
use nanompc_onboard::reference::Extrapolated;
use nanompc_quad::Obstacle;

/// Status codes of the C API (`NMPC_*` in nanompc_cf.h).
pub mod status {
    /// A solution was published.
    pub const OK: i32 = 0;
    /// The setpoint is not a position setpoint: nothing to solve (the PID flies).
    pub const IDLE: i32 = 1;
    /// No state has been published by the stabilizer yet.
    pub const NO_STATE: i32 = 2;
    /// The state snapshot could not be read consistently (try again next period).
    pub const BUSY: i32 = 3;
    /// `nmpc_task_init` has not succeeded.
    pub const ERR_NOT_INITIALIZED: i32 = -1;
    /// The solver reported an error; the callback falls back (level, then off).
    pub const ERR_SOLVER: i32 = -2;
    /// Invalid arguments.
    pub const ERR_ARGS: i32 = -3;
}

/// What the stabilizer publishes each millisecond.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StateMsg {
    /// The NMPC's state `[p, q, v]`.
    pub x0: [f32; 10],
    /// Stabilizer step (ms).
    pub stamp: u32,
    /// Reference position in m.
    pub pos: [f32; 3],
    /// Reference velocity in m/s.
    pub vel: [f32; 3],
    /// Reference acceleration in m/s^2.
    pub acc: [f32; 3],
    /// Reference jerk in m/s^3.
    pub jerk: [f32; 3],
    /// Reference yaw in rad.
    pub yaw_rad: f32,
    /// Reference yaw rate in rad/s (the setpoint's yaw-rate field with the yaw in absolute
    /// mode, as the high-level commander fills it; else 0).
    pub yaw_rate_rad_s: f32,
    /// Whether the setpoint is a position setpoint.
    pub engaged: bool,
}

/// Words of a [`StateMsg`].
pub const STATE_WORDS: usize = 27;
/// Words of a [`Solution`].
pub const SOLUTION_WORDS: usize = 8;

impl StateMsg {
    /// From the firmware's setpoint and state: position, velocity, acceleration and jerk of the
    /// setpoint (world frame; a body-frame velocity counts as zero), its yaw and yaw rate when
    /// the yaw is in absolute mode, else the current yaw and 0 (so the NMPC does not fight a
    /// yaw-rate pilot).
    pub fn new(sp: &Setpoint, st: &State, stamp: u32) -> Self {
        let world_vel = sp.velocity_body == 0;
        let yaw_deg = if sp.mode.yaw == mode::ABS {
            sp.attitude.yaw
        } else {
            st.attitude.yaw
        };
        Self {
            x0: state_to_x0(st),
            stamp,
            pos: [sp.position.x, sp.position.y, sp.position.z],
            vel: if world_vel {
                [sp.velocity.x, sp.velocity.y, sp.velocity.z]
            } else {
                [0.0; 3]
            },
            acc: [sp.acceleration.x, sp.acceleration.y, sp.acceleration.z],
            jerk: [sp.jerk.x, sp.jerk.y, sp.jerk.z],
            yaw_rad: rad(yaw_deg),
            yaw_rate_rad_s: if sp.mode.yaw == mode::ABS {
                rad(sp.attitude_rate.yaw)
            } else {
                0.0
            },
            engaged: is_position_setpoint(sp),
        }
    }

    fn encode(&self) -> [u32; STATE_WORDS] {
        let mut w = [0u32; STATE_WORDS];
        let mut c = Words::new(&mut w);
        for v in self.x0 {
            c.putf(v);
        }
        c.put(self.stamp);
        for v in self
            .pos
            .iter()
            .chain(&self.vel)
            .chain(&self.acc)
            .chain(&self.jerk)
        {
            c.putf(*v);
        }
        c.putf(self.yaw_rad)
            .putf(self.yaw_rate_rad_s)
            .put(self.engaged as u32);
        w
    }

    fn decode(w: &[u32; STATE_WORDS]) -> Self {
        let mut r = Reader::new(w);
        let mut m = StateMsg::default();
        for v in m.x0.iter_mut() {
            *v = r.getf();
        }
        m.stamp = r.get();
        for v in m
            .pos
            .iter_mut()
            .chain(m.vel.iter_mut())
            .chain(m.acc.iter_mut())
            .chain(m.jerk.iter_mut())
        {
            *v = r.getf();
        }
        m.yaw_rad = r.getf();
        m.yaw_rate_rad_s = r.getf();
        m.engaged = r.get() != 0;
        m
    }
}

fn encode_solution(s: &Solution) -> [u32; SOLUTION_WORDS] {
    let mut w = [0u32; SOLUTION_WORDS];
    let flags = s.valid as u32 | (s.ok as u32) << 1 | (s.has_good as u32) << 2;
    let mut c = Words::new(&mut w);
    for v in s.u {
        c.putf(v);
    }
    c.put(s.stamp).put(flags).put(s.good_stamp);
    w
}

fn decode_solution(w: &[u32; SOLUTION_WORDS]) -> Solution {
    let mut r = Reader::new(w);
    let u = [r.getf(), r.getf(), r.getf(), r.getf()];
    let stamp = r.get();
    let flags = r.get();
    Solution {
        valid: flags & 1 != 0,
        u,
        stamp,
        ok: flags & 2 != 0,
        has_good: flags & 4 != 0,
        good_stamp: r.get(),
    }
}

/// Everything shared between the stabilizer, the app task and the parameter task (a `static` in
/// the firmware).
#[derive(Debug)]
pub struct Glue<'a> {
    state: SeqLock<STATE_WORDS>,
    solution: SeqLock<SOLUTION_WORDS>,
    /// The callback's own copy of the last solution it could read.
    cached: SeqLock<SOLUTION_WORDS>,
    /// The accepted parameters (sequence 0: none set, the defaults hold).
    params: SeqLock<PARAM_WORDS>,
    /// Held by the one [`Self::set_params`] writing `params`.
    params_writer: AtomicBool,
    /// `enable` of the accepted parameters.
    enabled: AtomicBool,
    /// Hover thrust `m g` of the accepted parameters, `f32` bits.
    hover_thrust: AtomicU32,
    /// The callback's view of `enabled` at its previous call.
    was_enabled: AtomicBool,
    /// A hand-over from the PID (`enable` 0 -> 1) waiting for the NMPC's first solution.
    handover: AtomicBool,
    /// The stabilizer step at which the hand-over began.
    handover_since: AtomicU32,
    /// The limits the callback applies.
    pub limits: Limits,
    /// The log variables.
    pub log: &'a LogVars,
    /// The obstacles in force (parameter group `nmpcObs`), for the controller's rows.
    pub obstacles: Option<&'a ObstacleExchange<'a>>,
}

/// Why [`Glue::set_params`] did not take a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetParamsError {
    /// A value out of its range.
    Refused(Refused),
    /// Another task was setting parameters at the same moment.
    Busy,
}

impl<'a> Glue<'a> {
    /// Nothing published yet; the default parameters ([`Params::DEFAULT`]).
    pub const fn new(limits: Limits, log: &'a LogVars) -> Self {
        Self {
            state: SeqLock::new(),
            solution: SeqLock::new(),
            cached: SeqLock::new(),
            params: SeqLock::new(),
            params_writer: AtomicBool::new(false),
            enabled: AtomicBool::new(Params::DEFAULT.enable == 1),
            hover_thrust: AtomicU32::new(
                (Params::DEFAULT.mass_kg * crate::CONFIG.gravity_m_s2).to_bits(),
            ),
            was_enabled: AtomicBool::new(Params::DEFAULT.enable == 1),
            handover: AtomicBool::new(false),
            handover_since: AtomicU32::new(0),
            limits,
            log,
            obstacles: None,
        }
    }

    /// The same, with the controller's obstacle rows fed from `obstacles` at every step.
    #[must_use]
    pub const fn with_obstacles(mut self, obstacles: &'a ObstacleExchange<'a>) -> Self {
        self.obstacles = Some(obstacles);
        self
    }

    /// The newest state snapshot (`None` before the first one or while it is being written).
    pub fn latest_state(&self, tries: usize) -> Option<StateMsg> {
        let (seq, w) = self.state.read(tries)?;
        (seq != 0).then(|| StateMsg::decode(&w))
    }

    /// Publishes a solution (app task only).
    pub fn publish(&self, s: &Solution) {
        self.solution.write(&encode_solution(s));
    }

    /// The newest published solution.
    pub fn latest_solution(&self) -> Option<Solution> {
        self.solution.read(4).map(|(_, w)| decode_solution(&w))
    }

    /// Checks `p` as a whole and, if it passes, makes it the parameters: `enable` and the hover
    /// thrust of the fallback at once, the weights, bounds and mass at the app task's next step.
    /// On an error nothing changes. Any task; one at a time (a second one at the same moment
    /// gets [`SetParamsError::Busy`]).
    pub fn set_params(&self, p: &Params) -> Result<(), SetParamsError> {
        p.check().map_err(SetParamsError::Refused)?;
        if self
            .params_writer
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return Err(SetParamsError::Busy);
        }
        self.params.write(&p.to_words());
        self.hover_thrust
            .store(p.hover_thrust_n().to_bits(), Ordering::Relaxed);
        self.enabled.store(p.enable == 1, Ordering::Release);
        self.params_writer.store(false, Ordering::Release);
        Ok(())
    }

    /// The parameters in force (the last accepted set).
    pub fn params(&self) -> Params {
        self.params_update().map_or(Params::DEFAULT, |(_, p)| p)
    }

    /// The last accepted set with its sequence number (`None` before the first one).
    fn params_update(&self) -> Option<(u32, Params)> {
        let (seq, w) = self.params.read(8)?;
        (seq != 0).then(|| (seq, Params::from_words(&w)))
    }

    /// Hover thrust in N of the level fallback (`m g` of the parameters in force).
    pub fn hover_thrust_n(&self) -> f32 {
        f32::from_bits(self.hover_thrust.load(Ordering::Relaxed))
    }

    /// Callback decisions so far: pass-through, nmpc, level, off.
    pub fn decision_counts(&self) -> [u32; 4] {
        self.log.decision_counts()
    }

    /// The hand-over from the PID after `enable` went from 0 to 1: until the NMPC has solved
    /// from a state of this engagement, the PID keeps flying the setpoint (at most
    /// `stale_off_ms`, after which the usual fallbacks apply).
    fn hand_over(
        &self,
        enabled: bool,
        engaged: bool,
        d: Decision,
        sol: &Solution,
        step: u32,
    ) -> Decision {
        if enabled && !self.was_enabled.load(Ordering::Relaxed) {
            self.handover_since.store(step, Ordering::Relaxed);
            self.handover.store(true, Ordering::Relaxed);
        }
        self.was_enabled.store(enabled, Ordering::Relaxed);
        if !(engaged && self.handover.load(Ordering::Relaxed)) {
            return d;
        }
        let since = self.handover_since.load(Ordering::Relaxed);
        // The NMPC's first solution from a state of this engagement, or none within
        // stale_off_ms: the hand-over is over.
        let solved_since =
            matches!(d, Decision::Rates(_)) && sol.stamp.wrapping_sub(since) < 1 << 31;
        if solved_since || step.wrapping_sub(since) > self.limits.stale_off_ms {
            self.handover.store(false, Ordering::Relaxed);
            d
        } else {
            Decision::PassThrough
        }
    }
}

/// The stabilizer's side, once per `controllerOutOfTree` call: returns the setpoint to hand to
/// the PID controller and the decision taken. With `enable` 0 every setpoint goes to the PID.
pub fn callback(g: &Glue, sp: &Setpoint, st: &State, step: u32) -> (Setpoint, Decision) {
    let enabled = g.enabled.load(Ordering::Acquire);
    let mut msg = StateMsg::new(sp, st, step);
    msg.engaged &= enabled;
    g.state.write(&msg.encode());
    let sol = match g.solution.try_read() {
        Some((_, w)) => {
            g.cached.write(&w);
            decode_solution(&w)
        }
        None => g
            .cached
            .try_read()
            .map(|(_, w)| decode_solution(&w))
            .unwrap_or_default(),
    };
    let d = decide(msg.engaged, &sol, step, g.hover_thrust_n(), &g.limits);
    let d = g.hand_over(enabled, msg.engaged, d, &sol, step);
    let out = match d {
        Decision::PassThrough => *sp,
        Decision::Rates(c) => rate_setpoint(sp, &c),
        Decision::Level { thrust_cmd } => level_setpoint(sp, thrust_cmd),
        Decision::Off => level_setpoint(sp, 0.0),
    };
    let r = &out.attitude_rate;
    g.log
        .record_command(&d, out.thrust, [r.roll, r.pitch, r.yaw]);
    (out, d)
}

/// Statistics of the app task (also in the log variables).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Calls of `nmpc_task_step` that solved.
    pub solves: u32,
    /// Solves that ended in a solver error.
    pub failures: u32,
    /// Status of the last call.
    pub last_status: i32,
    /// Interior-point iterations of the last solve.
    pub last_qp_iters: u32,
    /// Parameter sets applied to the controller.
    pub retunes: u32,
    /// Steps whose horizon came from the uploaded trajectory.
    pub tracked: u32,
    /// Steps whose setpoint was not on it (constant-acceleration horizon).
    pub unlocked: u32,
    /// Obstacle rows switched on at the last step.
    pub obstacle_rows: u32,
    /// Obstacle sets the controller's rows refused.
    pub obstacles_refused: u32,
}

/// The app task's state: the controller (without rows, or with the onboard rows `C`, which the
/// obstacles in force feed) and what it remembers between periods.
#[derive(Debug)]
pub struct Task<B: AsMut<[f32]> + AsRef<[f32]>, C = NoConstraints> {
    ctrl: OnboardNmpc<B, C>,
    engaged: bool,
    has_good: bool,
    good_stamp: u32,
    /// Sequence number of the parameter set the controller has (0: the defaults).
    params_seq: u32,
    /// Stamp of the state the last period read.
    last_stamp: Option<u32>,
    /// The setpoint's place on the uploaded trajectory.
    tracker: Tracker,
    /// `crtpCommanderHighLevelReadTrajectory` (offset, length, destination).
    read_trajectory: ReadFn,
    /// Whether the last step's horizon came from the uploaded trajectory (for the log).
    log_traj: bool,
    /// Statistics.
    pub stats: Stats,
}

/// A trajectory memory that holds nothing.
unsafe fn no_trajectory(_: u32, _: u32, _: *mut u8) -> bool {
    false
}

impl<B: AsMut<[f32]> + AsRef<[f32]>, C: OnboardRows> Task<B, C> {
    /// Wraps a built controller.
    pub fn new(ctrl: OnboardNmpc<B, C>) -> Self {
        Self {
            ctrl,
            engaged: false,
            has_good: false,
            good_stamp: 0,
            params_seq: 0,
            last_stamp: None,
            tracker: Tracker::default(),
            read_trajectory: no_trajectory,
            log_traj: false,
            stats: Stats::default(),
        }
    }

    /// Reads the high-level commander's trajectory memory with `read` (the firmware's
    /// `crtpCommanderHighLevelReadTrajectory`) for the horizon ([`crate::trajmem`]).
    #[must_use]
    pub fn with_trajectory_memory(mut self, read: ReadFn) -> Self {
        self.read_trajectory = read;
        self
    }

    /// The controller.
    pub fn controller(&self) -> &OnboardNmpc<B, C> {
        &self.ctrl
    }

    /// One NMPC period; returns a [`status`] code. `now_us` is a microsecond clock (the
    /// firmware's `usecTimestamp`) for the step's wall times in the log.
    pub fn step(&mut self, g: &Glue, now_us: fn() -> u64) -> i32 {
        let r = self.step_inner(g, now_us);
        self.stats.last_status = r;
        let l = g.log;
        l.status.store(r, Ordering::Relaxed);
        l.solves.store(self.stats.solves, Ordering::Relaxed);
        l.failures.store(self.stats.failures, Ordering::Relaxed);
        l.qp_iters
            .store(self.stats.last_qp_iters, Ordering::Relaxed);
        l.traj.store(u8::from(self.log_traj), Ordering::Relaxed);
        r
    }

    /// Applies a newly accepted parameter set (before the references: they use the hover thrust).
    /// Not inlined: the new problem's weights and bounds (about 3 KB of temporaries) then live
    /// in a frame of their own, which is gone before `prepare` and `feedback` run.
    #[inline(never)]
    fn apply_params(&mut self, g: &Glue) {
        let Some((seq, p)) = g.params_update() else {
            return;
        };
        if seq != self.params_seq {
            // Checked by set_params: retune cannot refuse it; if it did, the old values stay.
            if self.ctrl.retune(&p.config()).is_ok() {
                self.stats.retunes += 1;
            }
            self.params_seq = seq;
        }
    }

    /// The stage references of the horizon from the setpoint in `m`. When the setpoint lies on
    /// the uploaded trajectory ([`crate::trajmem`]), the trajectory's own polynomials over the
    /// horizon with the flatness attitude, thrust and rates ([`crate::horizon`]), the
    /// quaternions' signs continued from the measured attitude. Otherwise the setpoint at
    /// constant acceleration with its yaw and the hover thrust (its third-order expansion with
    /// the flatness inputs was measured and crashes on the fast references: docs/firmware.md).
    /// Not inlined: its frame (the trajectory's pieces) is gone before `prepare` runs, which is
    /// the deepest path of the app task's stack.
    #[inline(never)]
    fn set_references(&mut self, m: &StateMsg) {
        let s = FlatSetpoint {
            pos: m.pos,
            vel: m.vel,
            acc: m.acc,
            jerk: m.jerk,
            yaw_rad: m.yaw_rad,
            yaw_rate_rad_s: m.yaw_rate_rad_s,
        };
        let (n, dt) = (self.ctrl.horizon(), self.ctrl.dt_s());
        let src = MemReader(self.read_trajectory);
        let tracked = self.tracker.update(&src, &s, m.stamp);
        self.log_traj = tracked;
        if !tracked {
            self.stats.unlocked += 1;
            let e = Extrapolated {
                t0_s: 0.0,
                pos: m.pos,
                vel: m.vel,
                acc: m.acc,
                yaw_rad: m.yaw_rad,
                horizon_s: dt * n as f32,
            };
            self.ctrl.set_references(0.0, &e);
            return;
        }
        self.stats.tracked += 1;
        let hover = self.ctrl.hover_thrust_n();
        let mut hint = [m.x0[3], m.x0[4], m.x0[5], m.x0[6]];
        for j in 0..=n {
            let f = self.tracker.ahead(&src, j as f32 * dt).unwrap_or(s);
            let r = stage(&f, 0.0, hover, crate::CONFIG.gravity_m_s2, &hint);
            hint = [r.x[3], r.x[4], r.x[5], r.x[6]];
            self.ctrl.set_stage_reference(j, &r.x, &r.u);
        }
    }

    /// Gives the controller's rows the obstacles in force (`nmpcObs`, spheres), the nearest
    /// ones to the vehicle at `x0` if there are more than rows, at every step (as the host
    /// does: which rows are within reach depends on where the vehicle is). Nothing without rows
    /// or without an exchange. A set the rows refuse (it cannot be: the parameter group checks
    /// the same ranges) leaves the previous one in force.
    fn apply_obstacles(&mut self, g: &Glue, x0: &[f32; 10]) {
        let Some(ex) = g.obstacles.filter(|_| C::OBSTACLES > 0) else {
            return;
        };
        let set = ex.latest();
        let pos = [x0[0], x0[1], x0[2]];
        let mut obs = [Obstacle::sphere([0.0; 3], 1.0); MAX_OBSTACLES];
        let n = (set.n as usize).min(MAX_OBSTACLES);
        for (i, o) in obs.iter_mut().enumerate().take(n) {
            let v = &set.obs[4 * i..4 * i + 4];
            *o = Obstacle::sphere([v[0], v[1], v[2]], v[3]);
        }
        // Nearest first (at most four: a selection sort).
        for i in 0..n {
            for j in i + 1..n {
                if obs[j].distance(&pos, 0.0) < obs[i].distance(&pos, 0.0) {
                    obs.swap(i, j);
                }
            }
        }
        let k = n.min(C::OBSTACLES);
        match self.ctrl.set_obstacles(&pos, &obs[..k]) {
            Ok(on) => self.stats.obstacle_rows = on as u32,
            Err(_) => self.stats.obstacles_refused += 1,
        }
    }

    fn step_inner(&mut self, g: &Glue, now_us: fn() -> u64) -> i32 {
        self.apply_params(g);
        let Some(m) = g.latest_state(8) else {
            return if g.state.try_read().is_some_and(|(s, _)| s == 0) {
                status::NO_STATE
            } else {
                status::BUSY
            };
        };
        // No new state since the last period: the callback is not running (another controller
        // is selected with stabilizer.controller); nothing to fly, and a cold start when it runs
        // again.
        let stale = self.last_stamp == Some(m.stamp);
        self.last_stamp = Some(m.stamp);
        if !m.engaged || stale {
            self.engaged = false;
            return status::IDLE;
        }
        let t0 = now_us();
        if !self.engaged || !self.ctrl.is_initialized() {
            // Engaging: cold start from the measured state (BENCHMARK.md's first guess).
            self.ctrl.initialize(&m.x0);
            self.engaged = true;
        }
        // Obstacles, references, then prepare, before the newest measurement.
        self.apply_obstacles(g, &m.x0);
        self.set_references(&m);
        let prep = self.ctrl.prepare();
        // The freshest state for the feedback (the stabilizer ran meanwhile).
        let m2 = g.latest_state(8).filter(|n| n.engaged).unwrap_or(m);
        let t1 = now_us();
        let fb = match prep {
            Ok(()) => self.ctrl.feedback(&m2.x0),
            Err(e) => Err(e),
        };
        let t2 = now_us();
        g.log.record_times(
            t2.wrapping_sub(t0).min(u32::MAX as u64) as u32,
            t2.wrapping_sub(t1).min(u32::MAX as u64) as u32,
        );
        self.stats.solves += 1;
        let ok = fb.is_ok();
        if let Ok(info) = fb {
            self.stats.last_qp_iters = info.qp_iterations as u32;
            self.has_good = true;
            self.good_stamp = m2.stamp;
        } else {
            self.stats.failures += 1;
        }
        g.publish(&Solution {
            valid: true,
            u: self.ctrl.command(),
            stamp: m2.stamp,
            ok,
            has_good: self.has_good,
            good_stamp: self.good_stamp,
        });
        if ok { status::OK } else { status::ERR_SOLVER }
    }
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    extern crate std;
    use super::*;
    use crate::convert::{CMD_PER_NEWTON, deg};
    use crate::types::{Quaternion, Vec3};
    use nanompc_onboard::plant::RatePlantF32;
    use nanompc_onboard::{OnboardConfig, OnboardConstraints};
    use std::vec;
    use std::vec::Vec;

    const HOVER: f32 = 0.027 * 9.81;

    std::thread_local! {
        static NOW_US: core::cell::Cell<u64> = const { core::cell::Cell::new(0) };
    }

    /// A microsecond clock that advances by 7 us at every reading.
    fn clock() -> u64 {
        NOW_US.with(|c| {
            c.set(c.get() + 7);
            c.get()
        })
    }

    /// Shared state for one test (its log variables live as long as the test process).
    fn glue() -> Glue<'static> {
        Glue::new(
            Limits::default(),
            std::boxed::Box::leak(std::boxed::Box::default()),
        )
    }

    /// The state at rest at (0, 0, 1) m and the position setpoint there.
    fn hovering_at_1m() -> (State, Setpoint) {
        (
            firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            position_setpoint([0.0, 0.0, 1.0]),
        )
    }

    fn task() -> Task<Vec<f32>> {
        let cfg = OnboardConfig::crazyflie(10);
        let buf = vec![0.0; OnboardNmpc::<Vec<f32>>::buffer_len(10)];
        Task::new(OnboardNmpc::new(&cfg, buf).unwrap())
    }

    /// A task whose controller has `R` rows per stage.
    fn constrained_task<const R: usize>() -> Task<Vec<f32>, OnboardConstraints<R>> {
        let cfg = OnboardConfig::crazyflie(10).constrained();
        let buf = vec![0.0; OnboardNmpc::<Vec<f32>, OnboardConstraints<R>>::buffer_len(10)];
        Task::new(OnboardNmpc::new(&cfg, buf).unwrap())
    }

    /// A committed set of spheres `(x, y, z, r)`.
    fn sphere_set(seq: u32, spheres: &[[f32; 4]]) -> crate::obstacles::Obstacles {
        let mut o = crate::obstacles::Obstacles {
            seq,
            n: spheres.len() as u8,
            ..Default::default()
        };
        for (i, s) in spheres.iter().enumerate() {
            o.obs[4 * i..4 * i + 4].copy_from_slice(s);
        }
        o
    }

    #[test]
    fn the_obstacles_in_force_feed_the_rows_nearest_first() {
        let log = std::boxed::Box::leak(std::boxed::Box::default());
        let ex = std::boxed::Box::leak(std::boxed::Box::new(ObstacleExchange::new(log)));
        let g = glue().with_obstacles(ex);
        let (st, sp) = hovering_at_1m();
        // Two spheres, the nearer second: a one-row controller takes the nearer.
        ex.commit(&sphere_set(
            1,
            &[[2.5, 0.0, 1.0, 0.2], [0.0, 1.0, 1.0, 0.3]],
        ))
        .unwrap();
        let mut one = constrained_task::<1>();
        callback(&g, &sp, &st, 0);
        assert_eq!(one.step(&g, clock), status::OK);
        let o = one.controller().constraints().obstacles();
        assert_eq!(
            (o.len(), o[0].center, o[0].radius),
            (1, [0.0, 1.0, 1.0], 0.3)
        );
        assert_eq!(one.stats.obstacle_rows, 1);
        // Six rows: both, nearest first.
        let mut six = constrained_task::<6>();
        callback(&g, &sp, &st, 1);
        assert_eq!(six.step(&g, clock), status::OK);
        let o = six.controller().constraints().obstacles();
        assert_eq!(o.len(), 2);
        assert_eq!(o[0].center, [0.0, 1.0, 1.0]);
        // A refused commit keeps the set in force; an empty one clears the rows.
        assert!(ex.commit(&sphere_set(2, &[[0.0, 0.0, 1.0, 9.0]])).is_err());
        callback(&g, &sp, &st, 2);
        six.step(&g, clock);
        assert_eq!(six.controller().constraints().obstacles().len(), 2);
        ex.commit(&sphere_set(3, &[])).unwrap();
        callback(&g, &sp, &st, 3);
        six.step(&g, clock);
        assert_eq!(six.controller().constraints().obstacles().len(), 0);
        assert_eq!(six.stats.obstacles_refused, 0);
        // Without rows nothing is fed and nothing is refused.
        let mut plain = task();
        callback(&g, &sp, &st, 4);
        assert_eq!(plain.step(&g, clock), status::OK);
        assert_eq!(
            (plain.stats.obstacle_rows, plain.stats.obstacles_refused),
            (0, 0)
        );
    }

    fn position_setpoint(p: [f32; 3]) -> Setpoint {
        let mut sp = Setpoint::default();
        sp.position = Vec3 {
            timestamp: 0,
            x: p[0],
            y: p[1],
            z: p[2],
        };
        sp.mode.x = mode::ABS;
        sp.mode.y = mode::ABS;
        sp.mode.z = mode::ABS;
        sp.mode.yaw = mode::ABS;
        sp
    }

    /// The firmware's view of the plant's state: quaternion in union order, legacy Euler angles.
    fn firmware_state(x: &[f32; 10]) -> State {
        let mut s = State::default();
        s.position = Vec3 {
            timestamp: 0,
            x: x[0],
            y: x[1],
            z: x[2],
        };
        s.velocity = Vec3 {
            timestamp: 0,
            x: x[7],
            y: x[8],
            z: x[9],
        };
        s.attitude_quaternion = Quaternion {
            x: x[4],
            y: x[5],
            z: x[6],
            w: x[3],
        };
        let (w, qx, qy, qz) = (x[3], x[4], x[5], x[6]);
        s.attitude.yaw = deg(libm::atan2f(
            2.0 * (w * qz + qx * qy),
            1.0 - 2.0 * (qy * qy + qz * qz),
        ));
        s
    }

    /// An ideal rate loop: reads back what the callback handed the PID, undoing the firmware's
    /// conventions (deg/s, legacy pitch sign, 0..65535 thrust). A sign error anywhere makes the
    /// closed loop below diverge.
    fn ideal_rate_loop(sp: &Setpoint) -> [f32; 4] {
        assert_eq!(sp.mode.roll, mode::VELOCITY);
        [
            sp.thrust / CMD_PER_NEWTON,
            rad(sp.attitude_rate.roll),
            -rad(sp.attitude_rate.pitch),
            rad(sp.attitude_rate.yaw),
        ]
    }

    #[test]
    fn no_state_idle_then_solution() {
        let g = glue();
        let mut t = task();
        assert_eq!(t.step(&g, clock), status::NO_STATE);
        let st = firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // Not a position setpoint: the PID flies it unchanged, the NMPC idles.
        let manual = Setpoint::default();
        let (out, d) = callback(&g, &manual, &st, 10);
        assert_eq!((out, d), (manual, Decision::PassThrough));
        assert_eq!(t.step(&g, clock), status::IDLE);
        // A position setpoint before any solution: motors off, never a blind hover thrust.
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        let (out, d) = callback(&g, &sp, &st, 11);
        assert_eq!(d, Decision::Off);
        assert_eq!(out.thrust, 0.0);
        assert_eq!(t.step(&g, clock), status::OK);
        let (out, d) = callback(&g, &sp, &st, 12);
        assert!(matches!(d, Decision::Rates(_)), "{d:?}");
        // Hovering at the setpoint: hover thrust, no rates.
        assert!(
            (out.thrust - HOVER * CMD_PER_NEWTON).abs() < 50.0,
            "{}",
            out.thrust
        );
        assert!(out.attitude_rate.roll.abs() < 1.0);
        assert_eq!(g.decision_counts(), [1, 1, 0, 1]);
    }

    #[test]
    fn stale_solution_levels_then_stops_the_motors() {
        let g = glue();
        let mut t = task();
        let (st, sp) = hovering_at_1m();
        callback(&g, &sp, &st, 1000);
        assert_eq!(t.step(&g, clock), status::OK);
        // The app task stops (starved, crashed): after 100 ms level with hover thrust ...
        let (out, d) = callback(&g, &sp, &st, 1101);
        assert!(matches!(d, Decision::Level { .. }), "{d:?}");
        assert_eq!((out.mode.roll, out.attitude.roll), (mode::ABS, 0.0));
        assert!((out.thrust - HOVER * CMD_PER_NEWTON).abs() < 1.0);
        // ... and 2 s after the last good solution, motors off.
        let (out, d) = callback(&g, &sp, &st, 3001);
        assert_eq!(d, Decision::Off);
        assert_eq!(out.thrust, 0.0);
    }

    #[test]
    fn solver_error_falls_back() {
        let g = glue();
        let mut t = task();
        let good = firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        callback(&g, &sp, &good, 100);
        assert_eq!(t.step(&g, clock), status::OK);
        // A non-finite estimate: the solver refuses it.
        let mut bad = good;
        bad.position.x = f32::NAN;
        callback(&g, &sp, &bad, 120);
        assert_eq!(t.step(&g, clock), status::ERR_SOLVER);
        assert_eq!(t.stats.failures, 1);
        let (_, d) = callback(&g, &sp, &bad, 121);
        assert!(matches!(d, Decision::Level { .. }), "{d:?}");
        // Recovers on the next good estimate.
        callback(&g, &sp, &good, 140);
        assert_eq!(t.step(&g, clock), status::OK);
        let (_, d) = callback(&g, &sp, &good, 141);
        assert!(matches!(d, Decision::Rates(_)));
    }

    /// What a closed-loop flight did.
    #[derive(Debug)]
    struct Flight {
        /// Largest position error after 3 s, m.
        worst_late_m: f32,
        /// Position error at the end, m.
        final_m: f32,
        stats: Stats,
        /// Largest thrust command and body-rate setpoint handed to the PID.
        max_thrust_cmd: f32,
        max_rate_dps: f32,
    }

    /// The whole glue in closed loop at the firmware's rates: callback at 1 kHz, NMPC at 50 Hz,
    /// an ideal rate loop, the f32 plant of `mass_kg`, for `ms` ms. From (0, 0, 0.5) m to the
    /// setpoint (0.3, -0.2, 1.0) m; `params` are set before the first step.
    fn fly(mass_kg: f32, params: Option<Params>, ms: u32) -> Flight {
        let g = glue();
        if let Some(p) = params {
            g.set_params(&p).unwrap();
        }
        let mut t = task();
        let mut plant = RatePlantF32::new(
            [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            mass_kg,
            9.81,
            1,
        );
        let target = [0.3, -0.2, 1.0];
        let sp = position_setpoint(target);
        let err = |p: &[f32; 10]| {
            (0..3)
                .map(|i| (p[i] - target[i]).powi(2))
                .sum::<f32>()
                .sqrt()
        };
        let (mut worst_late, mut max_thrust, mut max_rate) = (0.0f32, 0.0f32, 0.0f32);
        for step in 0..ms {
            let st = firmware_state(&plant.state());
            let (out, d) = callback(&g, &sp, &st, step);
            let u = match d {
                Decision::Rates(_) => ideal_rate_loop(&out),
                Decision::Off => [0.0, 0.0, 0.0, 0.0],
                other => panic!("step {step}: {other:?}"),
            };
            max_thrust = max_thrust.max(out.thrust);
            let r = &out.attitude_rate;
            max_rate = max_rate.max(r.roll.abs().max(r.pitch.abs()).max(r.yaw.abs()));
            if step >= 3000 {
                worst_late = worst_late.max(err(&plant.state()));
            }
            plant.advance(&u, 1e-3);
            if step % 20 == 0 {
                let r = t.step(&g, clock);
                assert_eq!(r, status::OK, "step {step}");
            }
        }
        Flight {
            worst_late_m: worst_late,
            final_m: err(&plant.state()),
            stats: t.stats,
            max_thrust_cmd: max_thrust,
            max_rate_dps: max_rate,
        }
    }

    #[test]
    fn closed_loop_through_the_glue_reaches_the_setpoint() {
        let f = fly(0.027, None, 6000);
        assert_eq!(f.stats.failures, 0);
        assert!(f.worst_late_m < 0.02, "position error after 3 s: {f:?}");
    }

    #[test]
    fn the_mass_parameter_removes_the_offset_of_a_heavier_craft() {
        // 33 g (a deck on board): with the 27 g model the craft hangs below the setpoint.
        let light = fly(0.033, None, 6000);
        let set = Params {
            mass_kg: 0.033,
            ..Params::DEFAULT
        };
        let heavy = fly(0.033, Some(set), 6000);
        assert_eq!(heavy.stats.retunes, 1);
        assert_eq!((light.stats.failures, heavy.stats.failures), (0, 0));
        assert!(heavy.final_m < 1e-3, "{heavy:?}");
        assert!(light.final_m > 0.01, "{light:?}");
    }

    #[test]
    fn parameters_at_the_edges_of_their_ranges_fly() {
        use crate::params::{RATE_MAX_MIN_DPS, THRUST_MAX_HOVER_RATIO, WEIGHT_MAX, WEIGHT_MIN};
        let all = |w: f32| Params {
            w_pos_xy: w,
            w_pos_z: w,
            w_att: w,
            w_vel_xy: w,
            w_vel_z: w,
            w_thrust: w,
            w_rate_rp: w,
            w_rate_yaw: w,
            ..Params::DEFAULT
        };
        // (what, parameters, largest final error in m): from 0.62 m away. With the position
        // weight 1e5 times below the input weights the craft only holds its place, safely.
        let cases = [
            ("all weights smallest", all(WEIGHT_MIN), 0.01),
            ("all weights largest", all(WEIGHT_MAX), 0.01),
            (
                "position largest, inputs smallest",
                Params {
                    w_pos_xy: WEIGHT_MAX,
                    w_pos_z: WEIGHT_MAX,
                    w_thrust: WEIGHT_MIN,
                    w_rate_rp: WEIGHT_MIN,
                    w_rate_yaw: WEIGHT_MIN,
                    ..Params::DEFAULT
                },
                0.01,
            ),
            (
                "position smallest, inputs largest",
                Params {
                    w_pos_xy: WEIGHT_MIN,
                    w_pos_z: WEIGHT_MIN,
                    w_thrust: WEIGHT_MAX,
                    w_rate_rp: WEIGHT_MAX,
                    w_rate_yaw: WEIGHT_MAX,
                    ..Params::DEFAULT
                },
                0.63,
            ),
            (
                "tightest bounds",
                Params {
                    rate_max_dps: RATE_MAX_MIN_DPS,
                    thrust_max_n: THRUST_MAX_HOVER_RATIO * HOVER * 1.0001,
                    thrust_min_n: 0.8 * HOVER * 0.9999,
                    ..Params::DEFAULT
                },
                0.01,
            ),
        ];
        for (what, p, final_max_m) in cases {
            assert_eq!(p.check(), Ok(()), "{what}");
            let f = fly(0.027, Some(p), 10_000);
            assert_eq!(f.stats.failures, 0, "{what}: {f:?}");
            assert!(f.final_m < final_max_m, "{what}: {f:?}");
            assert!(
                f.max_thrust_cmd <= crate::convert::thrust_to_cmd(p.thrust_max_n) + 1.0,
                "{what}: {f:?}"
            );
            assert!(f.max_rate_dps <= p.rate_max_dps * 1.001, "{what}: {f:?}");
        }
    }

    #[test]
    fn refused_parameters_change_nothing() {
        let g = glue();
        let bad = Params {
            w_pos_xy: 5000.0,
            mass_kg: 0.03,
            ..Params::DEFAULT
        };
        assert_eq!(
            g.set_params(&bad),
            Err(SetParamsError::Refused(Refused::Weight("wPosXY")))
        );
        assert_eq!(g.params(), Params::DEFAULT);
        assert_eq!(g.hover_thrust_n(), HOVER);
        // Another writer in the middle of a set: refused, nothing changes.
        g.params_writer.store(true, Ordering::Relaxed);
        let good = Params {
            mass_kg: 0.03,
            ..Params::DEFAULT
        };
        assert_eq!(g.set_params(&good), Err(SetParamsError::Busy));
        assert_eq!(g.params(), Params::DEFAULT);
        g.params_writer.store(false, Ordering::Relaxed);
        assert_eq!(g.set_params(&good), Ok(()));
        assert_eq!(g.params(), good);
        assert!((g.hover_thrust_n() - 0.03 * 9.81).abs() < 1e-7);
        // The level fallback holds the new hover thrust at once.
        let mut t = task();
        let (st, sp) = hovering_at_1m();
        callback(&g, &sp, &st, 1000);
        assert_eq!(t.step(&g, clock), status::OK);
        assert_eq!(t.stats.retunes, 1);
        let (out, d) = callback(&g, &sp, &st, 1101);
        assert!(matches!(d, Decision::Level { .. }), "{d:?}");
        assert!(
            (out.thrust - 0.03 * 9.81 * CMD_PER_NEWTON).abs() < 1.0,
            "{}",
            out.thrust
        );
        // A set already applied is not applied again.
        assert_eq!(t.step(&g, clock), status::OK);
        assert_eq!(t.stats.retunes, 1);
    }

    #[test]
    fn disabled_the_pid_flies_and_enabling_hands_over_without_cutting_the_motors() {
        let g = glue();
        let mut t = task();
        let (st, sp) = hovering_at_1m();
        // In flight under the NMPC.
        callback(&g, &sp, &st, 1000);
        assert_eq!(t.step(&g, clock), status::OK);
        assert!(matches!(callback(&g, &sp, &st, 1001).1, Decision::Rates(_)));
        // enable = 0: the position setpoint goes to the PID unchanged, the NMPC idles.
        let off = Params {
            enable: 0,
            ..Params::DEFAULT
        };
        g.set_params(&off).unwrap();
        for step in 1002..3500 {
            assert_eq!(callback(&g, &sp, &st, step), (sp, Decision::PassThrough));
            if step % 20 == 0 {
                assert_eq!(t.step(&g, clock), status::IDLE);
            }
        }
        // enable = 1, 2.5 s later: the old solution is stale and there is no new one yet, yet
        // the PID keeps flying (no motor cut-off) until the NMPC's first solution ...
        g.set_params(&Params::DEFAULT).unwrap();
        for step in 3500..3510 {
            assert_eq!(
                callback(&g, &sp, &st, step),
                (sp, Decision::PassThrough),
                "{step}"
            );
        }
        assert_eq!(t.step(&g, clock), status::OK);
        // ... which the NMPC then flies.
        assert!(matches!(callback(&g, &sp, &st, 3511).1, Decision::Rates(_)));
        assert_eq!(g.log.mode.load(Ordering::Relaxed), 1);
        // Without a solution the hand-over ends after stale_off_ms: the usual fallbacks.
        g.set_params(&off).unwrap();
        callback(&g, &sp, &st, 4000);
        g.set_params(&Params::DEFAULT).unwrap();
        assert_eq!(callback(&g, &sp, &st, 4001).1, Decision::PassThrough);
        assert_eq!(callback(&g, &sp, &st, 6001).1, Decision::PassThrough);
        assert_eq!(callback(&g, &sp, &st, 6002).1, Decision::Off);
    }

    #[test]
    fn another_controller_selected_the_task_idles_and_restarts_cold() {
        let g = glue();
        let mut t = task();
        let (st, sp) = hovering_at_1m();
        callback(&g, &sp, &st, 1000);
        assert_eq!(t.step(&g, clock), status::OK);
        // stabilizer.controller = 1: the callback no longer runs, the last state stays.
        assert_eq!(t.step(&g, clock), status::IDLE);
        assert_eq!(t.step(&g, clock), status::IDLE);
        assert_eq!(t.stats.solves, 1);
        // Back to 6: the callback runs again and the task solves from the new state.
        callback(&g, &sp, &st, 9000);
        assert_eq!(t.step(&g, clock), status::OK);
        assert_eq!(t.stats.solves, 2);
        assert!(matches!(callback(&g, &sp, &st, 9001).1, Decision::Rates(_)));
    }

    #[test]
    fn the_log_holds_the_step_times_status_and_command() {
        let g = glue();
        let mut t = task();
        let st = firmware_state(&[0.0, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        callback(&g, &sp, &st, 10);
        assert_eq!(t.step(&g, clock), status::OK);
        // The clock advances 7 us per reading; a step reads it three times.
        assert_eq!(g.log.step_us.load(Ordering::Relaxed), 14);
        assert_eq!(g.log.feedback_us.load(Ordering::Relaxed), 7);
        assert_eq!(g.log.step_us_max.load(Ordering::Relaxed), 14);
        assert_eq!(g.log.solves.load(Ordering::Relaxed), 1);
        assert_eq!(g.log.status.load(Ordering::Relaxed), status::OK);
        let (out, _) = callback(&g, &sp, &st, 11);
        let (thrust, rates) = g.log.command();
        assert_eq!(thrust, out.thrust);
        assert_eq!(
            rates,
            [
                out.attitude_rate.roll,
                out.attitude_rate.pitch,
                out.attitude_rate.yaw
            ]
        );
        assert!(
            thrust > HOVER * CMD_PER_NEWTON,
            "10 cm low: more than hover thrust"
        );
        assert_eq!(g.log.decision_counts(), [0, 1, 0, 1]);
        // Not a position setpoint: idle, times kept.
        callback(&g, &Setpoint::default(), &st, 12);
        assert_eq!(t.step(&g, clock), status::IDLE);
        assert_eq!(g.log.status.load(Ordering::Relaxed), status::IDLE);
        assert_eq!(g.log.step_us.load(Ordering::Relaxed), 14);
    }

    #[test]
    fn state_message_round_trip_and_references() {
        let mut sp = position_setpoint([1.0, 2.0, 3.0]);
        sp.velocity.x = 0.5;
        sp.acceleration.z = -1.0;
        sp.attitude.yaw = 90.0;
        let st = firmware_state(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let m = StateMsg::new(&sp, &st, 77);
        assert_eq!(StateMsg::decode(&m.encode()), m);
        assert!((m.yaw_rad - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(m.vel, [0.5, 0.0, 0.0]);
        sp.velocity_body = 1;
        assert_eq!(StateMsg::new(&sp, &st, 77).vel, [0.0; 3]);
        let s = Solution {
            valid: true,
            u: [1.0, 2.0, 3.0, 4.0],
            stamp: 5,
            ok: false,
            has_good: true,
            good_stamp: 3,
        };
        assert_eq!(decode_solution(&encode_solution(&s)), s);
    }
}
