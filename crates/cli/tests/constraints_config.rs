//! `[constraints]`, `[obstacles]`, `--constraints` and `--obstacles`: defaults, errors that name
//! file, line, key and range, the obstacle source, the round trip of a written config.toml, and
//! the flights they change (the unconstrained baseline hits the pillar; the default clears it).

use clap::Parser;
use nanompc::config::{
    ConfigFile, ConstraintsArg, ObstacleSourceArg, Overrides, RunSpec, ScenarioSpec,
};
use nanompc::{Cli, CliError, Cmd};
use nanompc_sim::nmpc::ConstraintConfig;
use nanompc_sim::obstacle_plant::ObstacleSource;
use std::path::{Path, PathBuf};

mod common;
use common::{err, json, ok, s};

/// A fresh temporary folder for one test.
fn tmp(name: &str) -> PathBuf {
    common::tmp_in("constraints", name)
}

/// The resolved configuration of `nanompc sim ARGS...` (parsed as the command line does).
fn sim_spec(args: &[&str]) -> Result<RunSpec, CliError> {
    let mut all = vec!["nanompc", "sim"];
    all.extend_from_slice(args);
    let cli = Cli::try_parse_from(all).map_err(|e| CliError::msg(e.to_string()))?;
    match &cli.command {
        Cmd::Sim(a) => a.spec(),
        other => panic!("not sim: {other:?}"),
    }
}

/// The constraints `spec` gives the NMPC in its scenario.
fn constraints_of(spec: &RunSpec) -> Option<ConstraintConfig> {
    let sc = spec.build_scenario().expect("scenario");
    spec.constraints_for(&sc)
}

#[test]
fn defaults_are_auto_with_the_obstacle_set_and_the_ranger() {
    let spec = RunSpec::resolve(None, &Overrides::default()).expect("default");
    assert_eq!(spec.constraints.enabled, ConstraintsArg::Auto);
    assert_eq!(spec.constraints.config(), ConstraintConfig::obstacles());
    let c = &spec.constraints;
    assert!(c.floor && c.speed_limit && c.tilt_limit);
    assert_eq!(
        [
            c.z_min_m,
            c.v_max_m_s,
            c.tilt_max_deg,
            c.margin_m,
            c.reach_m,
            c.l1,
            c.l2
        ],
        [0.0, 2.0, 45.0, 0.15, 3.0, 200.0, 500.0]
    );
    assert_eq!(spec.obstacles.source, ObstacleSourceArg::Ranger);
    assert_eq!(spec.obstacle_source(), ObstacleSource::ranger());
    // Auto: on exactly for the scenarios with a world.
    for name in nanompc_sim::scenario::NAMES {
        let spec = sim_spec(&[name]).expect(name);
        assert_eq!(constraints_of(&spec), None, "{name}");
    }
    for name in nanompc_sim::scenario::OBSTACLE_NAMES {
        let spec = sim_spec(&[name]).expect(name);
        assert_eq!(
            constraints_of(&spec),
            Some(ConstraintConfig::obstacles()),
            "{name}"
        );
    }
    // Every preset has the same defaults.
    for p in nanompc::config::PRESETS {
        let spec = sim_spec(&["--preset", p]).expect(p);
        assert_eq!(spec.constraints.enabled, ConstraintsArg::Auto, "{p}");
        assert_eq!(
            spec.constraints.config(),
            ConstraintConfig::obstacles(),
            "{p}"
        );
        assert_eq!(spec.obstacles.source, ObstacleSourceArg::Ranger, "{p}");
    }
}

#[test]
fn constraints_flag_forces_them_on_or_off() {
    let on = sim_spec(&["helix", "--constraints", "on"]).expect("on");
    assert_eq!(on.constraints.enabled, ConstraintsArg::On);
    assert_eq!(constraints_of(&on), Some(ConstraintConfig::obstacles()));
    let off = sim_spec(&["pillar", "--constraints", "off"]).expect("off");
    assert_eq!(off.constraints.enabled, ConstraintsArg::Off);
    assert_eq!(constraints_of(&off), None);
    let e = sim_spec(&["--constraints", "maybe"]).expect_err("bad value");
    let e = e.to_string();
    assert!(
        e.contains("maybe") && e.contains("auto") && e.contains("off"),
        "{e}"
    );
}

#[test]
fn help_lists_the_two_flags() {
    let e = err(&["sim", "--help"]);
    for needle in [
        "--constraints <MODE>",
        "soft path constraints",
        "--obstacles <SOURCE>",
        "obstacle estimates",
    ] {
        assert!(e.contains(needle), "{needle}:\n{e}");
    }
}

#[test]
fn bad_constraint_values_name_file_line_key_and_range() {
    let dir = tmp("bad");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        p
    };
    let f = write("margin.toml", "[constraints]\nmargin_m = -1\n");
    let e = err(&["sim", "pillar", "--config", s(&f)]);
    assert!(e.contains("margin.toml:2:1: constraints.margin_m"), "{e}");
    assert!(e.contains("-1 is out of range: allowed [0, inf) m"), "{e}");
    let f = write(
        "tilt.toml",
        "# limits\n[constraints]\nenabled = \"on\"\n  tilt_max_deg = 180.0\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("tilt.toml:4:3: constraints.tilt_max_deg"), "{e}");
    assert!(e.contains("allowed (0, 180) deg"), "{e}");
    let f = write("speed.toml", "[constraints]\nv_max_m_s = 0.0\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("speed.toml:2:1: constraints.v_max_m_s"), "{e}");
    assert!(e.contains("allowed (0, inf) m/s"), "{e}");
    let f = write("reach.toml", "[constraints]\nreach_m = 0\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("reach.toml:2:1: constraints.reach_m"), "{e}");
    let f = write("weights.toml", "[constraints]\nl1 = 0.0\nl2 = 0.0\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("weights.toml:3:1: constraints.l2"), "{e}");
    assert!(e.contains("not both 0"), "{e}");
    let f = write("neg.toml", "[constraints]\nl1 = -2.5\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("neg.toml:2:1: constraints.l1"), "{e}");
    assert!(e.contains("allowed [0, inf)"), "{e}");
    let f = write(
        "unknown.toml",
        "[constraints]\nfloor = true\nz_max_m = 2.0\n",
    );
    let e = err(&["sim", "--config", s(&f)]);
    assert!(
        e.contains("unknown.toml:3:1") && e.contains("z_max_m"),
        "{e}"
    );
    assert!(e.contains("[constraints]"), "{e}");
    let f = write("mode.toml", "[constraints]\nenabled = true\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("mode.toml:2:"), "{e}");
    let f = write("source.toml", "[obstacles]\nsource = \"lidar\"\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(
        e.contains("source.toml:2:") && e.contains("ranger") && e.contains("truth"),
        "{e}"
    );
    let f = write("obst.toml", "[obstacles]\nsource = \"truth\"\nseed = 3\n");
    let e = err(&["sim", "--config", s(&f)]);
    assert!(e.contains("obst.toml:3:1") && e.contains("seed"), "{e}");
}

#[test]
fn obstacle_source_from_the_flag_and_the_file() {
    let spec = sim_spec(&["pillar", "--obstacles", "truth"]).expect("flag");
    assert_eq!(spec.obstacles.source, ObstacleSourceArg::Truth);
    assert_eq!(spec.obstacle_source(), ObstacleSource::Truth);
    let spec = sim_spec(&["pillar", "--obstacles", "ranger"]).expect("flag");
    assert_eq!(spec.obstacle_source(), ObstacleSource::ranger());

    let dir = tmp("source");
    let f = dir.join("truth.toml");
    std::fs::write(&f, "[obstacles]\nsource = \"truth\"\n").expect("write");
    let spec = sim_spec(&["pillar", "--config", s(&f)]).expect("file");
    assert_eq!(spec.obstacle_source(), ObstacleSource::Truth);
    // The command line overrides the file.
    let spec = sim_spec(&["pillar", "--config", s(&f), "--obstacles", "ranger"]).expect("both");
    assert_eq!(spec.obstacle_source(), ObstacleSource::ranger());
}

const CUSTOM: &str = "\
[constraints]
enabled = \"on\"
floor = false
z_min_m = 0.25
speed_limit = true
v_max_m_s = 1.5
tilt_limit = true
tilt_max_deg = 30.0
margin_m = 0.2
reach_m = 2.5
l1 = 100.0
l2 = 300.0
[obstacles]
source = \"truth\"
";

#[test]
fn written_config_round_trips_custom_constraints() {
    let dir = tmp("round-trip");
    let f = dir.join("custom.toml");
    std::fs::write(&f, CUSTOM).expect("write");
    let out = dir.join("out");
    let args = [
        "pillar",
        "--plant",
        "ideal",
        "--duration",
        "2",
        "--config",
        s(&f),
    ];
    let mut run = vec!["sim"];
    run.extend_from_slice(&args);
    run.extend_from_slice(&["--out", s(&out), "--no-plots", "--json"]);
    let summary = json(&ok(&run));
    assert!(
        summary["min_obstacle_dist_m"].as_f64().is_some(),
        "{summary}"
    );

    // What the run resolved, with the scenario's defaults recorded.
    let mut spec = sim_spec(&args).expect("custom");
    let sc = spec.build_scenario().expect("scenario");
    spec.record(&sc);
    let c = &spec.constraints;
    assert_eq!(c.enabled, ConstraintsArg::On);
    assert!(!c.floor && c.speed_limit && c.tilt_limit);
    assert_eq!(
        spec.constraints_for(&sc),
        Some(ConstraintConfig {
            z_min_m: None,
            v_max_m_s: Some(1.5),
            tilt_max_deg: Some(30.0),
            margin_m: 0.2,
            reach_m: 2.5,
            l1: 100.0,
            l2: 300.0,
        })
    );
    assert_eq!(c.z_min_m, 0.25, "an unused value is kept");
    assert_eq!(spec.obstacle_source(), ObstacleSource::Truth);

    // config.toml holds every value explicitly and reads back to the same run.
    let text = std::fs::read_to_string(out.join("config.toml")).expect("config.toml");
    for line in [
        "enabled = \"on\"",
        "floor = false",
        "z_min_m = 0.25",
        "v_max_m_s = 1.5",
        "tilt_max_deg = 30.0",
        "margin_m = 0.2",
        "reach_m = 2.5",
        "l1 = 100.0",
        "l2 = 300.0",
        "source = \"truth\"",
    ] {
        assert!(text.contains(line), "{line}:\n{text}");
    }
    let file = ConfigFile::parse(&text, &out.join("config.toml")).expect("parse");
    let back = RunSpec::resolve(Some(&file), &Overrides::default()).expect("resolve");
    assert_eq!(back, spec, "{text}");
    // Over another preset too: every value is explicit.
    let over = RunSpec::resolve(
        Some(&file),
        &Overrides {
            preset: Some("paper".into()),
            ..Overrides::default()
        },
    )
    .expect("resolve over paper");
    assert_eq!(
        (over.constraints, over.obstacles),
        (spec.constraints.clone(), spec.obstacles.clone())
    );
    // And `--config config.toml` flies it again.
    let again = json(&ok(&[
        "sim",
        "--config",
        s(&out.join("config.toml")),
        "--json",
    ]));
    assert_eq!(again["steps"], summary["steps"]);
    assert_eq!(again["min_obstacle_dist_m"], summary["min_obstacle_dist_m"]);

    // The defaults of an obstacle scenario round-trip the same way (`auto` stays `auto`).
    let mut d = RunSpec::resolve(
        None,
        &Overrides {
            scenario: ScenarioSpec::named("crossing"),
            ..Overrides::default()
        },
    )
    .expect("crossing");
    let sc = d.build_scenario().expect("scenario");
    d.record(&sc);
    let text = d.to_toml();
    assert!(text.contains("enabled = \"auto\""), "{text}");
    assert!(text.contains("source = \"ranger\""), "{text}");
    let file = ConfigFile::parse(&text, Path::new("crossing.toml")).expect("parse");
    assert_eq!(
        RunSpec::resolve(Some(&file), &Overrides::default()).expect("resolve"),
        d
    );
}

#[test]
fn without_constraints_the_ideal_plant_hits_the_pillar() {
    let off = json(&ok(&[
        "sim",
        "pillar",
        "--plant",
        "ideal",
        "--constraints",
        "off",
        "--duration",
        "4",
        "--json",
    ]));
    let dist = off["min_obstacle_dist_m"].as_f64().expect("distance");
    let collided = off["crash_reason"].as_str() == Some("collision");
    assert!(collided || dist < 0.0, "{off}");
    assert!(dist < 0.0, "{off}");
    assert_eq!(off["constrained_steps"], 0, "{off}");
    assert_eq!(off["slack_max"].as_f64(), Some(0.0), "{off}");

    let on = json(&ok(&["sim", "pillar", "--plant", "ideal", "--json"]));
    let dist = on["min_obstacle_dist_m"].as_f64().expect("distance");
    assert!(dist > 0.0, "{on}");
    assert_eq!(on["crashed"], false, "{on}");
    assert!(on["constrained_steps"].as_u64().expect("count") > 0, "{on}");

    // The true obstacles are the best case: at least as far as with the deck.
    let truth = json(&ok(&[
        "sim",
        "pillar",
        "--plant",
        "ideal",
        "--obstacles",
        "truth",
        "--json",
    ]));
    let d_truth = truth["min_obstacle_dist_m"].as_f64().expect("distance");
    assert!(d_truth > 0.0, "{truth}");
}

#[test]
fn on_the_realistic_plant_too_off_hits_and_the_default_clears() {
    let off = json(&ok(&["sim", "pillar", "--constraints", "off", "--json"]));
    assert_eq!(off["crash_reason"].as_str(), Some("collision"), "{off}");
    assert_eq!(off["constrained_steps"], 0, "{off}");
    let on = json(&ok(&["sim", "pillar", "--obstacles", "truth", "--json"]));
    assert_eq!(on["crashed"], false, "{on}");
    assert!(
        on["min_obstacle_dist_m"].as_f64().expect("distance") > 0.0,
        "{on}"
    );
}

/// Largest speed and mean speed from `from_s` on of `DIR/log.csv`, m/s.
fn speeds(dir: &Path, from_s: f64) -> (f64, f64) {
    let text = std::fs::read_to_string(dir.join("log.csv")).expect("log.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect(n);
    let (t, vx, vy, vz) = (col("t"), col("vx"), col("vy"), col("vz"));
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for l in lines {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(0.0)).collect();
        let v = (c[vx] * c[vx] + c[vy] * c[vy] + c[vz] * c[vz]).sqrt();
        max = max.max(v);
        if c[t] >= from_s {
            sum += v;
            n += 1;
        }
    }
    (max, sum / n as f64)
}

#[test]
fn forced_constraints_apply_the_limits_without_obstacles() {
    let dir = tmp("speed");
    let f = dir.join("slow.toml");
    std::fs::write(&f, "[constraints]\nenabled = \"on\"\nv_max_m_s = 0.8\n").expect("write");
    let (free_dir, slow_dir) = (dir.join("free"), dir.join("slow"));
    let base = ["sim", "helix", "--plant", "ideal", "--duration", "10"];
    let mut free = base.to_vec();
    free.extend_from_slice(&["--out", s(&free_dir), "--no-plots", "--json"]);
    let free = json(&ok(&free));
    assert_eq!(
        free["min_obstacle_dist_m"],
        serde_json::Value::Null,
        "{free}"
    );
    assert_eq!(free["constrained_steps"], 0, "{free}");
    let mut slow = base.to_vec();
    slow.extend_from_slice(&[
        "--config",
        s(&f),
        "--out",
        s(&slow_dir),
        "--no-plots",
        "--json",
    ]);
    let slow = json(&ok(&slow));
    assert_eq!(
        slow["min_obstacle_dist_m"],
        serde_json::Value::Null,
        "{slow}"
    );
    assert!(
        slow["constrained_steps"].as_u64().expect("count") > 50,
        "{slow}"
    );
    assert!(slow["slack_max"].as_f64().expect("slack") > 0.0, "{slow}");
    // The helix asks for about 1.05 m/s: the limit slows the vehicle down.
    let (_, mean_free) = speeds(&free_dir, 2.0);
    let (_, mean_slow) = speeds(&slow_dir, 2.0);
    assert!(mean_free > 1.0, "free {mean_free}");
    assert!(
        mean_slow < mean_free - 0.05,
        "slow {mean_slow}, free {mean_free}"
    );
}
