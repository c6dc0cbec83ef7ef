//! The host's `pillar` scenario in `f32`, flown by the constrained controller, instrumented for
//! the emulator.
//!
//! `nanompc_sim::Scenario::pillar`: from rest at (0, 0, 1) m to (4, 0, 1) m on a cruise at
//! 0.9 m/s (quintic-smoothstep speed ramps of 1.5 s), held until 10 s, through a vertical
//! pillar of radius 0.15 m at (2, 0.05). [`run`] flies it against the reference plant with the
//! true obstacles given to the controller at every step (the host's `ObstacleSource::Truth`),
//! and measures the body's clearance (distance to the nearest surface less a body radius of
//! 0.05 m) every 5 ms, as the host's `ObstaclePlant` does: the plant is advanced in pieces of
//! 5 ms, each with 10 RK4 steps and the quaternion re-normalised.

use crate::closed_loop::{Probe, StepCost, controller_step};
use crate::config::OnboardConfig;
use crate::constraints::{MAX_OBSTACLES, OnboardConstraints};
use crate::controller::OnboardNmpc;
use crate::plant::RatePlantF32;
use crate::reference::{Piecewise, Poly4d, Reference};
use nanompc_quad::Obstacle;

/// The scenario's length in s.
pub const DURATION_S: f32 = 10.0;
/// The clearance is checked this often, s (the host's `CHECK_STEP_S`).
pub const CHECK_STEP_S: f32 = 0.005;
/// The body's radius, m (the host's `BODY_RADIUS_M`).
pub const BODY_RADIUS_M: f32 = 0.05;

/// The pillar, then three more pillars beside the path (within the rows' reach all the way, so
/// that their rows are switched on, but never in the way): the first `k` are the world of a run
/// with `k` obstacle rows.
pub const WORLD: [Obstacle<f32>; MAX_OBSTACLES] = [
    pillar(2.0, 0.05),
    pillar(1.0, 0.9),
    pillar(3.0, -0.9),
    pillar(2.5, 1.2),
];

const fn pillar(x: f32, y: f32) -> Obstacle<f32> {
    Obstacle {
        shape: nanompc_quad::Shape::Cylinder,
        center: [x, y, 0.0],
        velocity: [0.0; 3],
        radius: 0.15,
    }
}

/// The rest-to-rest cruise of `nanompc_sim::scenario::cruise` along x from `x0` to `x1` at
/// height `z` (speed `v`, ramps of `tr` s), as three pieces in the firmware's layout, computed in
/// `f32`.
pub fn cruise_x(x0: f32, x1: f32, z: f32, v: f32, tr: f32) -> [Poly4d; 3] {
    let len = x1 - x0;
    let (t3, t4, t5) = (tr * tr * tr, tr * tr * tr * tr, tr * tr * tr * tr * tr);
    let up = [0.0, 0.0, 0.0, 0.0, 2.5 * v / t3, -3.0 * v / t4, v / t5, 0.0];
    let flat = [0.0, v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let down = [0.0, v, 0.0, 0.0, -2.5 * v / t3, 3.0 * v / t4, -v / t5, 0.0];
    let piece = |s0: f32, c: [f32; 8], duration: f32| {
        let mut p = Poly4d {
            duration,
            ..Poly4d::default()
        };
        p.p[0] = c;
        p.p[0][0] = x0 + s0;
        p.p[2][0] = z;
        p
    };
    [
        piece(0.0, up, tr),
        piece(0.5 * v * tr, flat, (len - v * tr) / v),
        piece(len - 0.5 * v * tr, down, tr),
    ]
}

/// The pillar scenario's reference pieces.
pub fn pillar_reference() -> [Poly4d; 3] {
    cruise_x(0.0, 4.0, 1.0, 0.9, 1.5)
}

/// What a run measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObstacleResult {
    /// Control steps.
    pub steps: u32,
    /// Steps that ended in a solver error.
    pub failures: u32,
    /// Smallest clearance of the body to the world's obstacles, m (negative: a collision).
    pub min_clearance_m: f32,
    /// RMS position error against the reference over the run, m.
    pub rmse_m: f32,
    /// Largest QP iteration count of a step.
    pub qp_iters_max: u32,
    /// QP iterations over the run.
    pub qp_iters_total: u32,
    /// Largest row value at the measured state (constraint violation, m), 0 if none.
    pub violation_max_m: f32,
    /// Obstacle rows switched on at the first step.
    pub rows_on: u32,
}

/// The clearance of a body at `p` among `world`, m.
pub fn clearance(p: &[f32; 3], world: &[Obstacle<f32>]) -> f32 {
    world
        .iter()
        .map(|o| o.distance(p, 0.0) - BODY_RADIUS_M)
        .fold(f32::INFINITY, f32::min)
}

/// Flies the pillar scenario for `steps` control periods with `ctrl` (freshly built, not yet
/// initialised) among the first `k` obstacles of [`WORLD`], which it is given at every step.
/// The clearance is measured to the same `k` obstacles (with `k = 0`, to the pillar: what the
/// vehicle would hit). `on_step` gets every step's cost.
#[allow(clippy::too_many_arguments)]
pub fn run<B, P, F, const R: usize>(
    ctrl: &mut OnboardNmpc<B, OnboardConstraints<R>>,
    cfg: &OnboardConfig,
    k: usize,
    steps: usize,
    probe: &mut P,
    overhead: u32,
    mut on_step: F,
) -> ObstacleResult
where
    B: AsMut<[f32]> + AsRef<[f32]>,
    P: Probe,
    F: FnMut(usize, &StepCost),
{
    let k = k.min(OnboardConstraints::<R>::OBSTACLE_ROWS);
    let world = &WORLD[..k];
    let measured = if k == 0 { &WORLD[..1] } else { world };
    let pieces = pillar_reference();
    let reference = Piecewise {
        pieces: &pieces,
        t_start_s: 0.0,
    };
    let x0 = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut plant = RatePlantF32::new(x0, cfg.mass_kg, cfg.gravity_m_s2, 10);
    let period = ctrl.dt_s();
    let pieces_per_period = (period / CHECK_STEP_S + 0.5) as usize;
    let piece = period / pieces_per_period as f32;
    let mut res = ObstacleResult {
        min_clearance_m: clearance(&[0.0, 0.0, 1.0], measured),
        ..ObstacleResult::default()
    };
    let mut sum = 0.0f32;
    for step in 0..steps {
        let t = step as f32 * period;
        let x = plant.state();
        if !ctrl.is_initialized() {
            ctrl.initialize(&x);
        }
        // The world is valid by construction: this cannot be refused.
        let on = ctrl.set_obstacles(&[x[0], x[1], x[2]], world).unwrap_or(0);
        if step == 0 {
            res.rows_on = on as u32;
        }
        probe.stack_begin();
        let cost = controller_step(ctrl, t, &reference, &x, probe, overhead);
        probe.stack_end();
        on_step(step, &cost);
        res.failures += u32::from(!cost.ok);
        res.qp_iters_max = res.qp_iters_max.max(cost.qp_iters);
        res.qp_iters_total += cost.qp_iters;
        res.violation_max_m = res
            .violation_max_m
            .max(ctrl.constraints().violation(&x, 0.0));
        let r = reference.sample(t);
        let e2: f32 = (0..3).map(|i| (x[i] - r.pos[i]) * (x[i] - r.pos[i])).sum();
        sum += e2;
        let u = ctrl.command();
        for _ in 0..pieces_per_period {
            plant.advance(&u, piece);
            let p = plant.state();
            res.min_clearance_m = res
                .min_clearance_m
                .min(clearance(&[p[0], p[1], p[2]], measured));
        }
    }
    res.steps = steps as u32;
    res.rmse_m = nanompc_ocp::Scalar::sqrt(sum / steps.max(1) as f32);
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::NoProbe;
    use crate::constraints::OnboardLimits;

    extern crate std;
    use std::vec;
    use std::vec::Vec;

    fn fly(k: usize, limits: &OnboardLimits) -> ObstacleResult {
        let cfg = OnboardConfig::reference(10).constrained();
        let len = OnboardNmpc::<Vec<f32>, OnboardConstraints>::buffer_len(10);
        let mut c: OnboardNmpc<_, OnboardConstraints> =
            OnboardNmpc::with_constraints(&cfg, limits, vec![0.0; len]).unwrap();
        run(&mut c, &cfg, k, 100, &mut NoProbe, 0, |_, _| {})
    }

    /// The pillar flown by the engine's solver with the dual active-set method's scratch in the
    /// buffer and tolerance `tol`: (failed steps, closest approach).
    fn fly_with_active_set(tol: f32, scratch: bool) -> (u32, f32) {
        use nanompc_quad::mpc;
        // The constrained controller's settings (its iteration budget) with tolerance `tol`.
        let mut cfg = OnboardConfig::reference(10).constrained();
        cfg.qp_tol = tol;
        let mut settings = cfg.mpc_settings().solver_settings();
        settings.active_set_scratch = scratch;
        let b = mpc::builder(&cfg.vehicle(), &cfg.mpc_settings())
            .unwrap()
            .settings(settings)
            .constraints(OnboardConstraints::<6>::new(OnboardLimits::OBSTACLES));
        let len = b.buffer_len();
        let mut s = b.build(vec![0.0f32; len]).unwrap();
        let pieces = pillar_reference();
        let r = Piecewise {
            pieces: &pieces,
            t_start_s: 0.0,
        };
        let mut plant = RatePlantF32::new(
            [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            cfg.mass_kg,
            cfg.gravity_m_s2,
            10,
        );
        let hover = [cfg.hover_thrust_n(), 0.0, 0.0, 0.0];
        s.initialize(&plant.state(), &hover);
        let (mut fails, mut closest) = (0, f32::INFINITY);
        for step in 0..100 {
            let t = step as f32 * 0.1;
            let x = plant.state();
            s.constraints_mut()
                .set_obstacles(&[x[0], x[1], x[2]], &WORLD[..1])
                .unwrap();
            for j in 0..=10 {
                let q = r.sample(t + j as f32 * 0.1);
                let xr = [
                    q.pos[0], q.pos[1], q.pos[2], 1.0, 0.0, 0.0, 0.0, q.vel[0], q.vel[1], q.vel[2],
                ];
                if j < 10 {
                    s.set_reference(j, &xr, &hover).unwrap();
                } else {
                    s.set_terminal_reference(&xr);
                }
            }
            fails += u32::from(s.prepare().and_then(|_| s.feedback(&x)).is_err());
            for _ in 0..20 {
                plant.advance(&s.command(), 0.005);
                let p = plant.state();
                closest = closest.min(clearance(&[p[0], p[1], p[2]], &WORLD[..1]));
            }
        }
        (fails, closest)
    }

    #[test]
    fn without_the_active_set_the_interior_point_needs_the_looser_tolerance() {
        // The exact active-set QP at the engine's f32 tolerance: every step solves.
        let (fails, exact) = fly_with_active_set(1e-5, true);
        assert_eq!(fails, 0);
        // The interior point alone at 1e-5: its factorisation fails in f32 on some steps
        // (measured: 7 of 100).
        let (fails, _) = fly_with_active_set(1e-5, false);
        assert!(fails > 0, "{fails}");
        // At CONSTRAINED_QP_TOL every step solves, with the exact solution's closest approach
        // (measured: 0.113078 against 0.113103 m).
        let r = fly(1, &OnboardLimits::OBSTACLES);
        assert_eq!(r.failures, 0);
        assert!(
            (r.min_clearance_m - exact).abs() < 1e-4,
            "{} vs {exact}",
            r.min_clearance_m
        );
    }

    #[test]
    fn the_cruise_is_the_hosts() {
        use nanompc_traj::Trajectory;
        // The host's pillar reference: the same cruise in f64 (nanompc_sim's scenario).
        let host = nanompc_traj::cruise([0.0, 0.0, 1.0], [4.0, 0.0, 1.0], 0.9, 1.5, 0.0).unwrap();
        let pieces = pillar_reference();
        let mine = Piecewise {
            pieces: &pieces,
            t_start_s: 0.0,
        };
        for i in 0..=110 {
            let t = i as f32 * 0.1;
            let (a, b) = (mine.sample(t), host.sample(t as f64));
            for j in 0..3 {
                // f32 coefficients and evaluation at up to 4 m: a few ulp of 4 m.
                assert!((a.pos[j] as f64 - b.pos[j]).abs() < 2e-6, "t {t} pos {j}");
                assert!((a.vel[j] as f64 - b.vel[j]).abs() < 2e-6, "t {t} vel {j}");
            }
        }
    }

    #[test]
    fn the_constrained_controller_flies_past_the_pillar() {
        let r = fly(1, &OnboardLimits::OBSTACLES);
        assert_eq!(r.failures, 0, "{r:?}");
        assert_eq!(r.rows_on, 1);
        // The margin is 0.15 m less the 0.05 m body: a clearance of 0.1 m is the row met
        // exactly (measured 0.1131 m; the host's f64 run of the same problem is compared by
        // `cargo xtask onboard`).
        assert!(r.min_clearance_m > 0.09, "{r:?}");
        // Without the obstacle row it flies into the pillar (the reference passes 0.05 m from
        // its centre).
        let blind = fly(0, &OnboardLimits::OBSTACLES);
        assert!(blind.min_clearance_m < -0.1, "{blind:?}");
    }

    #[test]
    fn one_row_per_stage_is_enough_for_the_pillar() {
        let cfg = OnboardConfig::reference(10).constrained();
        let len = OnboardNmpc::<Vec<f32>, OnboardConstraints<1>>::buffer_len(10);
        let mut c: OnboardNmpc<_, OnboardConstraints<1>> =
            OnboardNmpc::with_constraints(&cfg, &OnboardLimits::OBSTACLES, vec![0.0; len]).unwrap();
        let one = run(&mut c, &cfg, 4, 100, &mut NoProbe, 0, |_, _| {});
        assert_eq!((one.failures, one.rows_on), (0, 1), "{one:?}");
        // Floor and tilt never bind here: the same flight as with all six rows, to rounding.
        let six = fly(1, &OnboardLimits::OBSTACLES);
        assert!(
            (one.min_clearance_m - six.min_clearance_m).abs() < 1e-4,
            "{one:?} {six:?}"
        );
    }

    #[test]
    fn more_obstacles_switch_on_more_rows_and_change_nothing_beside_the_path() {
        let one = fly(1, &OnboardLimits::OBSTACLES);
        let four = fly(4, &OnboardLimits::OBSTACLES);
        assert_eq!(four.rows_on, 4);
        assert_eq!(four.failures, 0);
        // The pillars beside the path are never closer than 0.5 m: the flight is about the
        // same (the screened rows do not enter the QP).
        assert!(
            (four.min_clearance_m - one.min_clearance_m).abs() < 5e-3,
            "{one:?} {four:?}"
        );
    }
}
