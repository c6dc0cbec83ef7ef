//! Renders every figure, the animation and a report from a simulation log.
//!
//! ```text
//! cargo run --release -p nanompc-plot --example render -- LOG.csv OUT_DIR \
//!     [--title NAME] [--thrust MIN,MAX] [--rate BOUND] [--view AZIMUTH,ELEVATION] \
//!     [--name LABEL] [--overlay LABEL=OTHER.csv]...
//! ```
//!
//! With `--overlay`, the other logs are drawn over the first (named by `--name`, default
//! `run 1`) in the position, velocity, attitude, inputs, error, solver-time and 3-D figures; the
//! animation shows the first log.
//!
//! ```text
//! ```

use nanompc_plot::{LogData, PlotOptions, write_all, write_all_runs, write_report};
use std::path::PathBuf;
use std::time::Instant;

/// Parses `A,B` as two numbers.
fn pair(flag: &str, value: &str) -> Result<(f64, f64), String> {
    let (a, b) = value
        .split_once(',')
        .ok_or_else(|| format!("{flag} {value}: expected two numbers A,B"))?;
    let p = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("{flag} {value}: '{s}' is not a number"))
    };
    Ok((p(a)?, p(b)?))
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: render LOG.csv OUT_DIR [--title NAME] [--thrust MIN,MAX] [--rate BOUND] \
                 [--view AZIMUTH,ELEVATION] [--name LABEL] [--overlay LABEL=OTHER.csv]...";
    let log_path = PathBuf::from(args.next().ok_or(usage)?);
    let out = PathBuf::from(args.next().ok_or(usage)?);
    let mut opts = PlotOptions::default();
    let mut name = String::from("run 1");
    let mut overlays: Vec<(String, PathBuf)> = Vec::new();
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .ok_or_else(|| format!("{flag}: missing value\n{usage}"))?;
        match flag.as_str() {
            "--title" => opts.title = value,
            "--thrust" => opts.thrust_bounds_n = Some(pair(&flag, &value)?),
            "--name" => name = value,
            "--overlay" => {
                let (label, path) = value
                    .rsplit_once('=')
                    .ok_or_else(|| format!("--overlay {value}: expected LABEL=PATH"))?;
                overlays.push((label.to_string(), PathBuf::from(path)));
            }
            "--view" => {
                (opts.view_azimuth_deg, opts.view_elevation_deg) = pair(&flag, &value)?;
            }
            "--rate" => {
                opts.rate_bound_rad_s = Some(
                    value
                        .parse()
                        .map_err(|_| format!("--rate {value}: not a number"))?,
                );
            }
            _ => return Err(format!("unknown option {flag}\n{usage}")),
        }
    }
    let t0 = Instant::now();
    let log = LogData::from_csv(&log_path).map_err(|e| e.to_string())?;
    let others: Vec<(String, LogData)> = overlays
        .iter()
        .map(|(l, p)| LogData::from_csv(p).map(|d| (l.clone(), d)))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let t_parse = t0.elapsed();
    let files = if others.is_empty() {
        write_all(&out, &log, &opts)
    } else {
        let mut runs: Vec<(&str, &LogData)> = vec![(name.as_str(), &log)];
        runs.extend(others.iter().map(|(l, d)| (l.as_str(), d)));
        write_all_runs(&out, &runs, &opts)
    }
    .map_err(|e| e.to_string())?;
    let t_plot = t0.elapsed() - t_parse;
    let summary = vec![
        ("log".to_string(), log_path.display().to_string()),
        ("rows".to_string(), log.len().to_string()),
    ];
    let title = if opts.title.is_empty() {
        "Flight report".to_string()
    } else {
        format!("Flight report \u{2014} {}", opts.title)
    };
    let report = write_report(&out, &title, &summary, &files).map_err(|e| e.to_string())?;
    for f in files.iter().chain(std::iter::once(&report)) {
        let size = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        println!("{:>9} B  {}", size, f.display());
    }
    println!(
        "{} rows: parsed in {:.1} ms, rendered {} files in {:.2} s",
        log.len(),
        t_parse.as_secs_f64() * 1e3,
        files.len(),
        t_plot.as_secs_f64()
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}
