//! One obstacle scenario on the realistic plant, with the NMPC's path constraints (`on`) or the
//! same reference without obstacles or rows (`off`), for counting instructions deterministically:
//!
//! ```sh
//! cargo build --release --example constraint_cost
//! valgrind --tool=callgrind ./target/release/examples/constraint_cost crossing on
//! ```
//!
//! then compare the inclusive instructions of `NmpcController::step` between `on` and `off`
//! (docs/obstacles.md).

use nanompc_sim::campaign::{ControllerKind, ControllerSet, run_one_with, scenario};
use nanompc_sim::plant13::PlantConfig;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(name), Some(mode)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: constraint_cost pillar|crossing|corridor on|off");
        std::process::exit(2);
    };
    let pc = PlantConfig::default();
    let Ok(vehicle) = pc.nominal_vehicle() else {
        eprintln!("the default plant has no valid vehicle");
        std::process::exit(1);
    };
    let mut set = ControllerSet::realistic(vehicle);
    let mut sc = match scenario(name) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    match mode.as_str() {
        "on" => {}
        "off" => {
            sc.world = None;
            set.nmpc.constraints = None;
        }
        _ => {
            eprintln!("mode: on or off");
            std::process::exit(2);
        }
    }
    match run_one_with(ControllerKind::Nmpc, &set, &sc, &pc, 1) {
        Ok(o) => {
            let shaped = o.result.rows.iter().filter(|r| r.stats.constrained).count();
            println!(
                "{name} {mode}: {} steps, {shaped} shaped by the constraints, QP steps max {}",
                o.result.rows.len(),
                o.summary.metrics.qp_iters_max
            );
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
