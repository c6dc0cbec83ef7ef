//! The onboard controller's closed loop on the host (`f32`, bit-identical to the emulated
//! targets) for each interior-point budget per RTI step and each number of RK4 steps of the
//! Jacobians: RMSE of hover and helix, and the QP iterations of the worst step.
//!
//! ```sh
//! cargo run --release -p nanompc-onboard --example budget_sweep [N]
//! ```

use nanompc_onboard::closed_loop::{NoProbe, Scenario, run};
use nanompc_onboard::{OnboardConfig, OnboardNmpc};

fn main() {
    let n: usize = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 10,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("usage: budget_sweep [N], N a positive horizon");
            std::process::exit(2);
        }
    };
    println!(
        "N = {n}: sens_steps qp_max_iter | hover RMSE m, QP its max | helix RMSE m, QP its max"
    );
    for sens in [3, 2, 1] {
        for cap in [50, 4, 3, 2, 1] {
            let mut cfg = OnboardConfig::reference(n);
            cfg.rk_sens_steps = sens;
            cfg.qp_max_iter = cap;
            let mut line = format!("{sens:>10} {cap:>11} |");
            for s in [Scenario::Hover, Scenario::Helix] {
                let buf = vec![0.0f32; OnboardNmpc::<Vec<f32>>::buffer_len(n)];
                let mut c = match OnboardNmpc::<Vec<f32>>::new(&cfg, buf) {
                    Ok(c) => c,
                    Err(e) => {
                        eprintln!("N = {n}: {e}");
                        std::process::exit(1);
                    }
                };
                let r = run(&mut c, &cfg, s, 20 * n, &mut NoProbe, 0, |_, _| {});
                line += &format!(
                    " {:.6} {:>2} (failures {}) |",
                    r.rmse_m, r.qp_iters_max, r.failures
                );
            }
            println!("{line}");
        }
    }
}
