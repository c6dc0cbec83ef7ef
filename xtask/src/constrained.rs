//! The constrained controller's rows of `cargo xtask onboard` (`"constraints": true`): the
//! programs `onboard-obs-n10` (six rows per stage: four obstacles, the floor, the tilt limit) and
//! `onboard-obs1-n10` (one row: the nearest obstacle) fly the host's pillar scenario once per
//! set of rows switched on (`firmware/qemu/src/obstacles.rs`); their results are checked
//! bit for bit against the host's `f32` run of the same code and their closest approach against
//! the host's `f64` simulator on the same problem ([`host_f64_pillar`]).

use crate::qemu::{Report, Target};
use crate::{Checks, budget, cycles, elf};
use nanompc_onboard::closed_loop::NoProbe;
use nanompc_onboard::constraints::{OnboardConstraints, OnboardLimits};
use nanompc_onboard::obstacle_loop::{self, ObstacleResult};
use nanompc_onboard::{OnboardConfig, OnboardNmpc};
use serde_json::{Value, json};

/// The constrained programs: (program, its controller alone, rows per stage).
pub const PROGRAMS: [(&str, &str, usize); 2] = [
    ("onboard-obs-n10", "size-obs-n10", 6),
    ("onboard-obs1-n10", "size-obs1-n10", 1),
];

/// Whether `bin` is one of the constrained programs.
pub fn is_constrained(bin: &str) -> bool {
    PROGRAMS.iter().any(|(p, s, _)| *p == bin || *s == bin)
}

/// |closest approach on the target (f32) - the host's f64 simulator's| in m. The f32 loop runs
/// the interior point to 1e-4 (`CONSTRAINED_QP_TOL`), the host's to 1e-8; at the closest
/// approach the obstacle row is active, and the QP's tolerance, in the row's unit (m), bounds how
/// far the f32 solution leaves it. Measured: 6.6e-6 m.
pub const CLEARANCE_VS_F64_M: f64 = 1e-4;

/// A flight of a program, as the programs name them.
struct RunSpec {
    name: &'static str,
    obstacles: usize,
    limits: bool,
}

fn runs_of(rows: usize) -> Vec<RunSpec> {
    let r = |name, obstacles, limits| RunSpec {
        name,
        obstacles,
        limits,
    };
    if rows == 1 {
        vec![r("k1", 1, true)]
    } else {
        vec![
            r("off", 0, false),
            r("k0", 0, true),
            r("k1", 1, true),
            r("k2", 2, true),
            r("k4", 4, true),
        ]
    }
}

fn limits(on: bool) -> OnboardLimits {
    let mut l = OnboardLimits::OBSTACLES;
    if !on {
        l.z_min_m = None;
        l.cos_tilt_max = None;
    }
    l
}

/// The host's `f32` run of the very code the target runs.
fn host_f32<const R: usize>(run: &RunSpec) -> Result<ObstacleResult, String> {
    let cfg = OnboardConfig::reference(10).constrained();
    let len = OnboardNmpc::<Vec<f32>, OnboardConstraints<R>>::buffer_len(10);
    let mut c: OnboardNmpc<Vec<f32>, OnboardConstraints<R>> =
        OnboardNmpc::with_constraints(&cfg, &limits(run.limits), vec![0.0; len])
            .map_err(|e| e.to_string())?;
    Ok(obstacle_loop::run(
        &mut c,
        &cfg,
        run.obstacles,
        100,
        &mut NoProbe,
        0,
        |_, _| {},
    ))
}

/// The host's `f64` simulator on the same problem: `nanompc_sim`'s pillar scenario on the
/// reference plant among the true obstacles (`ObstacleSource::Truth`), the reference problem at
/// N = 10 with the obstacle scenarios' rows less the speed limit (floor 0 m, tilt 45 deg, margin
/// 0.15 m): the closest approach of the body (radius 0.05 m) in m.
pub fn host_f64_pillar() -> Result<f64, String> {
    use nanompc_sim::nmpc::{ConstraintConfig, NmpcConfig, NmpcController};
    use nanompc_sim::obstacle_plant::{ObstaclePlant, ObstacleSource};
    use nanompc_sim::{RatePlant, RunOptions, Scenario, run_with};
    let s = Scenario::pillar();
    let world = s.world.clone().ok_or("pillar: no world")?;
    let mut cfg = NmpcConfig::reference(10);
    cfg.constraints = Some(ConstraintConfig {
        v_max_m_s: None,
        ..ConstraintConfig::obstacles()
    });
    let ctl = NmpcController::new(cfg.clone()).map_err(|e| e.to_string())?;
    let plant = RatePlant::new(&cfg.vehicle, s.initial, 10);
    let mut plant = ObstaclePlant::new(plant, world, ObstacleSource::Truth, 1)?;
    let mut ctl = ctl.with_obstacle_feed(plant.feed());
    let opts = RunOptions {
        duration_s: None,
        gravity_m_s2: cfg.vehicle.gravity_m_s2,
    };
    let _ = run_with(&mut ctl, &mut plant, &s, &opts, &mut |_, _| {});
    Ok(plant.min_clearance_m())
}

/// The row of one constrained program (`paths`: its ELF and its controller alone's); the host's
/// `f64` closest approach is computed once into `pillar_f64`.
pub fn row(
    t: &Target,
    bin: &str,
    rep: &Report,
    paths: &(std::path::PathBuf, std::path::PathBuf),
    pillar_f64: &mut Option<f64>,
    checks: &mut Checks,
) -> Result<Value, String> {
    let read = |p: &std::path::PathBuf| {
        elf::Elf::parse(&std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))?)
    };
    let (prog, size) = (read(&paths.0)?, read(&paths.1)?);
    let host = match *pillar_f64 {
        Some(v) => v,
        None => {
            let v = host_f64_pillar()?;
            *pillar_f64 = Some(v);
            v
        }
    };
    make_row(t, bin, rep, &prog, &size, host, checks)
}

/// The row of one constrained program (its flights in `runs`), with its checks.
fn make_row(
    t: &Target,
    bin: &str,
    rep: &Report,
    prog: &elf::Elf,
    size: &elf::Elf,
    host_f64_m: f64,
    checks: &mut Checks,
) -> Result<Value, String> {
    let &(_, size_bin, rows) = PROGRAMS
        .iter()
        .find(|(p, _, _)| *p == bin)
        .ok_or(format!("{bin}: not a constrained program"))?;
    let label = format!("{} {bin}", t.short);
    let need = |k: &str| rep.u(k).ok_or(format!("{label}: report lacks {k}"));
    let needf = |k: &str| rep.f(k).ok_or(format!("{label}: report lacks {k}"));
    let ram =
        prog.symbol_size("NMPC_OBS_CTRL").unwrap_or(0) + prog.symbol_size("NMPC_BUF").unwrap_or(0);
    checks.add(
        ram == need("controller_struct_bytes")? + 4 * need("buffer_f32")?,
        format!(
            "{label}: ELF symbols NMPC_OBS_CTRL + NMPC_BUF = size_of(controller) + 4 buffer_len"
        ),
    );
    let mut flights = Vec::new();
    let mut stack = 0;
    let mut pillar = None;
    for run in runs_of(rows) {
        let k = |s: &str| format!("{}_{s}", run.name);
        let host = if rows == 1 {
            host_f32::<1>(&run)?
        } else {
            host_f32::<6>(&run)?
        };
        let clear = needf(&k("min_clearance_m"))?;
        let rmse = needf(&k("rmse_m"))?;
        checks.add(
            clear.to_bits() == host.min_clearance_m.to_bits()
                && rmse.to_bits() == host.rmse_m.to_bits()
                && need(&k("failures"))? == host.failures as u64
                && need(&k("qp_iters_total"))? == host.qp_iters_total as u64,
            format!(
                "{label} {}: f32 closed loop bit-identical to the host's f32 run (closest approach {clear:.6} m)",
                run.name
            ),
        );
        stack = stack.max(need(&k("stack_step_bytes"))?);
        let f = json!({
            "run": run.name,
            "obstacles": run.obstacles,
            "floor_and_tilt": run.limits,
            "obstacle_rows_on": need(&k("rows_on"))?,
            "instr_rti_median": need(&k("instr_rti_median"))?,
            "instr_rti_max": need(&k("instr_rti_max"))?,
            "instr_rti_first": need(&k("instr_rti_first"))?,
            "instr_rti_mean": need(&k("instr_rti_total"))? as f64 / need("steps")?.max(1) as f64,
            "qp_iterations_max": need(&k("qp_iters_max"))?,
            "qp_iterations_total": need(&k("qp_iters_total"))?,
            "failures": need(&k("failures"))?,
            "stack_bytes": need(&k("stack_step_bytes"))?,
            "min_obstacle_dist_m": clear as f64,
            "rmse_m": rmse as f64,
        });
        if run.obstacles == 1 {
            pillar = Some(f.clone());
        }
        flights.push(f);
    }
    let pillar = pillar.ok_or(format!("{label}: no pillar flight"))?;
    let dist = pillar["min_obstacle_dist_m"].as_f64().unwrap_or(f64::NAN);
    let d = (dist - host_f64_m).abs();
    checks.add(
        d <= CLEARANCE_VS_F64_M,
        format!(
            "{label}: pillar closest approach {dist:.6} m (f32) vs {host_f64_m:.6} m (host f64): |diff| {d:.1e} <= {CLEARANCE_VS_F64_M:.0e}"
        ),
    );
    // The cost per obstacle row switched on: the medians of 1, 2 and 4 obstacles against none
    // (the floor and tilt rows on in all).
    let med = |name: &str| {
        flights
            .iter()
            .find(|f| f["run"] == name)
            .and_then(|f| f["instr_rti_median"].as_f64())
    };
    let per_row = match (med("k0"), med("k4")) {
        (Some(a), Some(b)) => json!((b - a) / 4.0),
        _ => Value::Null,
    };
    // What the pillar's binding row costs: the mean step of the flight with it against the one
    // without (the floor and tilt rows on in both).
    let mean = |name: &str| {
        flights
            .iter()
            .find(|f| f["run"] == name)
            .and_then(|f| f["instr_rti_mean"].as_f64())
    };
    let binding = match (mean("k0"), mean("k1")) {
        (Some(a), Some(b)) => json!(b - a),
        _ => Value::Null,
    };
    let flash = size.flash_bytes();
    // What misses the Cortex-M4F budget is reported (`over_budget_bytes`), not failed: the
    // six-row build misses it (docs/onboard.md says by how much). The one-row build is the one
    // whose RAM fits, and that is checked.
    let over = |v: u64, max: u64| v.saturating_sub(max);
    if *t == crate::qemu::CORTEX_M4F && rows == 1 {
        checks.add(
            ram <= budget::RAM_BYTES,
            format!("{label}: static RAM {ram} B <= {} B", budget::RAM_BYTES),
        );
    }
    Ok(json!({
        "target": t.triple,
        "horizon": 10,
        "constraints": true,
        "program": bin,
        "rows_per_stage": rows,
        "scenario": "pillar",
        "steps": need("steps")?,
        "instr_rti_median": pillar["instr_rti_median"],
        "instr_rti_max": flights.iter().filter_map(|f| f["instr_rti_max"].as_u64()).max(),
        "min_obstacle_dist_m": dist,
        "min_obstacle_dist_host_f64_m": host_f64_m,
        "static_ram_bytes": ram,
        "stack_bytes": stack,
        "flash_bytes": flash,
        "flash_text_bytes": size.section_size(".text"),
        "controller_struct_bytes": need("controller_struct_bytes")?,
        "buffer_bytes": 4 * need("buffer_f32")?,
        "budget": {
            "static_ram_bytes": budget::RAM_BYTES,
            "stack_bytes": budget::STACK_BYTES,
            "flash_bytes": budget::FLASH_BYTES,
            "size_program": size_bin,
        },
        "over_budget_bytes": {
            "static_ram": over(ram, budget::RAM_BYTES),
            "stack": over(stack, budget::STACK_BYTES),
            "flash": over(flash, budget::FLASH_BYTES),
        },
        "instr_rti_median_per_obstacle_row": per_row,
        "instr_rti_mean_pillar_row_binding": binding,
        "runs": flights,
        "qemu_source": "firmware/qemu/src/obstacles.rs",
    }))
}

/// Adds the cycle model's estimates (median and worst step per flight, nominal and band) to a
/// constrained row, checking that the trace holds every step.
pub fn add_cycles(row: &mut Value, t: &cycles::Traced, label: &str, checks: &mut Checks) {
    let steps = row["steps"].as_u64().unwrap_or(0) as usize;
    let n_runs = row["runs"].as_array().map_or(0, Vec::len);
    checks.add(
        t.run.status == Some(0) && t.steps.len() == n_runs * steps && steps > 0,
        format!(
            "{label}: execution trace holds every RTI step ({} of {})",
            t.steps.len(),
            n_runs * steps
        ),
    );
    if t.steps.len() != n_runs * steps || steps == 0 {
        return;
    }
    let r = |v: f64| v.round() as u64;
    for (i, chunk) in t.steps.chunks(steps).enumerate() {
        let med = |f: fn(&cycles::StepCycles) -> f64| cycles::median(chunk.iter().map(f).collect());
        let max = |f: fn(&cycles::StepCycles) -> f64| chunk.iter().map(f).fold(0.0, f64::max);
        let f = &mut row["runs"][i];
        let counter = f["instr_rti_median"].as_f64().unwrap_or(0.0);
        let traced = med(|s| s.instructions as f64);
        checks.add(
            (traced - counter).abs() <= 16.0,
            format!(
                "{label} {}: traced instructions per RTI step match the counter (median {traced} vs {counter})",
                f["run"].as_str().unwrap_or("?")
            ),
        );
        f["cycles_rti_median_est"] = json!(r(med(|s| s.nominal)));
        f["cycles_rti_max_est"] = json!(r(max(|s| s.nominal)));
        f["cycles_band"] = json!({
            "median_low": r(med(|s| s.low)),
            "median_high": r(med(|s| s.high)),
            "max_low": r(max(|s| s.low)),
            "max_high": r(max(|s| s.high)),
        });
    }
    let pillar = row["runs"]
        .as_array()
        .and_then(|a| a.iter().find(|f| f["obstacles"] == 1))
        .cloned()
        .unwrap_or(Value::Null);
    row["cycles_rti_median_est"] = pillar["cycles_rti_median_est"].clone();
    row["cycles_rti_max_est"] = json!(row["runs"].as_array().map(|a| {
        a.iter()
            .filter_map(|f| f["cycles_rti_max_est"].as_u64())
            .max()
    }));
}

/// The constrained rows' lines under the table.
pub fn print(rows: &[Value]) {
    for r in rows.iter().filter(|r| r["constraints"] == true) {
        let u = |k: &str| r[k].as_u64().unwrap_or(0);
        println!(
            "{} {} (constraints, {} rows per stage, pillar): RTI median {} max {}, RAM {} B, stack {} B, \
             flash {} B; closest approach {:.4} m (host f64 {:.4} m); per obstacle row {}",
            r["target"].as_str().unwrap_or(""),
            r["program"].as_str().unwrap_or(""),
            u("rows_per_stage"),
            u("instr_rti_median"),
            u("instr_rti_max"),
            u("static_ram_bytes"),
            u("stack_bytes"),
            u("flash_bytes"),
            r["min_obstacle_dist_m"].as_f64().unwrap_or(f64::NAN),
            r["min_obstacle_dist_host_f64_m"]
                .as_f64()
                .unwrap_or(f64::NAN),
            r["instr_rti_median_per_obstacle_row"],
        );
        for f in r["runs"].as_array().into_iter().flatten() {
            println!(
                "    {:<4} obstacles {} rows on {} floor/tilt {:<5}: RTI median {} max {}{}, QP iterations max {}, closest {:.4} m",
                f["run"].as_str().unwrap_or(""),
                f["obstacles"],
                f["obstacle_rows_on"],
                f["floor_and_tilt"],
                f["instr_rti_median"],
                f["instr_rti_max"],
                match (f.get("cycles_rti_median_est"), f.get("cycles_rti_max_est")) {
                    (Some(a), Some(b)) => format!(" (cycles est. {a} / {b})"),
                    _ => String::new(),
                },
                f["qp_iterations_max"],
                f["min_obstacle_dist_m"].as_f64().unwrap_or(f64::NAN),
            );
        }
    }
}
