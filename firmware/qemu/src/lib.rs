//! # nanompc-qemu: the onboard NMPC on emulated microcontrollers
//!
//! One program per horizon (`onboard-n10`, `onboard-n20`), built for `thumbv7em-none-eabihf`
//! (QEMU `-M netduinoplus2`, an STM32F405), `riscv32imc-unknown-none-elf` (QEMU `-M virt` with
//! an RV32IMC CPU without F and D, the GAP8 class) and `riscv32imafc-unknown-none-elf` (the same
//! board with F and without D: hardware `f32`, the GAP9 / ESP32-C class). Each program
//!
//! 1. calibrates the instruction counter against a loop of known length,
//! 2. flies the reference problem's hover and helix in closed loop in `f32` (20 s each) with the
//!    controller in `static` memory, counting the instructions of every RTI step (prepare and
//!    feedback separately) and the stack the controller uses,
//! 3. prints `@ key value` lines, one `ok`/`FAIL` line per check, and `N passed, N failed`,
//! 4. exits through semihosting with status 0 only if every check passed.
//!
//! The constrained controller has programs of its own ([`obstacles`]: the host's pillar
//! scenario with the obstacle rows).
//!
//! `cargo xtask onboard` builds, runs and parses them, and compares the tracking errors with the
//! host's `f64` simulator.

#![no_std]
// `&mut *(&raw mut STATIC)` is the edition-2024 way to borrow a `static mut` once; index loops
// over matrix rows read as the mathematics (as in the main workspace).
#![allow(clippy::deref_addrof, clippy::needless_range_loop)]

mod breakdown;
pub mod isa;
pub mod obstacles;
pub mod out;
pub mod probe;
mod rt;
pub mod semihosting;

use core::mem::MaybeUninit;
use nanompc_onboard::closed_loop::{self, median_u32};
use nanompc_onboard::{OnboardConfig, OnboardNmpc, Scenario, StepCost};
use out::{Checks, Line, kf, kv};

/// The controller type of the programs: the onboard NMPC over a `static` buffer.
pub type Controller = OnboardNmpc<&'static mut [f32]>;

/// The controller's own storage (its buffer is the program's `NMPC_BUF`).
#[unsafe(no_mangle)]
static mut NMPC_CTRL: MaybeUninit<Controller> = MaybeUninit::uninit();

const MAX_STEPS: usize = 400;
static mut COST_REF: [u32; MAX_STEPS] = [0; MAX_STEPS];
static mut COST_PREP: [u32; MAX_STEPS] = [0; MAX_STEPS];
static mut COST_FB: [u32; MAX_STEPS] = [0; MAX_STEPS];
static mut COST_RTI: [u32; MAX_STEPS] = [0; MAX_STEPS];

/// Calibrates the instruction counter, prints the calibration and checks one count per
/// instruction.
pub(crate) fn calibrated(checks: &mut Checks) -> probe::Calibration {
    let cal = probe::calibrate();
    kv("calib_read_overhead", cal.overhead as u64);
    kv("calib_loop_1000", cal.loop_1000 as u64);
    kv("calib_loop_3000", cal.loop_3000 as u64);
    checks.check(
        cal.one_per_instruction(),
        "instruction counter: +4000 for 2000 more loop iterations (one count per instruction)",
    );
    cal
}

/// Builds the controller straight into its static slot, as the firmware's task init does; never
/// inlined, so its stack use is measured below the caller's frame.
#[inline(never)]
fn build_into(
    slot: &mut MaybeUninit<Controller>,
    cfg: &OnboardConfig,
    buf: &'static mut [f32],
) -> bool {
    match Controller::new(cfg, buf) {
        Ok(c) => {
            slot.write(c);
            true
        }
        Err(_) => false,
    }
}

/// Prints median and max of one phase's counts (sorts `v`).
fn phase(scn: &str, key: &str, v: &mut [u32]) {
    let max = v.iter().copied().max().unwrap_or(0);
    let med = median_u32(v);
    Line::new()
        .s("@ ")
        .s(scn)
        .s("_instr_")
        .s(key)
        .s("_median ")
        .u(med as u64)
        .end();
    Line::new()
        .s("@ ")
        .s(scn)
        .s("_instr_")
        .s(key)
        .s("_max ")
        .u(max as u64)
        .end();
}

/// The program: `buf` is the controller's buffer (`static`, at least
/// `Controller::buffer_len(n)` numbers), `n` the horizon.
///
/// # Safety
/// `buf`/`len` must describe a `static` `f32` array used by nothing else; call once.
pub unsafe fn program(n: usize, buf: *mut f32, len: usize) -> ! {
    probe::init();
    // Whole-program high-water mark: paint everything between .bss and this frame now, read it
    // at the end (this frame's own size is added from the stack top).
    let mut whole = probe::Instruments::default();
    whole.paint_all();
    let mut checks = Checks {
        passed: 0,
        failed: 0,
    };
    Line::new()
        .s("# nanompc onboard: target ")
        .s(probe::NAME)
        .s(", counter ")
        .s(probe::COUNTER)
        .s(", N = ")
        .u(n as u64)
        .end();

    let cal = calibrated(&mut checks);

    let cfg = OnboardConfig::reference(n);
    let steps = (20.0 / cfg.dt_s() + 0.5) as usize;
    let steps = steps.min(MAX_STEPS);
    kv("horizon", n as u64);
    kv("steps", steps as u64);
    kv(
        "controller_struct_bytes",
        core::mem::size_of::<Controller>() as u64,
    );
    kv("buffer_f32", Controller::buffer_len(n) as u64);
    checks.check(
        len >= Controller::buffer_len(n),
        "static buffer holds buffer_len(NX, NU, N)",
    );

    for scenario in [Scenario::Hover, Scenario::Helix] {
        let scn = scenario.name();
        let mut ins = probe::Instruments::default();
        // Build the controller in its static slot (the engine zeroes the buffer).
        ins.paint();
        // SAFETY: the buffer is the program's static, used only by the controller being built
        // (the previous one is overwritten and was never used after its run); the slot is only
        // accessed here, single-threaded.
        let slot = unsafe { &mut *(&raw mut NMPC_CTRL) };
        let slice: &'static mut [f32] = unsafe { core::slice::from_raw_parts_mut(buf, len) };
        let built = build_into(slot, &cfg, slice);
        let init_stack = ins.measure();
        if !built {
            checks.check(false, "controller builds");
            continue;
        }
        // SAFETY: initialised by build_into.
        let ctrl: &mut Controller = unsafe { slot.assume_init_mut() };
        ins.stack_max = 0;

        let (cr, cp, cf, ct) = (
            (&raw mut COST_REF) as *mut u32,
            (&raw mut COST_PREP) as *mut u32,
            (&raw mut COST_FB) as *mut u32,
            (&raw mut COST_RTI) as *mut u32,
        );
        let mut qp_total = 0u64;
        let res = closed_loop::run(
            ctrl,
            &cfg,
            scenario,
            steps,
            &mut ins,
            cal.overhead,
            |k, c: &StepCost| {
                if k < MAX_STEPS {
                    // SAFETY: k < MAX_STEPS; the arrays are only used in this function.
                    unsafe {
                        cr.add(k).write(c.reference);
                        cp.add(k).write(c.prepare);
                        cf.add(k).write(c.feedback);
                        ct.add(k).write(c.rti);
                    }
                }
                qp_total += c.qp_iters as u64;
            },
        );
        // SAFETY: the loop above has finished; `steps <= MAX_STEPS`.
        let (vr, vp, vf, vt) = unsafe {
            (
                core::slice::from_raw_parts_mut(cr, steps),
                core::slice::from_raw_parts_mut(cp, steps),
                core::slice::from_raw_parts_mut(cf, steps),
                core::slice::from_raw_parts_mut(ct, steps),
            )
        };
        let first_rti = vt.first().copied().unwrap_or(0);
        Line::new()
            .s("@ ")
            .s(scn)
            .s("_instr_rti_first ")
            .u(first_rti as u64)
            .end();
        phase(scn, "reference", vr);
        phase(scn, "prepare", vp);
        phase(scn, "feedback", vf);
        phase(scn, "rti", vt);
        let key = |k: &str| Line::new().s("@ ").s(scn).s("_").s(k).s(" ");
        key("stack_step_bytes").u(ins.stack_max as u64).end();
        key("stack_init_bytes").u(init_stack as u64).end();
        key("failures").u(res.failures as u64).end();
        key("qp_iters_max").u(res.qp_iters_max as u64).end();
        key("qp_iters_total").u(qp_total).end();
        let fkey = |k: &str, v: f32| {
            Line::new()
                .s("@ ")
                .s(scn)
                .s("_")
                .s(k)
                .s(" ")
                .x(v.to_bits())
                .end()
        };
        fkey("rmse_m", res.rmse_m);
        fkey("settled_rmse_m", res.settled_rmse_m);
        fkey("max_err_m", res.max_err_m);
        fkey("final_err_m", res.final_err_m);

        match scenario {
            Scenario::Hover => {
                checks.check(res.failures == 0, "hover: every RTI step succeeded");
                checks.check(
                    res.settled_rmse_m < 1e-3,
                    "hover: settled (t >= 5 s) RMS error below 1 mm",
                );
            }
            Scenario::Helix => {
                checks.check(res.failures == 0, "helix: every RTI step succeeded");
                checks.check(
                    res.rmse_m < 0.02 && res.settled_rmse_m < 1e-3,
                    "helix: RMSE below 2 cm, settled below 1 mm",
                );
            }
        }
        checks.check(
            ins.stack_max + 64 < probe::STACK_WINDOW,
            "stack use measured inside the painted window",
        );
    }
    breakdown::run(&cfg, buf, len);
    kf("dt_s", cfg.dt_s());
    kv("stack_total_bytes", whole.measure_all() as u64);
    checks.finish()
}

/// The controller alone, for its flash and RAM: builds it in its static slot and runs one RTI
/// step on the firmware's reference path (a setpoint extrapolated over the horizon), with inputs
/// the compiler cannot see through, then exits (status 0 if the step succeeded). Nothing else is
/// linked but the startup code and two semihosting calls.
///
/// # Safety
/// As [`program`].
pub unsafe fn size_probe(n: usize, buf: *mut f32, len: usize) -> ! {
    use core::hint::black_box;
    use nanompc_onboard::reference::Extrapolated;
    let cfg = black_box(OnboardConfig::reference(n));
    // SAFETY: as in `program`.
    let slot = unsafe { &mut *(&raw mut NMPC_CTRL) };
    let slice: &'static mut [f32] = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    if !build_into(slot, &cfg, slice) {
        semihosting::exit(false);
    }
    // SAFETY: initialised by build_into.
    let ctrl = unsafe { slot.assume_init_mut() };
    let x0: [f32; 10] = black_box([0.0, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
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
    let ok = ctrl.prepare().is_ok() && ctrl.feedback(&x0).is_ok();
    black_box(ctrl.command());
    semihosting::exit(ok)
}
