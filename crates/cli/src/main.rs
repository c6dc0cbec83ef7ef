//! `nanompc`: closed-loop NMPC simulation, plots, the paper's experiments and benchmarks for nano
//! quadrotors. The logic is in the library (`nanompc::execute`).

use clap::Parser;
use nanompc::{Cli, Ctx, execute};
use std::io::IsTerminal;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A progress bar only where a person watches: stdout and stderr both terminals.
    let interactive = std::io::stdout().is_terminal() && std::io::stderr().is_terminal();
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    let mut ctx = Ctx {
        out: &mut lock,
        interactive,
    };
    match execute(&cli, &mut ctx) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nanompc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
