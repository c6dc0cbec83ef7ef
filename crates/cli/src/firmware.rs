//! `nanompc firmware`: the user's crazyflie-firmware checkout compiled for the host
//! (nanompc-cfsil): check that it builds and loads, and record the golden traces that the
//! simulator's tests compare its firmware models with.

use crate::{CliError, Ctx, w};
use clap::{Args, Subcommand};
use nanompc_cfsil::flight::{self, Flyer};
use nanompc_cfsil::stabilizer::Positioning;
use nanompc_cfsil::{ControllerKind, Firmware, FirmwareTree, traces};
use nanompc_sim::plant13::PlantConfig;
use std::path::PathBuf;

/// `nanompc firmware`.
#[derive(Args, Debug)]
pub struct FirmwareArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: FirmwareAction,
}

/// The checkout, shared by the actions.
#[derive(Args, Debug, Clone, Default)]
pub struct CheckoutArg {
    /// A crazyflie-firmware checkout after `make cf2_defconfig` (default: $CRAZYFLIE_FIRMWARE).
    #[arg(long, value_name = "DIR")]
    pub cf_firmware: Option<PathBuf>,
}

/// `nanompc firmware ACTION`.
#[derive(Subcommand, Debug)]
pub enum FirmwareAction {
    /// Compile the checkout's controllers, filters and power distribution for the host, load
    /// them and print the commit and the platform's constants.
    Check(CheckoutArg),
    /// Fly a scenario on the firmware-in-the-loop plant (the realistic plant with the firmware's
    /// Kalman estimator, controllers and power distribution from the checkout, motion capture at
    /// 100 Hz): the host NMPC through the firmware's rate loop, and the firmware's own
    /// controllers; one table.
    Fly {
        /// The checkout.
        #[command(flatten)]
        checkout: CheckoutArg,
        /// Scenario name (see `nanompc scenarios`), flown from the ground.
        scenario: String,
        /// Who flies: all, nmpc (the host's), oot (the out-of-tree controller, f32, through its
        /// C ABI), pid, mellinger, brescianini or lee.
        #[arg(long, default_value = "all")]
        controller: String,
        /// Seed of the plant's random streams.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON object per flight instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Record the golden traces (the firmware's code on fixed inputs) into a folder; the
    /// project's copies are in crates/sim/tests/golden.
    Traces {
        /// The checkout.
        #[command(flatten)]
        checkout: CheckoutArg,
        /// Output folder.
        #[arg(long, value_name = "DIR", default_value = "golden-traces")]
        out: PathBuf,
    },
}

fn load(c: &CheckoutArg) -> Result<Firmware, CliError> {
    let tree = FirmwareTree::locate(c.cf_firmware.as_deref(), None)
        .map_err(|e| CliError::msg(e.to_string()))?;
    Firmware::load(&tree).map_err(|e| CliError::msg(e.to_string()))
}

/// Runs `nanompc firmware`.
pub fn cmd_firmware(a: &FirmwareArgs, ctx: &mut Ctx<'_>) -> Result<(), CliError> {
    match &a.action {
        FirmwareAction::Check(c) => {
            let fw = load(c)?;
            let k = fw.constants();
            w(
                ctx.out,
                &format!(
                    "crazyflie-firmware {} at {}\nhost library {}\n\
                     THRUST_MIN {:.6} N, THRUST_MAX {:.4} N per motor, THRUST2TORQUE {:.6} m, \
                     ARM_LENGTH {:.3} m, CF_MASS {:.3} kg\n\
                     loops: main {} Hz, attitude {} Hz, position {} Hz\n",
                    fw.tree().commit_label(),
                    fw.tree().dir.display(),
                    fw.path().display(),
                    k.thrust_min_n,
                    k.thrust_max_n,
                    k.thrust_to_torque_m,
                    k.arm_length_m,
                    k.mass_kg,
                    k.main_loop_hz,
                    k.attitude_hz,
                    k.position_hz
                ),
            )
        }
        FirmwareAction::Fly {
            checkout,
            scenario,
            controller,
            seed,
            json,
        } => fly(checkout, scenario, controller, *seed, *json, ctx),
        FirmwareAction::Traces { checkout, out } => {
            // The folder is checked before the firmware is compiled.
            std::fs::create_dir_all(out)
                .map_err(|e| CliError::msg(format!("{}: {e}", out.display())))?;
            let mut fw = load(checkout)?;
            let list = traces::record(&mut fw);
            let (asserts, at) = fw.assertions_failed();
            if asserts > 0 {
                return Err(CliError::msg(format!(
                    "the firmware's code failed {asserts} assertion(s) (last in {at}); no traces written"
                )));
            }
            let mut report = String::new();
            for t in &list {
                let p = out.join(t.name);
                std::fs::write(&p, &t.text)
                    .map_err(|e| CliError::msg(format!("{}: {e}", p.display())))?;
                report.push_str(&format!(
                    "wrote {} ({} rows)\n",
                    p.display(),
                    t.text.lines().filter(|l| !l.starts_with('#')).count() - 1
                ));
            }
            report.push_str(&format!(
                "from crazyflie-firmware {}\n",
                fw.tree().commit_label()
            ));
            w(ctx.out, &report)
        }
    }
}

fn fly(
    c: &CheckoutArg,
    scenario: &str,
    controller: &str,
    seed: u64,
    json: bool,
    ctx: &mut Ctx<'_>,
) -> Result<(), CliError> {
    let flyers: Vec<Flyer> = match controller {
        "all" => Flyer::ALL.to_vec(),
        "nmpc" => vec![Flyer::HostNmpc],
        "oot" => vec![Flyer::OutOfTree],
        other => match ControllerKind::ALL.iter().find(|k| k.name() == other) {
            Some(k) => vec![Flyer::Onboard(*k)],
            None => {
                return Err(CliError::msg(format!(
                    "--controller {other}: one of all, nmpc, oot, pid, mellinger, brescianini, lee"
                )));
            }
        },
    };
    nanompc_sim::campaign::scenario(scenario).map_err(|e| {
        CliError::msg(format!(
            "{e}; scenarios: {}",
            nanompc_sim::scenario::NAMES.join(", ")
        ))
    })?;
    let tree = FirmwareTree::locate(c.cf_firmware.as_deref(), None)
        .map_err(|e| CliError::msg(e.to_string()))?;
    let plant = PlantConfig::default();
    let mut text = String::new();
    if !json {
        text.push_str(&format!(
            "{scenario}: firmware-in-the-loop plant (crazyflie-firmware {}), motion capture \
             100 Hz, from the ground, seed {seed}\n{:<24} {:>9} {:>9} {:>10} {:>6} {:>7}\n",
            tree.commit_label(),
            "controller",
            "rmse_m",
            "max_m",
            "settled_m",
            "crash",
            "resets"
        ));
    }
    for f in flyers {
        let r = flight::fly(f, scenario, &plant, Positioning::default(), seed, &tree)
            .map_err(|e| CliError::msg(e.to_string()))?;
        let m = &r.summary.metrics;
        if json {
            let mut v =
                serde_json::to_value(&r.summary).map_err(|e| CliError::msg(e.to_string()))?;
            v["firmware_commit"] = serde_json::json!(tree.commit_label());
            v["kalman_resets"] = serde_json::json!(r.kalman_resets);
            v["firmware_asserts"] = serde_json::json!(r.firmware_asserts);
            text.push_str(&format!("{v}\n"));
        } else {
            text.push_str(&format!(
                "{:<24} {:>9.4} {:>9.4} {:>10.4} {:>6} {:>7}\n",
                f.name(),
                m.rmse_pos_m,
                m.max_pos_err_m,
                m.rmse_pos_settled_m,
                if r.crash.is_some() { "yes" } else { "no" },
                r.kalman_resets
            ));
        }
    }
    w(ctx.out, &text)
}
