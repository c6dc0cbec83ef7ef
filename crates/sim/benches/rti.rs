//! Per-phase benchmarks of one RTI step on the reference problem (BENCHMARK.md).
//!
//! `cargo bench -p nanompc-sim --bench rti`

use criterion::{Criterion, criterion_group, criterion_main};
use nanompc_ocp::condensing::condense_hessian;
use nanompc_ocp::linalg::{cholesky_packed, packed_len};
use nanompc_ocp::qp::KktSystem;
use nanompc_ocp::riccati::RiccatiKkt;
use nanompc_ocp::{Erk, Integrator};
use nanompc_quad::{NU, NX, RateModel, RateParams, Vehicle};
use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
use nanompc_sim::{Controller, State};
use nanompc_traj::Helix;
use std::hint::black_box;

type AMat = [[f64; NX]; NX];
type BMat = [[f64; NU]; NX];

fn linearisation(n: usize) -> (Vec<AMat>, Vec<BMat>) {
    let p = RateParams::<f64>::of(&Vehicle::REFERENCE);
    let rk = Erk::<f64, 4>::rk4(3);
    let x = [0.9, 0.1, 1.0, 0.99, 0.05, -0.08, 0.03, 0.2, 0.5, 0.1];
    let u = [0.28, 0.3, -0.2, 0.1];
    let mut a = vec![[[0.0; NX]; NX]; n];
    let mut b = vec![[[0.0; NU]; NX]; n];
    for k in 0..n {
        rk.simulate_sens(&RateModel, &p, &x, &u, 1.0 / n as f64, &mut a[k], &mut b[k]);
    }
    (a, b)
}

fn bench(c: &mut Criterion) {
    let p = RateParams::<f64>::of(&Vehicle::REFERENCE);
    let rk = Erk::<f64, 4>::rk4(3);
    let x = [0.9, 0.1, 1.0, 0.99, 0.05, -0.08, 0.03, 0.2, 0.5, 0.1];
    let u = [0.28, 0.3, -0.2, 0.1];
    c.bench_function("integrate_sens_interval_f64", |bn| {
        let (mut a, mut b) = ([[0.0; NX]; NX], [[0.0; NU]; NX]);
        bn.iter(|| {
            rk.simulate_sens(
                &RateModel,
                &p,
                black_box(&x),
                black_box(&u),
                0.1,
                &mut a,
                &mut b,
            )
        })
    });
    let fast = nanompc_quad::RateErk::<f64>::with_stages(4, 3).unwrap();
    c.bench_function("integrate_sens_interval_structured_f64", |bn| {
        let (mut a, mut b) = ([[0.0; NX]; NX], [[0.0; NU]; NX]);
        bn.iter(|| {
            fast.simulate_sens(
                &RateModel,
                &p,
                black_box(&x),
                black_box(&u),
                0.1,
                &mut a,
                &mut b,
            )
        })
    });
    let pf = RateParams::<f32>::of(&Vehicle::REFERENCE);
    let rkf = Erk::<f32, 4>::rk4(3);
    let xf = x.map(|v| v as f32);
    let uf = u.map(|v| v as f32);
    c.bench_function("integrate_sens_interval_f32", |bn| {
        let (mut a, mut b) = ([[0.0f32; NX]; NX], [[0.0f32; NU]; NX]);
        bn.iter(|| {
            rkf.simulate_sens(
                &RateModel,
                &pf,
                black_box(&xf),
                black_box(&uf),
                0.1,
                &mut a,
                &mut b,
            )
        })
    });
    for n in [10usize, 20, 50] {
        let (a, b) = linearisation(n);
        let q = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 10.0 } else { 0.0 }));
        let s = [[0.0; NX]; NU];
        let r = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
        let mut h = vec![0.0; packed_len(n * NU)];
        c.bench_function(&format!("condense_hessian_n{n}"), |bn| {
            bn.iter(|| {
                condense_hessian::<f64, NX, NU>(n, &a, &b, &q, &s, &r, &q, black_box(&mut h))
            })
        });
        let mut l = vec![0.0; h.len()];
        c.bench_function(&format!("cholesky_n{n}"), |bn| {
            bn.iter(|| cholesky_packed(n * NU, black_box(&h), &[], &mut l))
        });
        let mut ys = vec![[[0.0; NX]; NU]; n];
        let mut ls = vec![[[0.0; NU]; NU]; n];
        let mut vs = vec![[0.0; NU]; n];
        let mut dxs = vec![[0.0; NX]; n + 1];
        let g = vec![0.1; n * NU];
        let mut kkt = RiccatiKkt {
            a: &a,
            b: &b,
            q: &q,
            s: &s,
            r: &r,
            q_n: &q,
            g: &g,
            y: &mut ys,
            l: &mut ls,
            v: &mut vs,
            dx: &mut dxs,
        };
        c.bench_function(&format!("riccati_factor_n{n}"), |bn| {
            bn.iter(|| kkt.factor(black_box(&[])))
        });
        let x0 = vec![0.3; n * NU];
        let mut x = x0.clone();
        c.bench_function(&format!("riccati_solve_n{n}"), |bn| {
            bn.iter(|| {
                x.copy_from_slice(&x0);
                kkt.solve(black_box(&mut x))
            })
        });
    }
    for n in [10usize, 20, 50] {
        c.bench_function(&format!("rti_step_helix_n{n}"), |bn| {
            let mut ctl = NmpcController::new(NmpcConfig::reference(n)).unwrap();
            let st = State::at_rest([1.0, 0.0, 1.0]);
            let mut t = 0.0;
            bn.iter(|| {
                t += 0.001;
                ctl.step(t, black_box(&st), &Helix::REFERENCE)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
