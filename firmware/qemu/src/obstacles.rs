//! The constrained controller's programs (`onboard-obs-n10`: six rows per stage; `onboard-obs1-n10`:
//! one): the host's pillar scenario in `f32` (`nanompc_onboard::obstacle_loop`), flown once per
//! set of rows switched on, each step's instructions counted, the stack painted, and the
//! closest approach printed as its bit pattern; and `size-obs*-n10`, the constrained controller
//! alone for its flash.

use crate::out::{Checks, Line, kf, kv};
use crate::{probe, semihosting};
use core::mem::MaybeUninit;
use nanompc_onboard::closed_loop::median_u32;
use nanompc_onboard::constraints::{OnboardConstraints, OnboardLimits};
use nanompc_onboard::obstacle_loop::{self, ObstacleResult};
use nanompc_onboard::{OnboardConfig, OnboardNmpc, StepCost};

/// The constrained controller with `R` rows per stage over a `static` buffer.
pub type ObsController<const R: usize> = OnboardNmpc<&'static mut [f32], OnboardConstraints<R>>;

/// One flight of the pillar scenario: its name in the report, the obstacles given (the first
/// `k` of `obstacle_loop::WORLD`), and whether the floor and tilt rows are on.
#[derive(Clone, Copy, Debug)]
pub struct Run {
    /// Report key prefix.
    pub name: &'static str,
    /// Obstacles given to the controller.
    pub obstacles: usize,
    /// Floor and tilt limit on.
    pub limits: bool,
}

/// The six-row program's flights: no row on; the floor and tilt only; with 1, 2 and 4
/// obstacles.
pub const RUNS_SIX: [Run; 5] = [
    Run {
        name: "off",
        obstacles: 0,
        limits: false,
    },
    Run {
        name: "k0",
        obstacles: 0,
        limits: true,
    },
    Run {
        name: "k1",
        obstacles: 1,
        limits: true,
    },
    Run {
        name: "k2",
        obstacles: 2,
        limits: true,
    },
    Run {
        name: "k4",
        obstacles: 4,
        limits: true,
    },
];

/// The one-row program's flight: the pillar.
pub const RUNS_ONE: [Run; 1] = [Run {
    name: "k1",
    obstacles: 1,
    limits: true,
}];

const STEPS: usize = 100;
static mut COST_RTI: [u32; STEPS] = [0; STEPS];

fn limits(on: bool) -> OnboardLimits {
    let mut l = OnboardLimits::OBSTACLES;
    if !on {
        l.z_min_m = None;
        l.cos_tilt_max = None;
    }
    l
}

/// Builds the controller straight into its static slot; never inlined (as the unconstrained
/// programs' `build_into`).
#[inline(never)]
fn build_into<const R: usize>(
    slot: &mut MaybeUninit<ObsController<R>>,
    cfg: &OnboardConfig,
    lim: &OnboardLimits,
    buf: &'static mut [f32],
) -> bool {
    match ObsController::<R>::with_constraints(cfg, lim, buf) {
        Ok(c) => {
            slot.write(c);
            true
        }
        Err(_) => false,
    }
}

/// The program: every flight of `runs` with the controller in `slot` over `buf`.
///
/// # Safety
/// `slot` and `buf`/`len` must be `static`s used by nothing else; call once.
pub unsafe fn program<const R: usize>(
    slot: *mut MaybeUninit<ObsController<R>>,
    buf: *mut f32,
    len: usize,
    runs: &[Run],
) -> ! {
    probe::init();
    let mut checks = Checks::default();
    let n = 10;
    Line::new()
        .s("# nanompc onboard, constrained (pillar): target ")
        .s(probe::NAME)
        .s(", N = ")
        .u(n as u64)
        .s(", rows per stage ")
        .u(R as u64)
        .end();
    let cal = crate::calibrated(&mut checks);
    let cfg = OnboardConfig::reference(n).constrained();
    kv("horizon", n as u64);
    kv("steps", STEPS as u64);
    kv("rows_per_stage", R as u64);
    kv("runs", runs.len() as u64);
    kv(
        "controller_struct_bytes",
        core::mem::size_of::<ObsController<R>>() as u64,
    );
    kv("buffer_f32", ObsController::<R>::buffer_len(n) as u64);
    checks.check(
        len >= ObsController::<R>::buffer_len(n),
        "static buffer holds buffer_len(N)",
    );
    for run in runs {
        let mut ins = probe::Instruments::default();
        // SAFETY: the caller's statics, used only here, single-threaded; the previous
        // controller over the buffer is overwritten and never used again.
        let slot = unsafe { &mut *slot };
        let slice: &'static mut [f32] = unsafe { core::slice::from_raw_parts_mut(buf, len) };
        if !build_into(slot, &cfg, &limits(run.limits), slice) {
            checks.check(false, "constrained controller builds");
            continue;
        }
        // SAFETY: initialised by build_into.
        let ctrl = unsafe { slot.assume_init_mut() };
        let costs = (&raw mut COST_RTI) as *mut u32;
        let res = obstacle_loop::run(
            ctrl,
            &cfg,
            run.obstacles,
            STEPS,
            &mut ins,
            cal.overhead,
            |k, c: &StepCost| {
                if k < STEPS {
                    // SAFETY: k < STEPS; the array is only used in this function.
                    unsafe { costs.add(k).write(c.rti) };
                }
            },
        );
        // SAFETY: the loop has finished.
        let v = unsafe { core::slice::from_raw_parts_mut(costs, STEPS) };
        report(run, &res, v, ins.stack_max, &mut checks);
    }
    kf("dt_s", cfg.dt_s());
    checks.finish()
}

fn report(run: &Run, res: &ObstacleResult, rti: &mut [u32], stack: usize, checks: &mut Checks) {
    let key = |k: &str| Line::new().s("@ ").s(run.name).s("_").s(k).s(" ");
    key("instr_rti_first").u(rti[0] as u64).end();
    key("instr_rti_max")
        .u(rti.iter().copied().max().unwrap_or(0) as u64)
        .end();
    key("instr_rti_total")
        .u(rti.iter().map(|&v| v as u64).sum())
        .end();
    key("instr_rti_median").u(median_u32(rti) as u64).end();
    key("stack_step_bytes").u(stack as u64).end();
    key("failures").u(res.failures as u64).end();
    key("qp_iters_max").u(res.qp_iters_max as u64).end();
    key("qp_iters_total").u(res.qp_iters_total as u64).end();
    key("rows_on").u(res.rows_on as u64).end();
    key("obstacles").u(run.obstacles as u64).end();
    key("limits").u(run.limits as u64).end();
    key("min_clearance_m")
        .x(res.min_clearance_m.to_bits())
        .end();
    key("rmse_m").x(res.rmse_m.to_bits()).end();
    key("violation_max_m")
        .x(res.violation_max_m.to_bits())
        .end();
    checks.check(res.failures == 0, "pillar: every RTI step succeeded");
    if run.obstacles > 0 {
        checks.check(
            res.min_clearance_m > 0.0,
            "pillar: no collision (clearance above 0)",
        );
    }
    checks.check(
        stack + 64 < probe::STACK_WINDOW,
        "stack use measured inside the painted window",
    );
}

/// The constrained controller alone (as `size_probe`): built, obstacles set, one RTI step from
/// a hover start on the firmware's reference path, exit.
///
/// # Safety
/// As [`program`].
pub unsafe fn size_probe<const R: usize>(
    slot: *mut MaybeUninit<ObsController<R>>,
    buf: *mut f32,
    len: usize,
) -> ! {
    use core::hint::black_box;
    use nanompc_onboard::reference::Extrapolated;
    let cfg = black_box(OnboardConfig::reference(10).constrained());
    // SAFETY: as in `program`.
    let slot = unsafe { &mut *slot };
    let slice: &'static mut [f32] = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    if !build_into(slot, &cfg, &black_box(OnboardLimits::OBSTACLES), slice) {
        semihosting::exit(false);
    }
    // SAFETY: initialised by build_into.
    let ctrl = unsafe { slot.assume_init_mut() };
    let x0: [f32; 10] = black_box([0.0, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let obs = black_box(obstacle_loop::WORLD);
    let k = black_box(R.min(obs.len()));
    let set = ctrl.set_obstacles(&[0.0, 0.0, 0.9], &obs[..k]).is_ok();
    let sp = black_box(Extrapolated {
        t0_s: 0.0,
        pos: [0.0, 0.0, 1.0],
        vel: [0.0; 3],
        acc: [0.0; 3],
        yaw_rad: 0.1,
        horizon_s: 1.0,
    });
    ctrl.initialize(&x0);
    ctrl.set_references(0.0, &sp);
    let ok = set && ctrl.prepare().is_ok() && ctrl.feedback(&x0).is_ok();
    black_box(ctrl.command());
    semihosting::exit(ok)
}
