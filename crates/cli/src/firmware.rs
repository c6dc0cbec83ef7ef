//! `nanompc firmware`: the user's crazyflie-firmware checkout compiled for the host
//! (nanompc-cfsil): check that it builds and loads, and record the golden traces that the
//! simulator's tests compare its firmware models with.

use crate::{CliError, Ctx, w};
use clap::{Args, Subcommand};
use nanompc_cfsil::{Firmware, FirmwareTree, traces};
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
