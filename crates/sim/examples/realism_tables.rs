//! The tables of docs/realism.md: every controller on the realistic plant (seed 1), and the
//! settled RMSE of the variants. `cargo run --release -p nanompc-sim --example realism_tables`.

use nanompc_sim::baseline_pid::PidConfig;
use nanompc_sim::campaign::{self, ControllerKind, ControllerSet, GuardConfig};
use nanompc_sim::plant13::PlantConfig;

const SCENARIOS: [&str; 4] = ["hover", "helix", "helix-fast", "figure8-fast"];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let plant = PlantConfig::default();
    let v = plant.nominal_vehicle()?;
    println!(
        "| scenario | controller | RMSE | max | settled | crash | thrust effort (N rms) | rates (rad/s rms) | step median (us) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for name in SCENARIOS {
        let c = campaign::compare(&campaign::scenario(name)?, &plant, 1)?;
        for o in [&c.nmpc, &c.pid, &c.geometric] {
            let s = &o.summary;
            let m = &s.metrics;
            println!(
                "| {name} | {} | {:.4} | {:.4} | {:.4} | {} | {:.4} | {:.3} | {:.1} |",
                s.controller,
                m.rmse_pos_m,
                m.max_pos_err_m,
                m.rmse_pos_settled_m,
                if s.crashed { "yes" } else { "no" },
                s.effort_thrust_rms_n,
                s.effort_rates_rms_rad_s,
                m.solve_us.median
            );
        }
    }

    let base = ControllerSet::realistic(v);
    let mut drag = PlantConfig::default();
    drag.drag.enabled = true;
    let mut windy = drag.clone();
    windy.wind.enabled = true;
    windy.wind.mean_m_s = [1.1, 0.0, 0.0];
    windy.wind.gust_std_m_s = [0.3, 0.3, 0.3];
    let no_offset_free = ControllerSet {
        nmpc_guard: GuardConfig::for_vehicle(v, campaign::NOMINAL_LATENCY_S),
        ..base.clone()
    };
    let no_prediction = ControllerSet {
        nmpc_prediction: None,
        ..base.clone()
    };
    let geometric_predicted = ControllerSet {
        baseline_prediction: base.nmpc_prediction,
        ..base.clone()
    };
    let tracking = ControllerSet {
        pid: PidConfig::tracking(v, campaign::PERIOD_S),
        ..base.clone()
    };
    let tracking_predicted = ControllerSet {
        baseline_prediction: base.nmpc_prediction,
        ..tracking.clone()
    };
    let ideal = PlantConfig::ideal();
    let rows: [(&str, &ControllerSet, &PlantConfig, ControllerKind); 14] = [
        ("NMPC (default)", &base, &plant, ControllerKind::Nmpc),
        (
            "NMPC without latency compensation",
            &no_prediction,
            &plant,
            ControllerKind::Nmpc,
        ),
        (
            "NMPC without offset-free additions",
            &no_offset_free,
            &plant,
            ControllerKind::Nmpc,
        ),
        ("NMPC, drag", &base, &drag, ControllerKind::Nmpc),
        (
            "NMPC, drag, without offset-free additions",
            &no_offset_free,
            &drag,
            ControllerKind::Nmpc,
        ),
        (
            "NMPC, drag + wind 1.1 m/s + gusts 0.3",
            &base,
            &windy,
            ControllerKind::Nmpc,
        ),
        (
            "NMPC, ideal plant13, no latency compensation",
            &no_prediction,
            &ideal,
            ControllerKind::Nmpc,
        ),
        ("PID firmware", &base, &plant, ControllerKind::Pid),
        (
            "PID tracking (feed-forward, 5 m/s, 60 deg)",
            &tracking,
            &plant,
            ControllerKind::Pid,
        ),
        (
            "PID tracking + latency compensation",
            &tracking_predicted,
            &plant,
            ControllerKind::Pid,
        ),
        ("geometric", &base, &plant, ControllerKind::Geometric),
        (
            "geometric + latency compensation",
            &geometric_predicted,
            &plant,
            ControllerKind::Geometric,
        ),
        (
            "geometric, drag + wind",
            &base,
            &windy,
            ControllerKind::Geometric,
        ),
        (
            "PID tracking, drag + wind",
            &tracking,
            &windy,
            ControllerKind::Pid,
        ),
    ];
    println!();
    println!("| settled RMSE (m) | {} |", SCENARIOS.join(" | "));
    println!("|---|---|---|---|---|");
    for (label, set, p, kind) in rows {
        let mut cells = Vec::new();
        for name in SCENARIOS {
            let o = campaign::run_one_with(kind, set, &campaign::scenario(name)?, p, 1)?;
            let m = &o.summary.metrics;
            cells.push(if o.summary.crashed {
                "crash".to_string()
            } else {
                format!("{:.4}", m.rmse_pos_settled_m)
            });
        }
        println!("| {label} | {} |", cells.join(" | "));
    }
    Ok(())
}
