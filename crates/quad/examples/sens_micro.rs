use nanompc_ocp::{AnyErk, Integrator};
use nanompc_quad::{NU, NX, RateErk, RateModel, RateParams, Vehicle};
use std::hint::black_box;
fn main() {
    let p = RateParams::<f64>::of(&Vehicle::REFERENCE);
    let x = [0.9, 0.1, 1.0, 0.99, 0.05, -0.08, 0.03, 0.2, 0.5, 0.1];
    let u = [0.28, 0.3, -0.2, 0.1];
    let which = std::env::args().nth(1).unwrap_or_default();
    let (mut a, mut b) = ([[0.0; NX]; NX], [[0.0; NU]; NX]);
    let fast = RateErk::<f64>::with_stages(4, 3).unwrap();
    let generic = AnyErk::<f64>::with_stages(4, 3).unwrap();
    let t = std::time::Instant::now();
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    for _ in 0..reps {
        if which == "fast" {
            black_box(fast.simulate_sens(
                &RateModel,
                &p,
                black_box(&x),
                black_box(&u),
                0.1,
                &mut a,
                &mut b,
            ));
        } else {
            black_box(generic.simulate_sens(
                &RateModel,
                &p,
                black_box(&x),
                black_box(&u),
                0.1,
                &mut a,
                &mut b,
            ));
        }
        black_box(&a);
    }
    println!(
        "{which}: {:.3} us",
        t.elapsed().as_secs_f64() * 1e6 / reps as f64
    );
}
