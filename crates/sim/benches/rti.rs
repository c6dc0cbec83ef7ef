//! Per-phase benchmarks of one RTI step on the reference problem (BENCHMARK.md).
//!
//! `cargo bench -p nanompc-sim --bench rti`

use criterion::{Criterion, criterion_group, criterion_main};
use nanompc_ocp::QpMethod;
use nanompc_ocp::linalg::{cholesky_packed, packed_len};
use nanompc_ocp::qp::KktSystem;
use nanompc_ocp::qp::dense::condense_hessian;
use nanompc_ocp::qp::riccati::{RiccatiKkt, RiccatiWork};
use nanompc_ocp::{Erk, Integrator};
use nanompc_quad::{NU, NX, RateModel, RateParams, Vehicle};
use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
use nanompc_sim::{Controller, Plant, RatePlant, Scenario};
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
        let work = RiccatiWork {
            y: &mut ys,
            l: &mut ls,
            v: &mut vs,
            dx: &mut dxs,
        };
        let mut kkt = RiccatiKkt::new(&a, &b, &q, &s, &r, &q, work).with_gradient(&g);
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
    // The f32 solver (what the microcontroller runs), same closed loop, f64 plant.
    for method in [QpMethod::Condensed, QpMethod::Riccati] {
        c.bench_function(
            &format!("rti_closed_loop_helix_n10_f32_{}", method.name()),
            |bn| {
                use nanompc_quad::mpc::{self, MpcSettings, MpcVehicle};
                let v = Vehicle::REFERENCE;
                let mut settings = MpcSettings::<f32>::reference(10);
                settings.qp_method = method;
                let mut s = mpc::builder(&MpcVehicle::<f32>::of(&v), &settings)
                    .and_then(|b| b.build_owned())
                    .unwrap();
                let scenario = Scenario::helix();
                let mut plant = RatePlant::new(&v, scenario.initial, 10);
                let hover = (v.hover_thrust_n()) as f32;
                s.initialize(
                    &plant.state().rate_state().map(|x| x as f32),
                    &[hover, 0.0, 0.0, 0.0],
                );
                let mut k = 0usize;
                bn.iter(|| {
                    if k == 200 {
                        plant = RatePlant::new(&v, scenario.initial, 10);
                        s.initialize(
                            &plant.state().rate_state().map(|x| x as f32),
                            &[hover, 0.0, 0.0, 0.0],
                        );
                        k = 0;
                    }
                    let t = k as f64 * 0.1;
                    let xr = |t: f64| {
                        let p = scenario.reference.sample(t);
                        [
                            p.pos[0], p.pos[1], p.pos[2], 1.0, 0.0, 0.0, 0.0, p.vel[0], p.vel[1],
                            p.vel[2],
                        ]
                        .map(|x| x as f32)
                    };
                    for j in 0..10 {
                        let _ =
                            s.set_reference(j, &xr(t + j as f64 * 0.1), &[hover, 0.0, 0.0, 0.0]);
                    }
                    s.set_terminal_reference(&xr(t + 1.0));
                    let x = plant.state().rate_state().map(|x| x as f32);
                    let _ = s.prepare().and_then(|_| s.feedback(black_box(&x)));
                    let u = s.command();
                    plant.advance(
                        &nanompc_sim::Command {
                            thrust_n: u[0] as f64,
                            rates_rad_s: [u[1] as f64, u[2] as f64, u[3] as f64],
                        },
                        0.1,
                    );
                    k += 1;
                })
            },
        );
    }
    // One closed-loop RTI step of the reference helix (controller + plant period), per horizon
    // and QP method; the loop restarts every 20 s of simulated time so every sample is a typical
    // step of the benchmark.
    for n in [10usize, 20, 50, 100] {
        for method in [QpMethod::Condensed, QpMethod::Riccati] {
            if n >= 50 && method == QpMethod::Condensed {
                continue;
            }
            let mut cfg = NmpcConfig::reference(n);
            cfg.qp_method = method;
            c.bench_function(
                &format!("rti_closed_loop_helix_n{n}_{}", method.name()),
                |bn| {
                    let scenario = Scenario::helix();
                    let mut ctl = NmpcController::new(cfg.clone()).unwrap();
                    let mut plant = RatePlant::new(&cfg.vehicle, scenario.initial, 10);
                    let mut k = 0usize;
                    let steps = (20.0 / cfg.dt()).round() as usize;
                    bn.iter(|| {
                        if k == steps {
                            ctl = NmpcController::new(cfg.clone()).unwrap();
                            plant = RatePlant::new(&cfg.vehicle, scenario.initial, 10);
                            k = 0;
                        }
                        let st = plant.state();
                        let (cmd, stats) = ctl.step(
                            k as f64 * cfg.dt(),
                            black_box(&st),
                            scenario.reference.as_ref(),
                        );
                        plant.advance(&cmd, cfg.dt());
                        k += 1;
                        stats
                    })
                },
            );
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
