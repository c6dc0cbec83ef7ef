//! The two halves of the controller and what passes between them.
//!
//! - [`callback`] runs inside `controllerOutOfTree` in the stabilizer task at 1 kHz: it publishes
//!   the estimator's state and the setpoint's reference, reads the newest solution, decides
//!   ([`crate::fallback`]) and builds the setpoint for the firmware's PID controller; no solver
//!   work.
//! - [`Task::step`] runs in the app task at the NMPC's rate: it reads the state, writes the stage
//!   references (the setpoint extrapolated over the horizon), runs `prepare`, reads the newest
//!   state again, runs `feedback` and publishes `[T, w]` stamped with the state's time.

use crate::convert::{is_position_setpoint, level_setpoint, rad, rate_setpoint, state_to_x0};
use crate::exchange::{Reader, SeqLock, Words};
use crate::fallback::{Decision, Limits, Solution, decide};
use crate::types::{Setpoint, State, mode};
use core::sync::atomic::{AtomicU32, Ordering};
use nanompc_onboard::OnboardNmpc;
use nanompc_onboard::reference::Extrapolated;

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
    /// Reference yaw in rad.
    pub yaw_rad: f32,
    /// Whether the setpoint is a position setpoint.
    pub engaged: bool,
}

/// Words of a [`StateMsg`].
pub const STATE_WORDS: usize = 23;
/// Words of a [`Solution`].
pub const SOLUTION_WORDS: usize = 8;

impl StateMsg {
    /// From the firmware's setpoint and state: position, velocity and acceleration of the
    /// setpoint (world frame; a body-frame velocity counts as zero), its yaw when the yaw is in
    /// absolute mode, else the current yaw (so the NMPC does not fight a yaw-rate pilot).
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
            yaw_rad: rad(yaw_deg),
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
        for v in self.pos.iter().chain(&self.vel).chain(&self.acc) {
            c.putf(*v);
        }
        c.putf(self.yaw_rad).put(self.engaged as u32);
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
        {
            *v = r.getf();
        }
        m.yaw_rad = r.getf();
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

/// Everything shared between the stabilizer and the app task (a `static` in the firmware).
#[derive(Debug)]
pub struct Glue {
    state: SeqLock<STATE_WORDS>,
    solution: SeqLock<SOLUTION_WORDS>,
    /// The callback's own copy of the last solution it could read.
    cached: SeqLock<SOLUTION_WORDS>,
    /// Callback decisions by kind: pass-through, nmpc, level, off.
    decisions: [AtomicU32; 4],
    /// The limits the callback applies.
    pub limits: Limits,
    /// Hover thrust in N for the level fallback.
    pub hover_thrust_n: f32,
}

impl Glue {
    /// Nothing published yet.
    pub const fn new(limits: Limits, hover_thrust_n: f32) -> Self {
        Self {
            state: SeqLock::new(),
            solution: SeqLock::new(),
            cached: SeqLock::new(),
            decisions: [const { AtomicU32::new(0) }; 4],
            limits,
            hover_thrust_n,
        }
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

    /// Callback decisions so far: pass-through, nmpc, level, off.
    pub fn decision_counts(&self) -> [u32; 4] {
        core::array::from_fn(|i| self.decisions[i].load(Ordering::Relaxed))
    }
}

/// The stabilizer's side, once per `controllerOutOfTree` call: returns the setpoint to hand to
/// the PID controller and the decision taken.
pub fn callback(g: &Glue, sp: &Setpoint, st: &State, step: u32) -> (Setpoint, Decision) {
    let msg = StateMsg::new(sp, st, step);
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
    let d = decide(msg.engaged, &sol, step, g.hover_thrust_n, &g.limits);
    let (k, out) = match d {
        Decision::PassThrough => (0, *sp),
        Decision::Rates(c) => (1, rate_setpoint(sp, &c)),
        Decision::Level { thrust_cmd } => (2, level_setpoint(sp, thrust_cmd)),
        Decision::Off => (3, level_setpoint(sp, 0.0)),
    };
    let c = &g.decisions[k];
    c.store(c.load(Ordering::Relaxed).wrapping_add(1), Ordering::Relaxed);
    (out, d)
}

/// Statistics of the app task (`nmpc_stats_t`).
#[repr(C)]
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
    /// Callback decisions: pass-through, nmpc, level, off.
    pub decisions: [u32; 4],
}

/// The app task's state: the controller and what it remembers between periods.
#[derive(Debug)]
pub struct Task<B: AsMut<[f32]> + AsRef<[f32]>> {
    ctrl: OnboardNmpc<B>,
    engaged: bool,
    has_good: bool,
    good_stamp: u32,
    /// Statistics.
    pub stats: Stats,
}

impl<B: AsMut<[f32]> + AsRef<[f32]>> Task<B> {
    /// Wraps a built controller.
    pub fn new(ctrl: OnboardNmpc<B>) -> Self {
        Self {
            ctrl,
            engaged: false,
            has_good: false,
            good_stamp: 0,
            stats: Stats::default(),
        }
    }

    /// The controller.
    pub fn controller(&self) -> &OnboardNmpc<B> {
        &self.ctrl
    }

    /// One NMPC period; returns a [`status`] code.
    pub fn step(&mut self, g: &Glue) -> i32 {
        let r = self.step_inner(g);
        self.stats.last_status = r;
        self.stats.decisions = g.decision_counts();
        r
    }

    fn step_inner(&mut self, g: &Glue) -> i32 {
        let Some(m) = g.latest_state(8) else {
            return if g.state.try_read().is_some_and(|(s, _)| s == 0) {
                status::NO_STATE
            } else {
                status::BUSY
            };
        };
        if !m.engaged {
            self.engaged = false;
            return status::IDLE;
        }
        if !self.engaged || !self.ctrl.is_initialized() {
            // Engaging: cold start from the measured state (BENCHMARK.md's first guess).
            self.ctrl.initialize(&m.x0);
            self.engaged = true;
        }
        // References, then prepare, before the newest measurement.
        let e = Extrapolated {
            t0_s: 0.0,
            pos: m.pos,
            vel: m.vel,
            acc: m.acc,
            yaw_rad: m.yaw_rad,
            horizon_s: self.ctrl.dt_s() * self.ctrl.horizon() as f32,
        };
        self.ctrl.set_references(0.0, &e);
        let prep = self.ctrl.prepare();
        // The freshest state for the feedback (the stabilizer ran meanwhile).
        let m2 = g.latest_state(8).filter(|n| n.engaged).unwrap_or(m);
        let fb = match prep {
            Ok(()) => self.ctrl.feedback(&m2.x0),
            Err(e) => Err(e),
        };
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
    use nanompc_onboard::OnboardConfig;
    use nanompc_onboard::plant::RatePlantF32;
    use std::vec;
    use std::vec::Vec;

    const HOVER: f32 = 0.027 * 9.81;

    fn task() -> Task<Vec<f32>> {
        let cfg = OnboardConfig::crazyflie(10);
        let buf = vec![0.0; OnboardNmpc::<Vec<f32>>::buffer_len(10)];
        Task::new(OnboardNmpc::new(&cfg, buf).unwrap())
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
        let g = Glue::new(Limits::default(), HOVER);
        let mut t = task();
        assert_eq!(t.step(&g), status::NO_STATE);
        let st = firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // Not a position setpoint: the PID flies it unchanged, the NMPC idles.
        let manual = Setpoint::default();
        let (out, d) = callback(&g, &manual, &st, 10);
        assert_eq!((out, d), (manual, Decision::PassThrough));
        assert_eq!(t.step(&g), status::IDLE);
        // A position setpoint before any solution: motors off, never a blind hover thrust.
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        let (out, d) = callback(&g, &sp, &st, 11);
        assert_eq!(d, Decision::Off);
        assert_eq!(out.thrust, 0.0);
        assert_eq!(t.step(&g), status::OK);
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
        let g = Glue::new(Limits::default(), HOVER);
        let mut t = task();
        let st = firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        callback(&g, &sp, &st, 1000);
        assert_eq!(t.step(&g), status::OK);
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
        let g = Glue::new(Limits::default(), HOVER);
        let mut t = task();
        let good = firmware_state(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let sp = position_setpoint([0.0, 0.0, 1.0]);
        callback(&g, &sp, &good, 100);
        assert_eq!(t.step(&g), status::OK);
        // A non-finite estimate: the solver refuses it.
        let mut bad = good;
        bad.position.x = f32::NAN;
        callback(&g, &sp, &bad, 120);
        assert_eq!(t.step(&g), status::ERR_SOLVER);
        assert_eq!(t.stats.failures, 1);
        let (_, d) = callback(&g, &sp, &bad, 121);
        assert!(matches!(d, Decision::Level { .. }), "{d:?}");
        // Recovers on the next good estimate.
        callback(&g, &sp, &good, 140);
        assert_eq!(t.step(&g), status::OK);
        let (_, d) = callback(&g, &sp, &good, 141);
        assert!(matches!(d, Decision::Rates(_)));
    }

    /// The whole glue in closed loop at the firmware's rates: callback at 1 kHz, NMPC at 50 Hz,
    /// an ideal rate loop, the f32 plant. From (0, 0, 0.5) m to the setpoint (0.3, -0.2, 1.0) m.
    fn fly_to_setpoint() -> (f32, Stats, [f32; 10]) {
        let g = Glue::new(Limits::default(), HOVER);
        let mut t = task();
        let mut plant = RatePlantF32::new(
            [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            0.027,
            9.81,
            1,
        );
        let target = [0.3, -0.2, 1.0];
        let sp = position_setpoint(target);
        let mut worst_late = 0.0f32;
        for step in 0..6000u32 {
            let st = firmware_state(&plant.state());
            let (out, d) = callback(&g, &sp, &st, step);
            let u = match d {
                Decision::Rates(_) => ideal_rate_loop(&out),
                Decision::Off => [0.0, 0.0, 0.0, 0.0],
                other => panic!("step {step}: {other:?}"),
            };
            if step >= 3000 {
                let p = plant.state();
                let e = (0..3)
                    .map(|i| (p[i] - target[i]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                worst_late = worst_late.max(e);
            }
            plant.advance(&u, 1e-3);
            if step % 20 == 0 {
                let r = t.step(&g);
                assert_eq!(r, status::OK, "step {step}");
            }
        }
        (worst_late, t.stats, plant.state())
    }

    #[test]
    fn closed_loop_through_the_glue_reaches_the_setpoint() {
        let (err, stats, _) = fly_to_setpoint();
        assert_eq!(stats.failures, 0);
        assert!(err < 0.02, "position error after 3 s: {err} m");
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
