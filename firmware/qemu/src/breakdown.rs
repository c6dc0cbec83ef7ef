//! Where the RTI step's instructions go: the engine's public building blocks counted one by one
//! on the same target, with the same sizes (after the closed-loop runs, in the controller's
//! buffer, which is no longer used).
//!
//! `prepare` = N x (one interval's integration with sensitivities) + condensing + Cholesky
//! (+ gap and finiteness checks); `feedback` = gradient sweeps + one pair of triangular solves +
//! expansion (+ interior-point iterations when a bound is active).

use crate::out::kv;
use crate::probe;
use core::hint::black_box;
use nanompc_ocp::qp::dense::condense_hessian;
use nanompc_ocp::linalg::{cholesky_packed, cholesky_solve_packed, packed_len};
use nanompc_ocp::qp::KktSystem;
use nanompc_ocp::qp::riccati::{RiccatiKkt, RiccatiWork, riccati_len};
use nanompc_ocp::{Dual, Erk, Integrator, Model};
use nanompc_onboard::OnboardConfig;
use nanompc_quad::{NU, NX, RateErk, RateModel, RateParams};

#[inline(always)]
fn count() -> u32 {
    use nanompc_onboard::Probe;
    probe::Instruments::default().count()
}

/// Counts the pieces for `cfg`'s horizon and prints `@ bd_* value` lines. `buf`/`len` is the
/// controller's (now unused) static buffer.
pub fn run(cfg: &OnboardConfig, buf: *mut f32, len: usize) {
    let n = cfg.horizon;
    let nv = n * NU;
    let need = n * NX * (NX + NU) + nv + riccati_len(NX, NU, n);
    if len < need {
        return;
    }
    // The condensed path's pieces are measured when the buffer has room for H and its factor.
    let dense = len >= need + 2 * packed_len(nv);
    let overhead = probe::calibrate().overhead;
    let span = |a: u32, b: u32| b.wrapping_sub(a).saturating_sub(overhead);
    // SAFETY: the buffer is the program's static and nothing else uses it any more.
    let all = unsafe { core::slice::from_raw_parts_mut(buf, len) };
    let (ab, rest) = all.split_at_mut(n * NX * (NX + NU));
    let (z, rest) = rest.split_at_mut(nv);
    let (ric, rest) = rest.split_at_mut(riccati_len(NX, NU, n));
    let (h, rest) = rest.split_at_mut(if dense { packed_len(nv) } else { 0 });
    let l = &mut rest[..if dense { packed_len(nv) } else { 0 }];
    let (a_flat, b_flat) = ab.split_at_mut(n * NX * NX);
    let a: &mut [[[f32; NX]; NX]] = a_flat.as_chunks_mut::<NX>().0.as_chunks_mut::<NX>().0;
    let b: &mut [[[f32; NU]; NX]] = b_flat.as_chunks_mut::<NU>().0.as_chunks_mut::<NX>().0;

    let p = RateParams {
        mass_kg: cfg.mass_kg,
        gravity_m_s2: cfg.gravity_m_s2,
    };
    // A state and input in the middle of the helix: tilted, moving, every Jacobian entry alive.
    let x: [f32; NX] = black_box([0.9, 0.4, 1.2, 0.98, 0.08, -0.12, 0.13, -0.4, 0.95, 0.1]);
    let u: [f32; NU] = black_box([0.29, 0.3, -0.2, 0.1]);

    // One evaluation of the dynamics, plain and in dual numbers (10 + 4 directions).
    let mut dx = [0.0f32; NX];
    let c0 = count();
    RateModel.dynamics(&x, &u, &p, &mut dx);
    let c1 = count();
    black_box(&dx);
    kv("bd_instr_dynamics_f32", span(c0, c1) as u64);
    let xd: [Dual<f32, NX, NU>; NX] = core::array::from_fn(|i| Dual::var_a(x[i], i));
    let ud: [Dual<f32, NX, NU>; NU] = core::array::from_fn(|j| Dual::var_b(u[j], j));
    let mut fd = [Dual::constant(0.0f32); NX];
    let (xd, ud) = (black_box(xd), black_box(ud));
    let c0 = count();
    RateModel.dynamics(&xd, &ud, &p, &mut fd);
    let c1 = count();
    black_box(&fd);
    kv("bd_instr_dynamics_dual", span(c0, c1) as u64);

    // One shooting interval (RK4, rk_steps steps): plain, and with sensitivities; then all N.
    let rk: Erk<f32, 4> = black_box(Erk::rk4(cfg.rk_steps));
    let dt = black_box(cfg.dt_s());
    let c0 = count();
    let xn = rk.simulate(&RateModel, &p, &x, &u, dt);
    let c1 = count();
    black_box(&xn);
    kv("bd_instr_interval_f32", span(c0, c1) as u64);
    let c0 = count();
    let xn = rk.simulate_sens(&RateModel, &p, &x, &u, dt, &mut a[0], &mut b[0]);
    let c1 = count();
    black_box(&xn);
    kv("bd_instr_interval_sens", span(c0, c1) as u64);
    // The same interval with the rate model's structure-exploiting sensitivities (what the
    // controller uses), then all N intervals with it.
    let rs: RateErk<f32> = black_box(
        RateErk::with_stages(4, cfg.rk_steps).unwrap_or_else(|| crate::semihosting::exit(false)),
    );
    let c0 = count();
    let xn = rs.simulate_sens(&RateModel, &p, &x, &u, dt, &mut a[0], &mut b[0]);
    let c1 = count();
    black_box(&xn);
    kv("bd_instr_interval_sens_structured", span(c0, c1) as u64);
    let c0 = count();
    for k in 0..n {
        let xn = rs.simulate_sens(&RateModel, &p, &x, &u, dt, &mut a[k], &mut b[k]);
        black_box(&xn);
    }
    let c1 = count();
    kv("bd_instr_integration_all", span(c0, c1) as u64);

    // Condensing of the Hessian (the stage weights scaled by dt, as the solver does).
    let mut q = [[0.0f32; NX]; NX];
    let mut q_n = [[0.0f32; NX]; NX];
    let mut r = [[0.0f32; NU]; NU];
    let s = [[0.0f32; NX]; NU];
    for i in 0..NX {
        q[i][i] = cfg.w_stage[i] * dt;
        q_n[i][i] = cfg.w_terminal[i];
    }
    for i in 0..NU {
        r[i][i] = cfg.w_stage[NX + i] * dt;
    }
    let (q, q_n, r, s) = (black_box(q), black_box(q_n), black_box(r), black_box(s));
    if dense {
        dense_pieces(n, a, b, (&q, &s, &r, &q_n), h, l, z, overhead);
    }
    riccati_pieces(n, a, b, (&q, &s, &r, &q_n), ric, z, overhead);
}

type Weights<'a> = (
    &'a [[f32; NX]; NX],
    &'a [[f32; NX]; NU],
    &'a [[f32; NU]; NU],
    &'a [[f32; NX]; NX],
);

/// Condensing, dense Cholesky and its solves (QpMethod::Condensed).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn dense_pieces(
    n: usize,
    a: &[[[f32; NX]; NX]],
    b: &[[[f32; NU]; NX]],
    (q, s, r, q_n): Weights<'_>,
    h: &mut [f32],
    l: &mut [f32],
    z: &mut [f32],
    overhead: u32,
) {
    let nv = n * NU;
    let span = |a: u32, b: u32| b.wrapping_sub(a).saturating_sub(overhead);
    let c0 = count();
    condense_hessian::<f32, NX, NU>(n, a, b, q, s, r, q_n, h);
    let c1 = count();
    kv("bd_instr_condense", span(c0, c1) as u64);

    // Cholesky of the condensed Hessian and one pair of triangular solves.
    let c0 = count();
    let ok = cholesky_packed(nv, h, &[], l);
    let c1 = count();
    kv("bd_instr_cholesky", span(c0, c1) as u64);
    kv("bd_cholesky_ok", ok as u64);
    for (i, v) in z.iter_mut().enumerate() {
        *v = black_box(i as f32 * 1e-3);
    }
    let c0 = count();
    cholesky_solve_packed(nv, l, z);
    let c1 = count();
    black_box(&z);
    kv("bd_instr_chol_solve", span(c0, c1) as u64);
}

/// The Riccati recursion on the same A, B (what QpMethod::Auto uses from N = 8 on).
#[inline(never)]
fn riccati_pieces(
    n: usize,
    a: &[[[f32; NX]; NX]],
    b: &[[[f32; NU]; NX]],
    (q, s, r, q_n): Weights<'_>,
    l: &mut [f32],
    z: &mut [f32],
    overhead: u32,
) {
    let span = |a: u32, b: u32| b.wrapping_sub(a).saturating_sub(overhead);
    let (y_flat, rest) = l.split_at_mut(n * NU * NX);
    let (l_flat, rest) = rest.split_at_mut(n * NU * NU);
    let (v_flat, rest) = rest.split_at_mut(n * NU);
    let dx_flat = &mut rest[..(n + 1) * NX];
    let work = RiccatiWork {
        y: y_flat.as_chunks_mut::<NX>().0.as_chunks_mut::<NU>().0,
        l: l_flat.as_chunks_mut::<NU>().0.as_chunks_mut::<NU>().0,
        v: v_flat.as_chunks_mut::<NU>().0,
        dx: dx_flat.as_chunks_mut::<NX>().0,
    };
    let mut sys = RiccatiKkt::<f32, NX, NU>::new(a, b, q, s, r, q_n, work);
    let c0 = count();
    let ok = sys.factor(&[]);
    let c1 = count();
    kv("bd_instr_riccati_factor", span(c0, c1) as u64);
    kv("bd_riccati_ok", ok as u64);
    let c0 = count();
    sys.solve(z);
    let c1 = count();
    black_box(&z);
    kv("bd_instr_riccati_solve", span(c0, c1) as u64);
}
