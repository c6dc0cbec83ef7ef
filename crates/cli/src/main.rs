//! `nanompc`: closed-loop NMPC simulation, plots, the paper's experiments and benchmarks for nano
//! quadrotors. The logic is in the library (`nanompc::execute`).

use clap::Parser;
use nanompc::{Cli, Ctx, Status, execute, exit};
use std::io::IsTerminal;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A command line that cannot be parsed exits with clap's status 2 (`exit::USAGE`).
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
        Ok(Status::Crashed) => {
            eprintln!("nanompc: a vehicle crashed (exit status {})", exit::CRASHED);
            ExitCode::from(Status::Crashed.exit_code())
        }
        Ok(status) => ExitCode::from(status.exit_code()),
        Err(e) => {
            eprintln!("nanompc: error: {e}");
            ExitCode::from(exit::ERROR)
        }
    }
}
