//! The reference problem's closed loop in `f32`, instrumented for the emulator.
//!
//! [`run`] flies a [`Scenario`] with an [`OnboardNmpc`] against the [`RatePlantF32`], one RTI step
//! per control period (BENCHMARK.md: period = dt, the iterate kept unshifted), and hands every
//! step's cost to a callback. Costs come from a [`Probe`] the target supplies: on the emulated
//! STM32F405 the TIM2 counter under `-icount shift=0`, on the emulated RV32 `minstret`, on the host
//! nothing (zeros).

use crate::config::OnboardConfig;
use crate::controller::OnboardNmpc;
use crate::plant::RatePlantF32;
use crate::reference::{Helix, Hover, Reference, StageRef};
use nanompc_ocp::PathConstraints;
use nanompc_quad::{NU, NX};

/// A target's instruments.
pub trait Probe {
    /// A free-running 32-bit instruction counter (differences are taken with wrapping arithmetic).
    fn count(&mut self) -> u32;
    /// Called right before the controller's share of a step (references, prepare, feedback):
    /// a target may paint the stack below its caller here. Implementations should be
    /// `#[inline(always)]` so that "the caller" is [`run`]'s frame.
    #[inline(always)]
    fn stack_begin(&mut self) {}
    /// Called right after it: a target may measure the painted stack here.
    #[inline(always)]
    fn stack_end(&mut self) {}
}

/// A probe that measures nothing (the host).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProbe;

impl Probe for NoProbe {
    fn count(&mut self) -> u32 {
        0
    }
}

/// The reference problem's two scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// From rest on the ground at the origin to (0, 0, 1) m.
    Hover,
    /// The reference helix, starting at rest at (1, 0, 1) m.
    Helix,
}

impl Scenario {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Hover => "hover",
            Scenario::Helix => "helix",
        }
    }

    /// The initial state.
    pub fn initial_state(self) -> [f32; NX] {
        let p = match self {
            Scenario::Hover => [0.0, 0.0, 0.0],
            Scenario::Helix => [1.0, 0.0, 1.0],
        };
        [p[0], p[1], p[2], 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    }

    /// Errors from this time on count as settled (BENCHMARK.md: t >= 5 s).
    pub const SETTLED_FROM_S: f32 = 5.0;
}

impl Reference for Scenario {
    fn sample(&self, t_s: f32) -> StageRef {
        match self {
            Scenario::Hover => Hover::REFERENCE.sample(t_s),
            Scenario::Helix => Helix::REFERENCE.sample(t_s),
        }
    }
}

/// What one control step cost (instructions, with the counter's read overhead subtracted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepCost {
    /// Writing the `N + 1` stage references.
    pub reference: u32,
    /// RTI preparation.
    pub prepare: u32,
    /// RTI feedback.
    pub feedback: u32,
    /// The whole RTI step, prepare and feedback, measured as one span.
    pub rti: u32,
    /// Interior-point iterations (0: the unconstrained step was inside the bounds).
    pub qp_iters: u32,
    /// Whether the step succeeded (otherwise the safe hover input was applied).
    pub ok: bool,
}

/// Tracking metrics of a run (3-D position error at the control instants, as on the host).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopResult {
    /// Control steps.
    pub steps: u32,
    /// RMS position error over the whole run in m.
    pub rmse_m: f32,
    /// RMS position error for `t >= 5 s` in m.
    pub settled_rmse_m: f32,
    /// Largest position error in m.
    pub max_err_m: f32,
    /// Position error at the last control instant in m.
    pub final_err_m: f32,
    /// Steps that ended in a solver error.
    pub failures: u32,
    /// Largest QP iteration count of a step.
    pub qp_iters_max: u32,
}

/// Flies `scenario` for `steps` control periods with `ctrl` (freshly built, not yet
/// initialised) against the reference plant of `cfg`'s vehicle. `overhead` is the probe's cost of
/// one `count()`, subtracted from every span.
pub fn run<B, C, P, F>(
    ctrl: &mut OnboardNmpc<B, C>,
    cfg: &OnboardConfig,
    scenario: Scenario,
    steps: usize,
    probe: &mut P,
    overhead: u32,
    mut on_step: F,
) -> LoopResult
where
    B: AsMut<[f32]> + AsRef<[f32]>,
    C: PathConstraints<f32, NX, NU>,
    P: Probe,
    F: FnMut(usize, &StepCost),
{
    let period = ctrl.dt_s();
    let mut plant = RatePlantF32::new(scenario.initial_state(), cfg.mass_kg, cfg.gravity_m_s2, 10);
    let mut res = LoopResult::default();
    let (mut sum, mut n_sum, mut sum_settled, mut n_settled) = (0.0f32, 0u32, 0.0f32, 0u32);
    for k in 0..steps {
        let t = k as f32 * period;
        let x = plant.state();
        if !ctrl.is_initialized() {
            ctrl.initialize(&x);
        }
        probe.stack_begin();
        let cost = controller_step(ctrl, t, &scenario, &x, probe, overhead);
        probe.stack_end();
        on_step(k, &cost);
        if !cost.ok {
            res.failures += 1;
        }
        res.qp_iters_max = res.qp_iters_max.max(cost.qp_iters);

        let r = scenario.sample(t);
        let mut e2 = 0.0f32;
        for i in 0..3 {
            let d = x[i] - r.pos[i];
            e2 += d * d;
        }
        let e = nanompc_ocp::Scalar::sqrt(e2);
        sum += e2;
        n_sum += 1;
        if t >= Scenario::SETTLED_FROM_S - 1e-4 {
            sum_settled += e2;
            n_settled += 1;
        }
        res.max_err_m = res.max_err_m.max(e);
        res.final_err_m = e;

        plant.advance(&ctrl.command(), period);
    }
    res.steps = n_sum;
    let rms = |s: f32, n: u32| {
        if n == 0 {
            f32::NAN
        } else {
            nanompc_ocp::Scalar::sqrt(s / n as f32)
        }
    };
    res.rmse_m = rms(sum, n_sum);
    res.settled_rmse_m = rms(sum_settled, n_settled);
    res
}

/// The controller's share of one control step: references, prepare, feedback, each counted.
/// Never inlined, so that its stack (and everything it calls) lies below the caller's frame,
/// where [`Probe::stack_begin`] painted.
#[inline(never)]
pub fn controller_step<B, C, P, R>(
    ctrl: &mut OnboardNmpc<B, C>,
    t: f32,
    reference: &R,
    x: &[f32; NX],
    probe: &mut P,
    overhead: u32,
) -> StepCost
where
    B: AsMut<[f32]> + AsRef<[f32]>,
    C: PathConstraints<f32, NX, NU>,
    P: Probe,
    R: Reference,
{
    let c0 = probe.count();
    ctrl.set_references(t, reference);
    let c1 = probe.count();
    let prep = ctrl.prepare();
    let c2 = probe.count();
    let fb = match prep {
        Ok(()) => ctrl.feedback(x).map(|i| i.qp_iterations as u32),
        Err(e) => Err(e),
    };
    let c3 = probe.count();
    let span = |a: u32, b: u32| b.wrapping_sub(a).saturating_sub(overhead);
    StepCost {
        reference: span(c0, c1),
        prepare: span(c1, c2),
        feedback: span(c2, c3),
        // c1..c3 holds one extra count() (c2) inside the span.
        rti: c3.wrapping_sub(c1).saturating_sub(2 * overhead),
        qp_iters: *fb.as_ref().unwrap_or(&0),
        ok: fb.is_ok(),
    }
}

/// Median of `v` (sorted in place); the mean of the two middle values for an even count, 0 for
/// an empty slice.
pub fn median_u32(v: &mut [u32]) -> u32 {
    if v.is_empty() {
        return 0;
    }
    v.sort_unstable();
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        ((v[n / 2 - 1] as u64 + v[n / 2] as u64) / 2) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    extern crate std;
    use std::vec;
    use std::vec::Vec;

    fn fly(scenario: Scenario, n: usize, steps: usize) -> LoopResult {
        let cfg = OnboardConfig::reference(n);
        let buf = vec![0.0f32; OnboardNmpc::<Vec<f32>>::buffer_len(n)];
        let mut ctrl = OnboardNmpc::<Vec<f32>>::new(&cfg, buf).unwrap();
        run(&mut ctrl, &cfg, scenario, steps, &mut NoProbe, 0, |_, _| {})
    }

    #[test]
    fn helix_f32_tracks_like_the_f64_host() {
        // Host f64 reference (`nanompc sim helix`): RMSE 0.014264 m over 20 s. The xtask compares
        // against the live f64 value; this test only guards the f32 loop on the host.
        let r = fly(Scenario::Helix, 10, 200);
        assert_eq!(r.failures, 0);
        assert!((r.rmse_m - 0.014264).abs() < 2e-4, "{r:?}");
        assert!(r.settled_rmse_m < 1e-3, "{r:?}");
    }

    #[test]
    fn hover_f32_settles() {
        let r = fly(Scenario::Hover, 10, 200);
        assert_eq!(r.failures, 0);
        assert!(r.settled_rmse_m < 1e-3, "{r:?}");
        assert!(r.final_err_m < 1e-3, "{r:?}");
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median_u32(&mut [3, 1, 2]), 2);
        assert_eq!(median_u32(&mut [4, 1, 3, 2]), 2);
        assert_eq!(median_u32(&mut []), 0);
    }
}
