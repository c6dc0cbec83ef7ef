//! Project automation. `cargo xtask onboard [--json]` (alias in .cargo/config.toml):
//!
//! 1. builds the emulator programs of firmware/qemu for `thumbv7em-none-eabihf`,
//!    `riscv32imc-unknown-none-elf` (soft-float) and `riscv32imafc-unknown-none-elf` (hardware
//!    `f32`) (release: opt-level 3, fat LTO, panic = abort);
//! 2. runs each (`onboard-n10`, `onboard-n20`, and the controller-only `size-n*`) under QEMU with
//!    semihosting and `-icount shift=0`, every run under a timeout, two at a time;
//! 3. reads the programs' reports and the ELF images (flash, static RAM of the controller);
//! 4. computes the host's reference results with the nanompc-sim library (the `f64` simulator
//!    behind `nanompc sim`) and the host's `f32` run of the very code the targets run;
//! 5. runs the Cortex-M4F programs again under QEMU's execution trace and estimates cycles per
//!    RTI step from it ([`cycles`]), and traces RV32IMC's `size-n10` to show which soft-float
//!    routines its instructions go to ([`softfloat`]); `--no-cycles` skips both;
//! 6. prints a table (or a JSON array, one object per target and horizon), the checks, and
//!    `N passed, N failed`; exits non-zero if any check failed.
//!
//! The Crazyflie controller object (firmware/cf-oot linked as in its Kbuild fragment) is
//! measured as well when the toolchain's `rust-lld` and `rust-objcopy` are there.
//!
//! `cargo xtask firmware --cf-firmware DIR [--json]` builds a crazyflie-firmware checkout with
//! and without the controller and checks the image ([`firmware`]).

mod archive;
mod cfoot;
mod constrained;
mod cycles;
mod elf;
mod firmware;
mod qemu;
mod softfloat;
mod stack;

use nanompc_onboard::closed_loop::{self, NoProbe};
use nanompc_onboard::{OnboardConfig, OnboardNmpc, Scenario};
use qemu::{CORTEX_M4F, RV32IMAFC, RV32IMC, Report, Target};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const USAGE: &str = "usage: cargo xtask onboard [--json] [--target cortex-m4f|rv32imc|rv32imafc|all] \
[--horizons 10,20] [--timeout SECONDS] [--jobs J] [--no-build] [--no-cycles]";

/// The Cortex-M4F budget of the N = 10 controller (docs/onboard.md).
mod budget {
    /// Controller struct and buffer.
    pub const RAM_BYTES: u64 = 16 * 1024;
    /// Deepest RTI step.
    pub const STACK_BYTES: u64 = 4 * 1024;
    /// The controller alone (`size-n10`).
    pub const FLASH_BYTES: u64 = 64 * 1024;
}

/// Tolerances of the comparisons with the host's f64 simulator (stated in docs/onboard.md).
mod tol {
    /// |helix RMSE (f32, target) - helix RMSE (f64, host)| in m: f32 rounding and the f32 QP
    /// tolerance (1e-5) change the 20 s RMSE of 0.0143 m in its fourth digit at most.
    pub const HELIX_RMSE_M: f64 = 1e-4;
    /// |hover settled RMS error (f32) - (f64)| in m: both are at the level of f32 rounding of a
    /// 1 m position (6e-8) to 1e-5.
    pub const HOVER_SETTLED_M: f64 = 5e-5;
}

#[derive(Clone, Debug)]
struct Options {
    json: bool,
    targets: Vec<Target>,
    horizons: Vec<usize>,
    timeout: Duration,
    jobs: usize,
    build: bool,
    /// Estimate Cortex-M4F cycles from an execution trace (a second run of each program).
    cycles: bool,
}

fn parse_args(args: &[String]) -> Result<Options, String> {
    let mut o = Options {
        json: false,
        targets: vec![CORTEX_M4F, RV32IMC, RV32IMAFC],
        horizons: vec![10, 20],
        timeout: Duration::from_secs(600),
        jobs: 2,
        build: true,
        cycles: true,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || {
            it.next()
                .cloned()
                .ok_or(format!("{a}: missing value\n{USAGE}"))
        };
        match a.as_str() {
            "--json" => o.json = true,
            "--no-build" => o.build = false,
            "--no-cycles" => o.cycles = false,
            "--target" => {
                o.targets = match val()?.as_str() {
                    "cortex-m4f" | "thumbv7em-none-eabihf" => vec![CORTEX_M4F],
                    "rv32imc" | "riscv32imc-unknown-none-elf" => vec![RV32IMC],
                    "rv32imafc" | "riscv32imafc-unknown-none-elf" => vec![RV32IMAFC],
                    "all" => vec![CORTEX_M4F, RV32IMC, RV32IMAFC],
                    t => return Err(format!("unknown target {t}\n{USAGE}")),
                }
            }
            "--horizons" => {
                o.horizons = val()?
                    .split(',')
                    .map(|s| match s.trim().parse::<usize>() {
                        Ok(n @ (10 | 20)) => Ok(n),
                        _ => Err(format!("horizons: 10 and/or 20, not {s}")),
                    })
                    .collect::<Result<_, _>>()?
            }
            "--timeout" => {
                let s: u64 = val()?.parse().map_err(|e| format!("--timeout: {e}"))?;
                o.timeout = Duration::from_secs(s.max(1));
            }
            "--jobs" => o.jobs = val()?.parse().map_err(|e| format!("--jobs: {e}"))?,
            "-h" | "--help" => return Err(USAGE.into()),
            _ => return Err(format!("unknown argument {a}\n{USAGE}")),
        }
    }
    o.jobs = o.jobs.max(1);
    Ok(o)
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

fn qemu_dir() -> PathBuf {
    root().join("firmware").join("qemu")
}

fn build(t: &Target) -> Result<(), String> {
    let dir = qemu_dir();
    let st = Command::new(cargo())
        .current_dir(&dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .args(["build", "--release", "--bins", "--target", t.triple])
        .status()
        .map_err(|e| format!("cargo: {e}"))?;
    if st.success() {
        Ok(())
    } else {
        Err(format!("building firmware/qemu for {} failed", t.triple))
    }
}

fn elf_path(t: &Target, bin: &str) -> PathBuf {
    qemu_dir()
        .join("target")
        .join(t.triple)
        .join("release")
        .join(bin)
}

fn have(cmd: &str) -> bool {
    Command::new(cmd)
        .arg("--version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// The host's reference values for horizon `n`.
#[derive(Clone, Copy, Debug)]
struct Host {
    helix_rmse_f64: f64,
    helix_settled_f64: f64,
    hover_settled_f64: f64,
    hover_rmse_f64: f64,
    helix_f32: closed_loop::LoopResult,
    hover_f32: closed_loop::LoopResult,
}

fn host_reference(n: usize) -> Result<Host, String> {
    use nanompc_sim::metrics::Metrics;
    use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
    use nanompc_sim::{RatePlant, RunConfig, Scenario as SimScenario, run};
    let f64_run = |s: SimScenario| -> Result<Metrics, String> {
        let cfg = NmpcConfig::reference(n);
        let mut ctl = NmpcController::new(cfg.clone()).map_err(|e| e.to_string())?;
        let mut plant = RatePlant::new(&cfg.vehicle, s.initial, 10);
        let r = run(&mut ctl, &mut plant, &s, &RunConfig { duration_s: None });
        Ok(Metrics::of(&r))
    };
    let helix = f64_run(SimScenario::helix())?;
    let hover = f64_run(SimScenario::hover())?;
    let f32_run = |s: Scenario| -> Result<closed_loop::LoopResult, String> {
        let cfg = OnboardConfig::reference(n);
        let buf = vec![0.0f32; OnboardNmpc::<Vec<f32>>::buffer_len(n)];
        let mut c = OnboardNmpc::<Vec<f32>>::new(&cfg, buf).map_err(|e| e.to_string())?;
        Ok(closed_loop::run(
            &mut c,
            &cfg,
            s,
            20 * n,
            &mut NoProbe,
            0,
            |_, _| {},
        ))
    };
    Ok(Host {
        helix_rmse_f64: helix.rmse_pos_m,
        helix_settled_f64: helix.rmse_pos_settled_m,
        hover_settled_f64: hover.rmse_pos_settled_m,
        hover_rmse_f64: hover.rmse_pos_m,
        helix_f32: f32_run(Scenario::Helix)?,
        hover_f32: f32_run(Scenario::Hover)?,
    })
}

struct Checks {
    list: Vec<(bool, String)>,
}

impl Checks {
    fn add(&mut self, ok: bool, name: String) {
        self.list.push((ok, name));
    }

    /// A check on a run; a failed one carries what QEMU did (command, status, its messages).
    fn add_run(&mut self, ok: bool, name: String, out: &qemu::RunOutput, cmd: &[String]) {
        if ok {
            self.add(true, name);
        } else {
            self.add(false, format!("{name}\n{}", out.describe(cmd)));
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let code = match args.first().map(String::as_str) {
        Some("onboard") => match parse_args(&args[1..]).and_then(|o| onboard(&o)) {
            Ok(ok) => {
                if ok {
                    0
                } else {
                    1
                }
            }
            Err(e) => {
                eprintln!("xtask onboard: {e}");
                2
            }
        },
        Some("firmware") => match firmware::run(&args[1..], &root()) {
            Ok(true) => 0,
            Ok(false) => 1,
            Err(e) => {
                eprintln!("xtask firmware: {e}");
                2
            }
        },
        _ => {
            eprintln!("{USAGE}\n{}", firmware::USAGE);
            2
        }
    };
    std::process::exit(code);
}

struct Job {
    target: Target,
    bin: String,
    horizon: usize,
}

fn onboard(o: &Options) -> Result<bool, String> {
    let mut probes: Vec<(Target, qemu::Probe)> = Vec::new();
    for t in &o.targets {
        if !have(t.qemu) {
            return Err(format!(
                "{} not found: apt-get install -y qemu-system-arm qemu-system-misc \
                 (see docs/onboard.md)",
                t.qemu
            ));
        }
        let p = qemu::probe(t)?;
        if !o.json {
            eprintln!(
                "{}: {}{}",
                t.qemu,
                p.version_line,
                p.cpu_arg
                    .as_ref()
                    .map(|c| format!("; -cpu {c}"))
                    .unwrap_or_default()
            );
        }
        probes.push((*t, p));
    }
    let probe_of = |t: &Target| -> &qemu::Probe {
        &probes
            .iter()
            .find(|(pt, _)| pt == t)
            .expect("every target was probed")
            .1
    };
    if o.build {
        for t in &o.targets {
            build(t)?;
        }
    }
    // The instruction-set check first, then the longest runs, so that two at a time finish
    // together.
    let mut jobs = Vec::new();
    for t in &o.targets {
        jobs.push(Job {
            target: *t,
            bin: "isa-check".into(),
            horizon: 0,
        });
    }
    // The soft-float target's runs are the longest by far.
    let mut by_length: Vec<&Target> = o.targets.iter().rev().collect();
    by_length.sort_by_key(|t| **t != RV32IMC);
    for t in by_length {
        for &n in o.horizons.iter().rev() {
            jobs.push(Job {
                target: *t,
                bin: format!("onboard-n{n}"),
                horizon: n,
            });
        }
        // The constrained controller (N = 10): rows of their own.
        if o.horizons.contains(&10) {
            for (p, _, _) in constrained::PROGRAMS {
                jobs.push(Job {
                    target: *t,
                    bin: p.into(),
                    horizon: 10,
                });
            }
        }
    }
    for t in &o.targets {
        for &n in &o.horizons {
            jobs.push(Job {
                target: *t,
                bin: format!("size-n{n}"),
                horizon: n,
            });
        }
        if o.horizons.contains(&10) {
            for (_, s, _) in constrained::PROGRAMS {
                jobs.push(Job {
                    target: *t,
                    bin: s.into(),
                    horizon: 10,
                });
            }
        }
    }
    let commands: Vec<Vec<String>> = jobs
        .iter()
        .map(|j| qemu::command_line(&j.target, probe_of(&j.target), &elf_path(&j.target, &j.bin)))
        .collect();
    let mut outputs: Vec<Option<qemu::RunOutput>> = (0..jobs.len()).map(|_| None).collect();
    let reports = qemu_dir().join("target").join("reports");
    std::fs::create_dir_all(&reports).map_err(|e| format!("{}: {e}", reports.display()))?;
    let mut running: Vec<(usize, qemu::Running)> = Vec::new();
    let mut next = 0;
    while next < jobs.len() || !running.is_empty() {
        while running.len() < o.jobs && next < jobs.len() {
            let cmd = &commands[next];
            if !o.json {
                eprintln!("running: {}", cmd.join(" "));
            }
            running.push((next, qemu::start(cmd, o.timeout)?));
            next += 1;
        }
        if let Some(pos) = running.iter_mut().position(|(_, r)| r.finished()) {
            let (i, r) = running.swap_remove(pos);
            let out = r.wait();
            let j = &jobs[i];
            let file = reports.join(format!("{}-{}.txt", j.target.short, j.bin));
            let _ = std::fs::write(&file, format!("{}{}", out.stdout, out.stderr));
            outputs[i] = Some(out);
        } else {
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    let mut checks = Checks { list: Vec::new() };
    let mut rows = Vec::new();
    let mut host_cache: Vec<(usize, Host)> = Vec::new();
    let mut pillar_f64: Option<f64> = None;
    for (i, j) in jobs.iter().enumerate() {
        let out = outputs[i].take().unwrap_or_default();
        let label = format!("{} {}", j.target.short, j.bin);
        // QEMU writes the semihosting console to stderr.
        let rep = Report::parse(&format!("{}\n{}", out.stdout, out.stderr));
        if out.timed_out {
            checks.add(false, format!("{label}: finished within {:?}", o.timeout));
        }
        if j.bin == "isa-check" {
            for (ok, name) in &rep.checks {
                checks.add(*ok, format!("{label}: {name}"));
            }
            let complete =
                out.status == Some(0) && rep.closing.is_some_and(|(p, f)| p > 0 && f == 0);
            checks.add_run(
                complete,
                format!("{label}: the core has the instruction set its figures are reported for"),
                &out,
                &commands[i],
            );
            continue;
        }
        if j.bin.starts_with("size-") {
            checks.add_run(
                out.status == Some(0),
                format!("{label}: the controller alone builds and solves (exit 0)"),
                &out,
                &commands[i],
            );
            continue;
        }
        checks.add_run(
            out.status == Some(0),
            format!("{label}: exit status 0 ({:.1} s)", out.seconds),
            &out,
            &commands[i],
        );
        for (ok, name) in &rep.checks {
            checks.add(*ok, format!("{label}: {name}"));
        }
        checks.add(
            rep.closing.is_some_and(|(_, f)| f == 0),
            format!("{label}: closing line reports 0 failed ({:?})", rep.closing),
        );
        if constrained::is_constrained(&j.bin) {
            let size = constrained::PROGRAMS
                .iter()
                .find(|p| p.0 == j.bin)
                .map_or("", |p| p.1);
            let paths = (elf_path(&j.target, &j.bin), elf_path(&j.target, size));
            match constrained::row(
                &j.target,
                &j.bin,
                &rep,
                &paths,
                &mut pillar_f64,
                &mut checks,
            ) {
                Ok(row) => rows.push(row),
                Err(e) => checks.add(
                    false,
                    format!(
                        "{label}: a complete report ({e})\n{}",
                        out.describe(&commands[i])
                    ),
                ),
            }
            continue;
        }
        let host = match host_cache.iter().find(|(n, _)| *n == j.horizon) {
            Some((_, h)) => *h,
            None => {
                let h = host_reference(j.horizon)?;
                host_cache.push((j.horizon, h));
                h
            }
        };
        match make_row(j, &rep, &host, probe_of(&j.target), &mut checks) {
            Ok(row) => rows.push(row),
            // An incomplete report: say what QEMU did, not only which key is missing.
            Err(e) => checks.add(
                false,
                format!(
                    "{label}: a complete report ({e})\n{}",
                    out.describe(&commands[i])
                ),
            ),
        }
    }
    // Estimated cycles (Cortex-M4F): the same programs again, under QEMU's execution trace.
    if o.cycles {
        for (i, j) in jobs.iter().enumerate() {
            if j.target != CORTEX_M4F || !j.bin.starts_with("onboard-") {
                continue;
            }
            let constrained = constrained::is_constrained(&j.bin);
            let Some(row) = rows.iter_mut().find(|r| {
                r["target"] == j.target.triple
                    && r["horizon"] == j.horizon
                    && (r["constraints"] == true) == constrained
                    && (!constrained || r["program"] == j.bin.as_str())
            }) else {
                continue;
            };
            if !o.json {
                eprintln!("tracing (cycle model): {} {}", j.target.short, j.bin);
            }
            let label = format!("{} {}", j.target.short, j.bin);
            match cycles::trace(&commands[i], &reports, o.timeout) {
                Ok(t) if constrained => constrained::add_cycles(row, &t, &label, &mut checks),
                Ok(t) => add_cycles(row, &t, &label, &mut checks),
                Err(e) => checks.add(false, format!("{label}: cycle trace ({e})")),
            }
        }
    }
    // Where the soft-float instructions go (RV32IMC): the controller-only program traced.
    if o.cycles
        && o.targets.contains(&RV32IMC)
        && let Some(row) = rows
            .iter_mut()
            .find(|r| r["target"] == RV32IMC.triple && r["horizon"] == 10)
    {
        if !o.json {
            eprintln!("tracing (soft-float profile): {} size-n10", RV32IMC.short);
        }
        let label = format!("{} size-n10", RV32IMC.short);
        match soft_float_profile(probe_of(&RV32IMC), &reports, o.timeout) {
            Ok((p, run)) => {
                checks.add(
                    run.status == Some(0) && p.instructions > 0,
                    format!(
                        "{label}: execution trace profiled ({} instructions)",
                        p.instructions
                    ),
                );
                row["softfloat_profile"] = soft_float_json(&p);
            }
            Err(e) => checks.add(false, format!("{label}: soft-float profile ({e})")),
        }
    }
    rows.sort_by_key(|r| {
        (
            r["target"].as_str().unwrap_or("").to_string(),
            r["horizon"].as_u64().unwrap_or(0),
        )
    });
    // The Crazyflie controller object (firmware/cf-oot), when it is among the targets.
    let cf = if o.targets.contains(&CORTEX_M4F) {
        match cfoot::measure(&root(), &cargo()) {
            Ok(m) => {
                checks.add(
                    m.extra_globals.is_empty() && m.missing_globals.is_empty(),
                    format!(
                        "cf-oot object exports exactly app/keep-symbols.txt (extra {:?}, missing {:?})",
                        m.extra_globals, m.missing_globals
                    ),
                );
                Some(m)
            }
            Err(e) => {
                eprintln!("cf-oot object not measured: {e}");
                None
            }
        }
    } else {
        None
    };

    let passed = checks.list.iter().filter(|(ok, _)| *ok).count();
    let failed = checks.list.len() - passed;
    if o.json {
        let mut arr = rows.clone();
        if let Some(m) = &cf {
            arr.push(m.json());
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&Value::Array(arr)).map_err(|e| e.to_string())?
        );
        for (ok, name) in &checks.list {
            eprintln!("{} - {name}", if *ok { "ok" } else { "FAIL" });
        }
        eprintln!("{passed} passed, {failed} failed");
    } else {
        let (with_rows, plain): (Vec<Value>, Vec<Value>) =
            rows.iter().cloned().partition(|r| r["constraints"] == true);
        print_table(&plain, cf.as_ref());
        constrained::print(&with_rows);
        println!();
        for (ok, name) in &checks.list {
            println!("{} - {name}", if *ok { "ok" } else { "FAIL" });
        }
        println!("{passed} passed, {failed} failed");
    }
    Ok(failed == 0)
}

/// Runs RV32IMC's `size-n10` under the execution trace and charges its instructions to the
/// soft-float routines and the rest ([`softfloat`]).
fn soft_float_profile(
    probe: &qemu::Probe,
    reports: &Path,
    timeout: Duration,
) -> Result<(softfloat::Profile, qemu::RunOutput), String> {
    let path = elf_path(&RV32IMC, "size-n10");
    let elf =
        elf::Elf::parse(&std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?)?;
    let cmd = qemu::command_line(&RV32IMC, probe, &path);
    cycles::run_traced(&cmd, reports, timeout, move |r| softfloat::profile(r, &elf))
}

fn soft_float_json(p: &softfloat::Profile) -> Value {
    let groups: Vec<Value> = p
        .groups
        .iter()
        .map(|(g, i, c)| {
            let mut v = json!({"group": g, "instructions": i, "share": *i as f64 / p.instructions.max(1) as f64});
            if g.starts_with("__") && *c > 0 {
                v["calls"] = json!(c);
                v["instructions_per_call"] = json!(*i as f64 / (*c).max(1) as f64);
            }
            v
        })
        .collect();
    json!({
        "program": "size-n10 (the controller built, one RTI step from a hover start 0.1 m low)",
        "instructions": p.instructions,
        "groups": groups,
        "source": "QEMU -d in_asm,exec,nochain, blocks charged to the ELF's functions (xtask/src/softfloat.rs)",
    })
}

/// Adds the cycle model's estimates to `row` (the program's counter figures are already there)
/// and checks that the trace saw exactly the steps the counter measured.
fn add_cycles(row: &mut Value, t: &cycles::Traced, label: &str, checks: &mut Checks) {
    let steps = row["steps"].as_u64().unwrap_or(0) as usize;
    checks.add(
        t.run.status == Some(0) && t.steps.len() == 2 * steps,
        format!(
            "{label}: execution trace holds every RTI step of hover and helix ({} of {})",
            t.steps.len(),
            2 * steps
        ),
    );
    checks.add(
        t.unbound == 0 && t.rewinds_in_rti == 0,
        format!(
            "{label}: every traced block decoded, no I/O rewind inside an RTI step ({} unbound, {} rewinds)",
            t.unbound, t.rewinds_in_rti
        ),
    );
    if t.steps.len() != 2 * steps || steps == 0 {
        return;
    }
    let (hover, helix) = t.steps.split_at(steps);
    let med = |s: &[cycles::StepCycles], f: fn(&cycles::StepCycles) -> f64| {
        cycles::median(s.iter().map(f).collect())
    };
    let max = |f: fn(&cycles::StepCycles) -> f64| t.steps.iter().map(f).fold(0.0, f64::max);
    // The trace counts the two calls into the counter read inside the span (the counter
    // subtracts them as its read overhead).
    let overhead = row["calibration"]["read_overhead"].as_u64().unwrap_or(0) as f64;
    let counter_med = row["instr_rti_median"].as_u64().unwrap_or(0) as f64;
    let counter_max = row["instr_rti_max"].as_u64().unwrap_or(0) as f64;
    let trace_med = med(helix, |s| s.instructions as f64);
    let trace_max = max(|s| s.instructions as f64);
    checks.add(
        (trace_med - counter_med).abs() <= 2.0 * overhead
            && (trace_max - counter_max).abs() <= 2.0 * overhead,
        format!(
            "{label}: traced instructions per RTI step match the counter (median {trace_med} vs \
             {counter_med}, max {trace_max} vs {counter_max}, within {})",
            2.0 * overhead
        ),
    );
    let r = |v: f64| v.round() as u64;
    // Shares of the nominal cycles over all RTI steps, by instruction class.
    let total: f64 = t.by_class.iter().map(|c| c.2).sum::<f64>() + t.refill + t.stalls;
    let mut shares: Vec<Value> = t
        .by_class
        .iter()
        .map(|(c, n, cy)| json!({"class": c, "instructions": n, "cycles": r(*cy), "share": cy / total}))
        .collect();
    shares
        .push(json!({"class": "branch refill", "cycles": r(t.refill), "share": t.refill / total}));
    shares.push(
        json!({"class": "flash wait states", "cycles": r(t.stalls), "share": t.stalls / total}),
    );
    shares.sort_by(|a, b| {
        b["share"]
            .as_f64()
            .unwrap_or(0.0)
            .total_cmp(&a["share"].as_f64().unwrap_or(0.0))
    });
    row["cycles_by_class"] = Value::Array(shares);
    row["cycles_rti_median_est"] = json!(r(med(helix, |s| s.nominal)));
    row["cycles_rti_max_est"] = json!(r(max(|s| s.nominal)));
    row["cycles_model"] = json!({
        "median_low": r(med(helix, |s| s.low)),
        "median_high": r(med(helix, |s| s.high)),
        "max_low": r(max(|s| s.low)),
        "max_high": r(max(|s| s.high)),
        "hover_first_nominal": r(hover[0].nominal),
        "hover_median_nominal": r(med(hover, |s| s.nominal)),
        "helix_max_nominal": r(helix.iter().map(|s| s.nominal).fold(0.0, f64::max)),
        "cycles_per_instruction_median": med(helix, |s| s.nominal) / trace_med.max(1.0),
        "clock_hz": 168_000_000u64,
        "flash_wait_states": 5,
        "source": "QEMU -d in_asm,exec,nochain weighted by the Cortex-M4 TRM (xtask/src/cycles.rs)",
    });
}

fn make_row(
    j: &Job,
    rep: &Report,
    host: &Host,
    emu: &qemu::Probe,
    checks: &mut Checks,
) -> Result<Value, String> {
    let label = format!("{} N={}", j.target.short, j.horizon);
    let need = |k: &str| rep.u(k).ok_or(format!("{label}: report lacks {k}"));
    let needf = |k: &str| rep.f(k).ok_or(format!("{label}: report lacks {k}"));
    let prog = elf::Elf::parse(
        &std::fs::read(elf_path(&j.target, &j.bin)).map_err(|e| format!("{label}: {e}"))?,
    )?;
    let size_bin = format!("size-n{}", j.horizon);
    let probe = elf::Elf::parse(
        &std::fs::read(elf_path(&j.target, &size_bin)).map_err(|e| format!("{label}: {e}"))?,
    )?;
    let ctrl_ram =
        prog.symbol_size("NMPC_CTRL").unwrap_or(0) + prog.symbol_size("NMPC_BUF").unwrap_or(0);
    checks.add(
        ctrl_ram == need("controller_struct_bytes")? + 4 * need("buffer_f32")?,
        format!("{label}: ELF symbols NMPC_CTRL + NMPC_BUF = size_of(controller) + 4 buffer_len"),
    );

    let helix_rmse = needf("helix_rmse_m")?;
    let helix_settled = needf("helix_settled_rmse_m")?;
    let hover_settled = needf("hover_settled_rmse_m")?;
    let hover_rmse = needf("hover_rmse_m")?;
    // The target computes exactly what the host's f32 run of the same code computes.
    checks.add(
        helix_rmse.to_bits() == host.helix_f32.rmse_m.to_bits()
            && hover_settled.to_bits() == host.hover_f32.settled_rmse_m.to_bits()
            && hover_rmse.to_bits() == host.hover_f32.rmse_m.to_bits(),
        format!("{label}: f32 closed loop bit-identical to the host's f32 run"),
    );
    let dh = (helix_rmse as f64 - host.helix_rmse_f64).abs();
    checks.add(
        dh <= tol::HELIX_RMSE_M,
        format!(
            "{label}: helix RMSE {:.6} m (f32) vs {:.6} m (host f64): |diff| {dh:.2e} <= {:.0e}",
            helix_rmse,
            host.helix_rmse_f64,
            tol::HELIX_RMSE_M
        ),
    );
    let dv = (hover_settled as f64 - host.hover_settled_f64).abs();
    checks.add(
        dv <= tol::HOVER_SETTLED_M,
        format!(
            "{label}: hover settled error {:.2e} m (f32) vs {:.2e} m (host f64): |diff| {dv:.1e} <= {:.0e}",
            hover_settled,
            host.hover_settled_f64,
            tol::HOVER_SETTLED_M
        ),
    );

    let g = |k: &str| rep.u(k).unwrap_or(0);
    let rti_max = g("helix_instr_rti_max").max(g("hover_instr_rti_max"));
    let stack = g("helix_stack_step_bytes").max(g("hover_stack_step_bytes"));
    let stack_init = g("helix_stack_init_bytes").max(g("hover_stack_init_bytes"));
    if j.target == CORTEX_M4F {
        // The FPU's square root, not libm's software one (a symbol such as libm's `sqrtf`).
        let soft: Vec<&String> = probe
            .symbols
            .keys()
            .filter(|k| k.contains("sqrtf"))
            .collect();
        checks.add(
            soft.is_empty(),
            format!("{label}: hardware square root (no software sqrtf linked: {soft:?})"),
        );
    }
    if j.target == RV32IMAFC {
        // The F unit does the f32 arithmetic: none of compiler-builtins' soft-float f32 routines
        // (`__addsf3`, `__mulsf3`, `__divsf3`, compares) is linked.
        let soft: Vec<&String> = probe
            .symbols
            .keys()
            .filter(|k| k.starts_with("__") && (k.ends_with("sf3") || k.ends_with("sf2")))
            .collect();
        checks.add(
            soft.is_empty(),
            format!("{label}: f32 arithmetic in hardware (no soft-float __*sf3 linked: {soft:?})"),
        );
    }
    if j.target == CORTEX_M4F && j.horizon == 10 {
        // The Crazyflie's budget for the controller (docs/onboard.md).
        for (what, v, max) in [
            ("static RAM", ctrl_ram, budget::RAM_BYTES),
            ("stack of an RTI step", stack, budget::STACK_BYTES),
            (
                "flash of the controller alone",
                probe.flash_bytes(),
                budget::FLASH_BYTES,
            ),
        ] {
            checks.add(v <= max, format!("{label}: {what} {v} B <= {max} B"));
        }
    }
    let cal = json!({
        "read_overhead": g("calib_read_overhead"),
        "loop_1000_iterations": g("calib_loop_1000"),
        "loop_3000_iterations": g("calib_loop_3000"),
        "one_count_per_instruction": g("calib_loop_3000").wrapping_sub(g("calib_loop_1000")) == 4000,
    });
    let bd = json!({
        "dynamics_f32": g("bd_instr_dynamics_f32"),
        "dynamics_dual": g("bd_instr_dynamics_dual"),
        "interval_f32": g("bd_instr_interval_f32"),
        "interval_with_sensitivities_dual": g("bd_instr_interval_sens"),
        "interval_with_sensitivities_structured": g("bd_instr_interval_sens_structured"),
        "integration_all_intervals": g("bd_instr_integration_all"),
        "condense_hessian": g("bd_instr_condense"),
        "cholesky": g("bd_instr_cholesky"),
        "cholesky_solve": g("bd_instr_chol_solve"),
        "riccati_factor": g("bd_instr_riccati_factor"),
        "riccati_solve": g("bd_instr_riccati_solve"),
    });
    Ok(json!({
        "target": j.target.triple,
        "horizon": j.horizon,
        "instr_prepare": g("helix_instr_prepare_median"),
        "instr_feedback": g("helix_instr_feedback_median"),
        "instr_rti_median": g("helix_instr_rti_median"),
        "instr_rti_max": rti_max,
        "static_ram_bytes": ctrl_ram,
        "stack_bytes": stack,
        "flash_bytes": probe.flash_bytes(),
        "flash_text_bytes": probe.section_size(".text"),
        "hover_settled_err_m": hover_settled as f64,
        "helix_rmse_m": helix_rmse as f64,
        "helix_rmse_host_f64_m": host.helix_rmse_f64,
        "instr_prepare_max": g("helix_instr_prepare_max").max(g("hover_instr_prepare_max")),
        "instr_feedback_max": g("helix_instr_feedback_max").max(g("hover_instr_feedback_max")),
        "instr_reference_median": g("helix_instr_reference_median"),
        "instr_rti_first_hover": g("hover_instr_rti_first"),
        "hover_qp_iterations_total": g("hover_qp_iters_total"),
        "helix_qp_iterations_total": g("helix_qp_iters_total"),
        "stack_init_bytes": stack_init,
        "stack_program_bytes": g("stack_total_bytes"),
        "controller_struct_bytes": g("controller_struct_bytes"),
        "buffer_bytes": 4 * g("buffer_f32"),
        "program_flash_bytes": prog.flash_bytes(),
        "program_static_ram_bytes": prog.ram_bytes(),
        "helix_settled_rmse_m": helix_settled as f64,
        "helix_settled_rmse_host_f64_m": host.helix_settled_f64,
        "hover_rmse_m": hover_rmse as f64,
        "hover_rmse_host_f64_m": host.hover_rmse_f64,
        "hover_settled_err_host_f64_m": host.hover_settled_f64,
        "steps": g("steps"),
        "qemu": emu.version_line,
        "qemu_cpu": emu.cpu_arg,
        "counter": if j.target == CORTEX_M4F { "TIM2 CNT, -icount shift=0" } else { "minstret, -icount shift=0" },
        "calibration": cal,
        "breakdown_instr": bd,
    }))
}

fn print_table(rows: &[Value], cf: Option<&cfoot::Measured>) {
    println!(
        "{:<30} {:>3} {:>10} {:>10} {:>10} {:>10} {:>8} {:>6} {:>7} {:>10} {:>10} {:>10}",
        "target",
        "N",
        "prepare",
        "feedback",
        "RTI med",
        "RTI max",
        "RAM B",
        "stack",
        "flash",
        "hover err",
        "helix f32",
        "host f64"
    );
    for r in rows {
        let u = |k: &str| r[k].as_u64().unwrap_or(0);
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:<30} {:>3} {:>10} {:>10} {:>10} {:>10} {:>8} {:>6} {:>7} {:>10.2e} {:>10.6} {:>10.6}",
            r["target"].as_str().unwrap_or(""),
            u("horizon"),
            u("instr_prepare"),
            u("instr_feedback"),
            u("instr_rti_median"),
            u("instr_rti_max"),
            u("static_ram_bytes"),
            u("stack_bytes"),
            u("flash_bytes"),
            f("hover_settled_err_m"),
            f("helix_rmse_m"),
            f("helix_rmse_host_f64_m"),
        );
    }
    println!(
        "(instructions: medians over the 20 s helix, max over helix and hover; RAM: the \
         controller's statics; stack: deepest RTI step; flash: the controller alone)"
    );
    let mut seen: Vec<&str> = Vec::new();
    for r in rows {
        let t = r["target"].as_str().unwrap_or("");
        if !seen.contains(&t) {
            seen.push(t);
            println!(
                "{t}: {}{}",
                r["qemu"].as_str().unwrap_or("?"),
                r["qemu_cpu"]
                    .as_str()
                    .map(|c| format!(", -cpu {c}"))
                    .unwrap_or_default()
            );
        }
    }
    for r in rows {
        let b = &r["breakdown_instr"];
        let u = |k: &str| b[k].as_u64().unwrap_or(0);
        let dense = if u("condense_hessian") > 0 {
            format!(
                "; the condensed path would be: condensing {}, Cholesky {}, solves {}",
                u("condense_hessian"),
                u("cholesky"),
                u("cholesky_solve")
            )
        } else {
            String::new()
        };
        println!(
            "{} N={}: integration {} ({} per interval; {} with dual numbers), Riccati factor {} \
             and solve {}{dense}",
            r["target"].as_str().unwrap_or(""),
            r["horizon"],
            u("integration_all_intervals"),
            u("interval_with_sensitivities_structured"),
            u("interval_with_sensitivities_dual"),
            u("riccati_factor"),
            u("riccati_solve"),
        );
    }
    for r in rows {
        let Some(m) = r.get("cycles_model") else {
            continue;
        };
        let u = |k: &str| m[k].as_u64().unwrap_or(0);
        let med = r["cycles_rti_median_est"].as_u64().unwrap_or(0);
        let max = r["cycles_rti_max_est"].as_u64().unwrap_or(0);
        let ms = |c: u64| c as f64 / 168_000.0;
        println!(
            "{} N={}: estimated cycles per RTI step (Cortex-M4 TRM model, docs/onboard.md): \
             median {med} ({:.2} ms at 168 MHz; band {}-{}), max {max} ({:.2} ms; band {}-{})",
            r["target"].as_str().unwrap_or(""),
            r["horizon"],
            ms(med),
            u("median_low"),
            u("median_high"),
            ms(max),
            u("max_low"),
            u("max_high"),
        );
    }
    for r in rows {
        let Some(p) = r.get("softfloat_profile") else {
            continue;
        };
        let total = p["instructions"].as_u64().unwrap_or(0);
        let parts: Vec<String> = p["groups"]
            .as_array()
            .map(|g| {
                g.iter()
                    .take(6)
                    .map(|g| {
                        format!(
                            "{} {:.1} %",
                            g["group"].as_str().unwrap_or("?"),
                            100.0 * g["share"].as_f64().unwrap_or(0.0)
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        println!(
            "{} N={}: where the instructions go (size-n10, one step, {total} instructions): {}",
            r["target"].as_str().unwrap_or(""),
            r["horizon"],
            parts.join(", ")
        );
    }
    if let Some(m) = cf {
        println!(
            "crazyflie controller object (firmware/cf-oot, N = {}): flash {} B, static RAM {} B, \
             {} global symbols",
            nanompc_cf_horizon(),
            m.flash_bytes,
            m.ram_bytes,
            m.globals
        );
    }
}

fn nanompc_cf_horizon() -> usize {
    10
}
