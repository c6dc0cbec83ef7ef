use nanompc_sim::metrics::Metrics;
use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
use nanompc_sim::{RatePlant, RunConfig, Scenario, run};

fn main() {
    for name in ["helix", "hover"] {
        for n in [10, 20, 50] {
            let sc = Scenario::by_name(name).unwrap();
            let cfg = NmpcConfig::reference(n);
            let mut c = NmpcController::new(cfg.clone()).unwrap();
            let mut p = RatePlant::new(&cfg.vehicle, sc.initial, 10);
            let r = run(&mut c, &mut p, &sc, &RunConfig { duration_s: None });
            let m = Metrics::of(&r);
            println!("{name} N={n}: {m:?}");
        }
    }
}
