//! The command line end to end: outputs, configuration round trip, errors that name file, line,
//! column, key and range, JSON, plots, the paper table. Most tests call the library's `run_args`
//! (no process); a few spawn the built binary for exit codes and stderr.

use nanompc::CliError;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{err, json, log_without_timing, nanompc, ok, s};

/// A fresh temporary folder for one test.
fn tmp(name: &str) -> PathBuf {
    common::tmp_in("cli", name)
}

fn decode_png(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("png");
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; dec.output_buffer_size().expect("size")];
    let info = dec
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // Not a blank canvas: some pixel differs from the first.
    let px = &buf[..info.buffer_size()];
    assert!(
        px.chunks(3).any(|p| p != &px[..3]),
        "{} is blank",
        path.display()
    );
    (info.width, info.height)
}

fn gif_frames(path: &Path) -> usize {
    let bytes = std::fs::read(path).expect("gif");
    let mut opt = gif::DecodeOptions::new();
    opt.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opt
        .read_info(std::io::Cursor::new(bytes))
        .expect("GIF header");
    let mut n = 0;
    while dec.read_next_frame().expect("GIF frame").is_some() {
        n += 1;
    }
    n
}

const FIGURES: [&str; 7] = [
    "trajectory_3d",
    "position",
    "velocity",
    "attitude",
    "inputs",
    "position_error",
    "solver_time",
];

fn check_plots(dir: &Path) {
    for stem in FIGURES {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}.svg"
        );
        let (w, h) = decode_png(&dir.join(format!("{stem}.png")));
        assert!(w >= 400 && h >= 300, "{stem}.png is {w}x{h}");
    }
    assert!(gif_frames(&dir.join("flight.gif")) >= 10);
    let report = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    for stem in FIGURES {
        assert!(
            report.contains(&format!("({stem}.png)")),
            "report links {stem}"
        );
    }
    for f in ["flight.gif", "log.csv", "summary.json", "config.toml"] {
        assert!(report.contains(&format!("({f})")), "report links {f}");
    }
    assert!(report.contains("| position RMSE (m) |"));
}

#[test]
fn sim_out_writes_every_output_decodable() {
    let dir = tmp("out");
    let text = ok(&["sim", "steps", "--out", s(&dir)]);
    assert!(text.contains("steps / nmpc"), "{text}");
    assert!(text.contains("report:"), "{text}");
    for f in ["log.csv", "summary.json", "config.toml"] {
        let len = std::fs::metadata(dir.join(f)).expect(f).len();
        assert!(len > 100, "{f}: {len} bytes");
    }
    check_plots(&dir);
    // The bounds drawn are the vehicle's: the inputs figure's SVG holds the dashed bound lines
    // labelled in its legend.
    let inputs = std::fs::read_to_string(dir.join("inputs.svg")).expect("inputs.svg");
    assert!(inputs.contains("bounds"));
    // `plot DIR` redraws from the saved log.
    std::fs::remove_file(dir.join("position.png")).expect("rm");
    std::fs::remove_file(dir.join("report.md")).expect("rm");
    let text = ok(&["plot", s(&dir)]);
    assert!(text.contains("wrote"), "{text}");
    check_plots(&dir);
}

#[test]
fn config_round_trip_reproduces_the_run() {
    let a = tmp("rt-a");
    let b = tmp("rt-b");
    ok(&[
        "sim",
        "helix-fast",
        "--plant",
        "ideal",
        "--horizon",
        "12",
        "--reference",
        "plain",
        "--duration",
        "6",
        "--out",
        s(&a),
        "--no-plots",
    ]);
    let cfg = a.join("config.toml");
    ok(&["sim", "--config", s(&cfg), "--out", s(&b), "--no-plots"]);
    assert_eq!(log_without_timing(&a), log_without_timing(&b));
    assert_eq!(log_without_timing(&a).len(), 72); // 6 s at tf / N = 1 / 12 s
    assert_eq!(
        std::fs::read_to_string(&cfg).expect("a"),
        std::fs::read_to_string(b.join("config.toml")).expect("b")
    );
    // Flags override the file.
    let v = json(&ok(&[
        "sim",
        "--config",
        s(&cfg),
        "--horizon",
        "10",
        "--json",
    ]));
    assert_eq!(v["config"]["N"], 10);
    assert_eq!(v["config"]["reference"], "plain");
    assert_eq!(v["steps"], 60);
}

#[test]
fn config_command_prints_presets_that_parse_back() {
    let dir = tmp("presets");
    let default = ok(&["config", "--default"]);
    assert!(default.contains("preset = \"default\""));
    assert!(default.contains("reference = \"flat\""));
    let paper = ok(&["config", "--preset", "paper"]);
    for want in [
        "name = \"paper\"",
        "mass_kg = 0.042",
        "rate_hz = 10.0",
        "n = 10",
        "tf_s = 1.0",
        "stages = 4",
        "steps = 3",
        "duration_s = 20.0",
        "reference = \"plain\"",
    ] {
        assert!(
            paper.contains(want),
            "paper preset lacks `{want}`:\n{paper}"
        );
    }
    let f = dir.join("paper.toml");
    std::fs::write(&f, &paper).expect("write");
    // Checking a file prints it resolved: the same text.
    assert_eq!(ok(&["config", s(&f)]), paper);
    let v = json(&ok(&["sim", "hover", "--config", s(&f), "--json"]));
    assert_eq!(v["config"]["vehicle"], "paper");
    assert_eq!(v["config"]["control_period_s"], 0.1);
    assert_eq!(v["failures"], 0);
}

#[test]
fn unknown_keys_and_bad_values_name_file_line_key_and_range() {
    let dir = tmp("bad-config");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        p
    };
    let f = write("unknown.toml", "[horizon]\nn = 10\nhorizn_s = 1.0\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("unknown.toml:3:1"), "{e}");
    assert!(e.contains("horizn_s") && e.contains("[horizon]"), "{e}");
    let f = write("table.toml", "[solvr]\nqp_tol = 1e-6\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("table.toml:1:") && e.contains("solvr"), "{e}");
    let f = write("range.toml", "# comment\n[horizon]\n  n = 0\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("range.toml:3:3"), "{e}");
    assert!(e.contains("horizon.n") && e.contains("1..=400"), "{e}");
    let f = write("float.toml", "[horizon]\ntf_s = -1\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("float.toml:2:1: horizon.tf_s"), "{e}");
    assert!(e.contains("allowed (0, 60] s"), "{e}");
    let f = write(
        "weight.toml",
        "[cost]\nw_stage = [100, 100, 100, 1, 1, 1, 1, 10, 10, 10, 0, 0.1, 0.1, 0.1]\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(
        e.contains("cost.w_stage[10]") && e.contains("(0, 100000000]"),
        "{e}"
    );
    let f = write("type.toml", "[integrator]\nstages = \"four\"\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("type.toml:2:10"), "{e}");
    let f = write("enum.toml", "[controller]\nreference = \"flatness\"\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(
        e.contains("enum.toml:2:") && e.contains("plain") && e.contains("flat"),
        "{e}"
    );
    let f = write(
        "plant.toml",
        "[plant]\nkind = \"rate\"\nmotor_tau_s = 0.02\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(
        e.contains("plant.toml:3:1") && e.contains("motor_tau_s"),
        "{e}"
    );
    let f = write(
        "scen.toml",
        "[scenario]\nname = \"helix\"\n[scenario.helix]\nradius_m = -1\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("scen.toml:4:1: scenario.helix.radius_m"), "{e}");
    assert!(e.contains("[0, 100] m"), "{e}");
    let f = write(
        "thrust.toml",
        "[vehicle]\nname = \"paper\"\n[bounds]\nthrust_max_n = 0.3\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("thrust.toml:4:1: bounds.thrust_max_n"), "{e}");
    assert!(e.contains("hover thrust"), "{e}");
    // A flag's bad value names the flag and the key.
    let e = err(&["sim", "--horizon", "0"]);
    assert!(
        e.contains("--horizon (horizon.n)") && e.contains("1..=400"),
        "{e}"
    );
    let e = err(&["sim", "--rate", "0"]);
    assert!(
        e.contains("--rate (controller.rate_hz)") && e.contains("[0.1, 1000] Hz"),
        "{e}"
    );
    let e = err(&["sim", "--preset", "fast"]);
    assert!(e.contains("default|reference|paper"), "{e}");
    let e = err(&["sim", "nowhere"]);
    assert!(e.contains("unknown scenario `nowhere`"), "{e}");
}

#[test]
fn bad_trajectory_file_reports_file_line_column_and_runs_nothing() {
    let dir = tmp("bad-traj");
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,x,y,z\n0,0,0,1\n1,0.5,abc,1\n2,1,0,1\n").expect("write");
    let out = dir.join("out");
    match nanompc(&["sim", s(&bad), "--out", s(&out)]) {
        Err(CliError::Trajectory(e)) => {
            assert_eq!((e.line, e.column), (3, 3), "{e}");
            assert!(e.file.ends_with("bad.csv"), "{e}");
        }
        other => panic!("expected a trajectory error, got {other:?}"),
    }
    assert!(!out.exists(), "nothing may run or be written");
    // The binary prints it and exits non-zero.
    let o = Command::new(env!("CARGO_BIN_EXE_nanompc"))
        .args(["sim", s(&bad), "--out", s(&out)])
        .output()
        .expect("spawn");
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("bad.csv:3:3"), "{stderr}");
    assert!(stderr.contains("abc"), "{stderr}");
    assert!(o.stdout.is_empty() && !out.exists());
    // A missing file too.
    let e = err(&["sim", s(&dir.join("missing.csv"))]);
    assert!(e.contains("missing.csv"), "{e}");
}

#[test]
fn trajectory_files_fly() {
    let dir = tmp("traj");
    let wp = dir.join("square.csv");
    std::fs::write(
        &wp,
        "t,x,y,z,yaw\n0,0,0,1,0\n2,1,0,1,0\n4,1,1,1,0.5\n6,0,1,1,1.0\n8,0,0,1,1.0\n",
    )
    .expect("write");
    let v = json(&ok(&["sim", s(&wp), "--plant", "ideal", "--json"]));
    assert_eq!(v["scenario"], "square");
    assert_eq!(v["failures"], 0);
    // 8 s of waypoints and 2 s of hold at 10 Hz; measured max error 7.3e-5 m (flat, shift).
    assert_eq!(v["steps"], 100);
    assert!(v["max_pos_err_m"].as_f64().expect("max") < 2e-4, "{v}");
    // From a configuration file: the path is relative to the file's folder, written back
    // absolute, and the written configuration flies the same run.
    let cfg = dir.join("run.toml");
    std::fs::write(
        &cfg,
        "[scenario]\nname = \"file\"\npath = \"square.csv\"\nduration_s = 9.0\n[plant]\nkind = \"rate\"\n",
    )
    .expect("write");
    let (a, b) = (dir.join("a"), dir.join("b"));
    ok(&["sim", "--config", s(&cfg), "--out", s(&a), "--no-plots"]);
    let written = std::fs::read_to_string(a.join("config.toml")).expect("config.toml");
    let abs = std::fs::canonicalize(&wp).expect("canonical");
    assert!(
        written.contains(&format!("path = \"{}\"", abs.display())),
        "{written}"
    );
    ok(&[
        "sim",
        "--config",
        s(&a.join("config.toml")),
        "--out",
        s(&b),
        "--no-plots",
    ]);
    assert_eq!(log_without_timing(&a), log_without_timing(&b));
    assert_eq!(log_without_timing(&a).len(), 90);
    // uav_trajectories (format detected from the header): one 2 s piece holding (0, 0, 1) m,
    // flown for 2 s plus the 2 s hold from rest at its start: no error at all.
    let uav = dir.join("hold.csv");
    let mut row = vec!["2.0".to_string()];
    for axis in 0..4 {
        for k in 0..8 {
            row.push(if axis == 2 && k == 0 { "1.0" } else { "0" }.to_string());
        }
    }
    let header = "Duration,x^0,x^1,x^2,x^3,x^4,x^5,x^6,x^7,y^0,y^1,y^2,y^3,y^4,y^5,y^6,y^7,\
z^0,z^1,z^2,z^3,z^4,z^5,z^6,z^7,yaw^0,yaw^1,yaw^2,yaw^3,yaw^4,yaw^5,yaw^6,yaw^7";
    std::fs::write(&uav, format!("{header}\n{}\n", row.join(","))).expect("write");
    let v = json(&ok(&["sim", s(&uav), "--plant", "ideal", "--json"]));
    assert_eq!(
        (v["steps"].as_u64(), v["failures"].as_u64()),
        (Some(40), Some(0))
    );
    assert!(v["max_pos_err_m"].as_f64().expect("max") < 1e-9, "{v}");
}

#[test]
fn json_prints_the_summary_keys() {
    let v = json(&ok(&["sim", "hover", "--plant", "ideal", "--json"]));
    for k in [
        "scenario",
        "controller",
        "steps",
        "rmse_pos_m",
        "rmse_pos_settled_m",
        "max_pos_err_m",
        "final_pos_err_m",
        "solve_us",
        "prepare_us_median",
        "feedback_us_median",
        "qp_iters_mean",
        "qp_iters_max",
        "failures",
        "qp_not_converged",
        "first_step_us",
        "settled_from_s",
        "crashed",
        "crash_t_s",
        "crash_reason",
        "config",
        "status_counts",
        "qp_fallback_counts",
    ] {
        assert!(v.get(k).is_some(), "missing {k}: {v}");
    }
    // Every step is counted once under its status.
    let counted: u64 = v["status_counts"]
        .as_object()
        .expect("status_counts is an object")
        .values()
        .map(|n| n.as_u64().expect("a count"))
        .sum();
    assert_eq!(counted, 200, "{v}");
    assert!(v["qp_fallback_counts"].is_object(), "{v}");
    for k in ["median", "mean", "p99", "max"] {
        assert!(v["solve_us"][k].is_number(), "solve_us.{k}");
    }
    for k in [
        "N",
        "tf",
        "dt",
        "control_period_s",
        "reference",
        "integrator_stages",
        "integrator_steps",
        "warm_start",
        "vehicle",
        "qp_tol",
        "plant",
    ] {
        assert!(v["config"].get(k).is_some(), "missing config.{k}");
    }
    assert_eq!(v["steps"], 200);
    assert_eq!(v["crashed"], false);
    assert!(
        v["crash_t_s"].is_null() && v["crash_reason"].is_null(),
        "{v}"
    );
    assert!(
        v["config"]["plant"]
            .as_str()
            .is_some_and(|p| p.starts_with("reference (rate model")),
        "{v}"
    );
    let b = json(&ok(&["bench", "--reps", "1", "--json"]));
    for k in [
        "reps",
        "acados_median_us",
        "speedup_vs_acados",
        "acados_helix_rmse_m",
        "step_best_us",
    ] {
        assert!(b.get(k).is_some(), "bench lacks {k}");
    }
    // With one repetition each step's best is its only time.
    let (best, pooled) = (&b["step_best_us"], &b["solve_us"]);
    for k in ["median", "p99", "max"] {
        assert_eq!(best[k], pooled[k], "step_best_us.{k} with --reps 1");
    }
    // bench is the reference problem exactly: plain reference, unshifted warm start, and the
    // helix RMSE within 1 % of acados' 0.01423 m.
    assert_eq!(b["config"]["reference"], "plain");
    assert_eq!(b["config"]["warm_start"], "keep");
    let rmse = b["rmse_pos_m"].as_f64().expect("rmse");
    assert!((rmse / 0.01423 - 1.0).abs() < 0.01, "{rmse}");
    // Like with like: over acados' 201 points (the control instants and the final state) the
    // RMSE is acados' to the 4 digits BENCHMARK.md gives (measured 0.0142284 m).
    assert_eq!(b["rmse_points_like_acados"], 201);
    let like = b["rmse_pos_like_acados_m"]
        .as_f64()
        .expect("rmse like acados");
    assert!((like - 0.01423).abs() < 5e-6, "{like}");
    assert!(
        b["acados_source"]
            .as_str()
            .is_some_and(|s| s.contains("quoted from BENCHMARK.md") && s.contains("not run here")),
        "{b}"
    );
}

#[test]
fn flat_reference_reduces_the_settled_error_on_the_fast_helix() {
    let settled = |reference: &str| {
        let v = json(&ok(&[
            "sim",
            "helix-fast",
            "--plant",
            "ideal",
            "--reference",
            reference,
            "--json",
        ]));
        assert_eq!(v["failures"], 0);
        v["rmse_pos_settled_m"].as_f64().expect("settled")
    };
    // Measured (default preset, shifted warm start): plain 4.00e-3 m, flat 1.43e-4 m.
    let (plain, flat) = (settled("plain"), settled("flat"));
    assert!(flat * 10.0 < plain, "flat {flat} vs plain {plain}");
}

#[test]
fn scenario_list_names_every_scenario() {
    let list = ok(&["scenarios"]);
    assert_eq!(ok(&["sim", "--list"]), list);
    for n in nanompc_sim::scenario::NAMES {
        assert!(list.contains(n), "{n}");
    }
    assert!(list.contains("PATH.csv") && list.contains("paper"));
}

#[test]
fn paper_runs_the_four_experiments_and_writes_the_table() {
    let dir = tmp("paper");
    let text = ok(&["paper", "--out", s(&dir)]);
    for n in ["hover", "steps", "takeoff-cruise-land", "helix"] {
        assert!(text.contains(&format!("| {n} |")), "{text}");
        assert!(dir.join(n).join("report.md").exists(), "{n}");
        assert!(dir.join(n).join("config.toml").exists(), "{n}");
    }
    check_plots(&dir.join("helix"));
    let md = std::fs::read_to_string(dir.join("paper.md")).expect("paper.md");
    for want in [
        "0.102680",
        "0.493765",
        "0.090456",
        "0.428610",
        "15.872080 (a)",
        "9.685260 (a)",
        "3.206390",
        "5.970950",
    ] {
        assert!(md.contains(want), "paper.md lacks {want}");
    }
    assert!(md.contains("the average exceeds the maximum"));
    let rows = json(&ok(&["paper", "--json"]));
    let rows = rows.as_array().expect("array");
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r["failures"] == 0));
    // The paper preset's helix is the reference helix on the 42 g vehicle: measured settled
    // RMSE 2.29e-4 m.
    assert!(rows[3]["rmse_pos_settled_m"].as_f64().expect("settled") < 4e-4);
}

#[test]
fn binary_prints_no_progress_bar_when_not_on_a_terminal() {
    let o = Command::new(env!("CARGO_BIN_EXE_nanompc"))
        .args(["sim", "helix", "--plant", "ideal", "--duration", "2"])
        .output()
        .expect("spawn");
    assert!(o.status.success());
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("control steps          20"));
}

#[test]
fn sim_flies_the_realistic_plant_by_default() {
    let v = json(&ok(&["sim", "hover", "--json"]));
    let plant = v["config"]["plant"].as_str().expect("plant");
    assert!(plant.starts_with("realistic"), "{plant}");
    assert_eq!(v["config"]["vehicle"], "cf21");
    assert_eq!(v["crashed"], false);
    assert!(
        v["crash_t_s"].is_null() && v["crash_reason"].is_null(),
        "{v}"
    );
    // 20 s of hover plus the 3 s take-off at 100 Hz.
    assert_eq!(v["steps"], 2300);
    // Measured 1.35 mm settled (seed 1; 1.13 to 1.40 mm over seeds 1 to 8): bound 2.5 mm, 1.8x
    // the largest.
    assert!(
        v["rmse_pos_settled_m"].as_f64().expect("settled") < 0.0025,
        "{v}"
    );
    let text = ok(&["sim", "hover"]);
    assert!(text.contains("crashed                no"), "{text}");
    // The ideal plant's controller flags are refused on the realistic plant, not ignored.
    let e = err(&["sim", "hover", "--horizon", "12"]);
    assert!(
        e.contains("--horizon") && e.contains("--plant ideal"),
        "{e}"
    );
    // The reference preset stays on the reference problem's plant.
    let v = json(&ok(&["sim", "hover", "--preset", "reference", "--json"]));
    let plant = v["config"]["plant"].as_str().expect("plant");
    assert!(plant.starts_with("reference (rate model"), "{plant}");
}

#[test]
fn compare_prints_the_three_controllers() {
    let dir = tmp("compare");
    let v = json(&ok(&["compare", "hover", "--json", "--out", s(&dir)]));
    for c in ["nmpc", "pid", "geometric"] {
        for k in [
            "rmse_pos_m",
            "max_pos_err_m",
            "crashed",
            "crash_t_s",
            "solve_us",
        ] {
            assert!(v[c].get(k).is_some(), "{c}.{k}: {v}");
        }
        assert_eq!(v[c]["crashed"], false, "{c}");
        assert!(dir.join(c).join("log.csv").exists(), "{c}");
    }
    let saved = std::fs::read_to_string(dir.join("compare.json")).expect("compare.json");
    assert_eq!(json(&saved)["nmpc"]["steps"], v["nmpc"]["steps"]);
    for f in ["trajectory_3d.svg", "position.svg", "position.png"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let text = ok(&["compare", "hover"]);
    for c in ["nmpc", "pid", "geometric"] {
        assert!(text.contains(&format!("\n{c} ")), "{text}");
    }
}

#[test]
fn sharded_sweep_merges_to_the_unsharded_one() {
    let dir = tmp("sweep");
    let p = |n: &str| dir.join(n);
    let full = ok(&[
        "sweep",
        "hover",
        "--runs",
        "6",
        "--seed",
        "3",
        "--out",
        s(&p("full.csv")),
    ]);
    assert!(
        full.contains("success") && full.contains("wrote 18 rows"),
        "{full}"
    );
    assert!(full.contains("settled RMSE < 0.05 m"), "{full}");
    for (i, f) in [("0/2", "a.csv"), ("1/2", "b.csv")] {
        ok(&[
            "sweep",
            "hover",
            "--runs",
            "6",
            "--seed",
            "3",
            "--shard",
            i,
            "--out",
            s(&p(f)),
        ]);
    }
    let v = json(&ok(&[
        "sweep-merge",
        s(&p("b.csv")),
        s(&p("a.csv")),
        "--out",
        s(&p("merged.csv")),
        "--json",
    ]));
    let read = |n: &str| std::fs::read_to_string(p(n)).expect(n);
    assert_eq!(read("merged.csv"), read("full.csv"));
    // The NMPC holds the hover within millimetres (settled RMSE median 2.6 mm, 19x below the
    // 5 cm bound): all 6 draws tracked, and each CSV row says so.
    assert_eq!(
        (
            v["nmpc"]["tracked"].clone(),
            v["nmpc"]["success_rate"].clone()
        ),
        (6.into(), 1.0.into()),
        "{v}"
    );
    let nmpc_rows: Vec<String> = read("full.csv")
        .lines()
        .filter(|l| l.contains(",nmpc,"))
        .map(str::to_string)
        .collect();
    assert_eq!(nmpc_rows.len(), 6);
    assert!(
        nmpc_rows.iter().all(|l| l.contains(",false,tracked,")),
        "{nmpc_rows:?}"
    );
    assert_eq!(read("full.csv").lines().count(), 19);
    for c in ["nmpc", "pid", "geometric"] {
        assert_eq!(v[c]["runs"], 6, "{v}");
        for k in ["crashes", "tracked", "degraded", "success_rate"] {
            assert!(v[c][k].is_number(), "{c}.{k}");
        }
        let n = |k: &str| v[c][k].as_u64().unwrap();
        assert_eq!(n("crashes") + n("tracked") + n("degraded"), 6, "{v}");
        assert_eq!(v[c]["tracked_below_m"], 0.05);
        for k in ["median", "p95", "max"] {
            assert!(v[c]["rmse_pos_m"][k].is_number(), "{c}.rmse_pos_m.{k}");
        }
    }
    let e = err(&["sweep", "hover", "--runs", "2", "--shard", "2/2"]);
    assert!(e.contains("shard"), "{e}");
}
