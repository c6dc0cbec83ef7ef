//! Every bad input of the table is refused before any work, with a message that names where and
//! what is allowed; inputs that are fine at any size run; a crash has its own exit status. Each
//! row runs the built binary (after the commands that set it up) and checks its exit status and
//! the key parts of its output.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

/// One row: commands run first (each must succeed), the command, its exit status, what stderr
/// and stdout must contain (and stdout must not), and files that must not exist afterwards.
struct Row {
    input: &'static str,
    before: Vec<Vec<String>>,
    args: Vec<String>,
    status: i32,
    stderr: Vec<&'static str>,
    stdout: Vec<&'static str>,
    not_stdout: Vec<&'static str>,
    absent: Vec<PathBuf>,
}

impl Row {
    fn new(input: &'static str, args: &[&str], status: i32) -> Self {
        Self {
            input,
            before: Vec::new(),
            args: args.iter().map(|a| a.to_string()).collect(),
            status,
            stderr: Vec::new(),
            stdout: Vec::new(),
            not_stdout: Vec::new(),
            absent: Vec::new(),
        }
    }
    fn err(mut self, parts: &[&'static str]) -> Self {
        self.stderr.extend(parts);
        self
    }
    fn out(mut self, parts: &[&'static str]) -> Self {
        self.stdout.extend(parts);
        self
    }
    fn not_out(mut self, parts: &[&'static str]) -> Self {
        self.not_stdout.extend(parts);
        self
    }
    fn after(mut self, cmds: &[&[&str]]) -> Self {
        self.before.extend(
            cmds.iter()
                .map(|c| c.iter().map(|a| a.to_string()).collect()),
        );
        self
    }
    fn absent(mut self, files: &[PathBuf]) -> Self {
        self.absent.extend_from_slice(files);
        self
    }
}

/// Runs the binary in `dir`: (exit status, stdout, stderr).
fn run(dir: &Path, args: &[String]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nanompc"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("spawn nanompc");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A uav_trajectories row: `duration`, then x, y, z, yaw coefficients (8 each, zero-filled).
fn uav_row(duration: &str, x: &[&str], z0: &str) -> String {
    let mut cells = vec![duration.to_string()];
    for axis in 0..4 {
        for k in 0..8 {
            let c = match (axis, k) {
                (0, k) if k < x.len() => x[k],
                (2, 0) => z0,
                _ => "0",
            };
            cells.push(c.to_string());
        }
    }
    cells.join(",")
}

fn uav_file(rows: &[String]) -> String {
    let mut h = String::from("Duration");
    for a in ["x", "y", "z", "yaw"] {
        for k in 0..8 {
            h.push_str(&format!(",{a}^{k}"));
        }
    }
    format!("{h}\n{}\n", rows.join("\n"))
}

/// `n` waypoints one second apart, x alternating 0, 0.5, 1 m at 1 m height; `bad` replaces the
/// x cell of the second data row (line 3).
fn waypoints(n: usize, bad: Option<&str>) -> String {
    let mut s = String::from("t,x,y,z\n");
    for i in 0..n {
        let x = match (i, bad) {
            (1, Some(b)) => b.to_string(),
            _ => format!("{}", (i % 3) as f64 * 0.5),
        };
        s.push_str(&format!("{i},{x},0,1\n"));
    }
    s
}

fn files(dir: &Path) {
    let w = |name: &str, text: String| std::fs::write(dir.join(name), text).expect(name);
    w("far.csv", "t,x,y,z\n0,0,0,1\n1e6,1,0,1\n".into());
    w("long.csv", "t,x,y,z\n0,0,0,1\n5000,1,0,1\n".into());
    w("uav_long.csv", uav_file(&[uav_row("1e6", &[], "1")]));
    w(
        "uav_sum.csv",
        uav_file(&[uav_row("3000", &[], "1"), uav_row("1e308", &[], "1")]),
    );
    w("huge.csv", "t,x,y,z\n0,0,0,1\n2,1e300,0,1\n".into());
    w(
        "coef.csv",
        uav_file(&[uav_row("2", &["0", "1e12", "1e20", "1e38"], "1")]),
    );
    w("large.csv", waypoints(40, Some("1e300")));
    w("many.csv", waypoints(40, None));
    let pieces: Vec<String> = (0..70).map(|_| uav_row("0.5", &[], "1")).collect();
    w("pieces.csv", uav_file(&pieces));
    w("below.csv", "t,x,y,z\n0,0,0,1\n3,0,0,-5\n".into());
    w("fast.toml", "[horizon]\nn = 400\ntf_s = 0.001\n".into());
    w(
        "low.toml",
        "[scenario]\nname = \"hover\"\n[scenario.hover]\npos = [0.0, 0.0, -5.0]\n".into(),
    );
}

fn table(dir: &Path) -> Vec<Row> {
    let p = |n: &str| dir.join(n);
    let sweep = |shard: &str, runs: &str, seed: &str, scenario: &str, out: &str| -> Vec<String> {
        [
            "sweep", scenario, "--runs", runs, "--seed", seed, "--shard", shard, "--out", out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let sweeps: Vec<Vec<String>> = vec![
        sweep("0/2", "2", "3", "hover", "a.csv"),
        sweep("1/2", "2", "3", "hover", "b.csv"),
        sweep("1/2", "2", "4", "hover", "seed4.csv"),
        sweep("1/2", "2", "3", "steps", "steps.csv"),
        sweep("1/2", "3", "3", "hover", "runs3.csv"),
        sweep("1/3", "2", "3", "hover", "count3.csv"),
    ];
    let with_sweeps = |r: Row| Row {
        before: sweeps.clone(),
        ..r
    };
    vec![
        // Lengths: a waypoint file of t = 0 and 1e6, a uav_trajectories piece of 1e6 s, piece
        // durations whose sum overflows, a 5000 s file: refused where the time is written.
        Row::new("waypoint t = 1e6 s", &["sim", "far.csv"], 1)
            .err(&["far.csv:3:1 (column 1 `t`)", "1000000 s is out of range: allowed [0, 3600] s"]),
        Row::new("uav_trajectories Duration 1e6 s", &["sim", "uav_long.csv"], 1)
            .err(&["uav_long.csv:2:1 (column 1 `Duration`)", "t = 1000000 s: allowed at most 3600 s"]),
        Row::new("piece durations whose sum overflows", &["sim", "uav_sum.csv"], 1)
            .err(&["uav_sum.csv:3:1", "t = 1e308 s: allowed at most 3600 s"]),
        Row::new("a 5000 s waypoint file", &["sim", "long.csv", "--plant", "ideal"], 1)
            .err(&["long.csv:3:1", "5000 s is out of range: allowed [0, 3600] s"]),
        // The control rate N / tf.
        Row::new("--tf 1e-9", &["sim", "--plant", "ideal", "--tf", "1e-9"], 1).err(&[
            "--tf (horizon.tf_s): N / tf = 10 / 1e-9 s = 1e10 Hz",
            "allowed [0.1, 1000] Hz",
        ]),
        Row::new("--tf 0.0001", &["sim", "--plant", "ideal", "--tf", "0.0001"], 1)
            .err(&["= 100000 Hz", "allowed [0.1, 1000] Hz"]),
        Row::new("config n = 400, tf_s = 0.001", &["config", "fast.toml"], 1)
            .err(&["fast.toml:3:1: horizon.tf_s: N / tf = 400 / 0.001 s = 400000 Hz", "[0.1, 1000] Hz"]),
        // What a quadrotor can fly.
        Row::new("a waypoint at 1e300", &["sim", "huge.csv"], 1)
            .err(&["huge.csv:3:2 (column 2 `x`)", "1e300 m is out of range: allowed [-1000, 1000] m"]),
        Row::new("coefficients 1e12 to 1e38", &["sim", "coef.csv"], 1).err(&[
            "coef.csv:2:3 (column 3 `x^1`)",
            "speed 1e12 m/s at t = 0 s: allowed at most 20 m/s",
        ]),
        Row::new("a bad cell at line 3, column 2 of a large file", &["sim", "large.csv"], 1)
            .err(&["large.csv:3:2 (column 2 `x`)", "1e300 m"]),
        // The floor.
        Row::new("z = -5 on the realistic plant", &["sim", "below.csv"], 1).err(&[
            "below.csv:3:4 (column 4 `z`)",
            "z = -5 m at t = 3 s, below the floor z = 0 m (the ground the realistic plant stands on)",
        ]),
        Row::new(
            "z = -5 with the NMPC's floor on",
            &["sim", "below.csv", "--plant", "ideal", "--constraints", "on"],
            1,
        )
        .err(&["below.csv:3:4", "constraints.z_min_m"]),
        Row::new(
            "z = -5 on the ideal plant without a floor",
            &["sim", "below.csv", "--plant", "ideal", "--json"],
            0,
        )
        .out(&["\"steps\":50"]),
        Row::new("a named scenario below the ground", &["sim", "--config", "low.toml"], 1)
            .err(&["scenario.hover: the reference of `hover` reaches z = -5 m at t = 0 s, below the floor z = 0 m"]),
        // Outputs checked before any work (an hour of flight, a million draws otherwise).
        Row::new(
            "sim --out /proc/x",
            &["sim", "hover", "--duration", "3600", "--out", "/proc/nanompc-x"],
            1,
        )
        .err(&["/proc/nanompc-x: cannot create directory"]),
        Row::new(
            "sweep --out /proc/x",
            &["sweep", "hover", "--runs", "1000000", "--out", "/proc/nanompc-x.csv"],
            1,
        )
        .err(&["/proc/nanompc-x.csv"]),
        Row::new(
            "--out D --no-plots into a used folder",
            &["sim", "hover", "--plant", "ideal", "--duration", "1", "--out", "used", "--no-plots"],
            0,
        )
        .after(&[&["sim", "hover", "--plant", "ideal", "--duration", "2", "--out", "used"]])
        .out(&["wrote                  3 files to used/: log.csv, summary.json, config.toml"])
        .not_out(&["report"])
        .absent(&[
            p("used/report.md"),
            p("used/flight.gif"),
            p("used/position.svg"),
            p("used/position.png"),
        ]),
        // Sweeps.
        Row::new("sweep --runs 0", &["sweep", "hover", "--runs", "0"], 2)
            .err(&["0 is out of range: allowed 1..=1000000"]),
        Row::new("an empty shard", &["sweep", "hover", "--runs", "2", "--shard", "3/4"], 1)
            .err(&["shard 3/4 holds none of the 2 draws", "use at most 2 shards"]),
        with_sweeps(Row::new("merge: different seeds", &["sweep-merge", "a.csv", "seed4.csv"], 1))
            .err(&["seed4.csv: seed 4, but a.csv has 3"]),
        Row::new("merge: different scenarios", &["sweep-merge", "a.csv", "steps.csv"], 1)
            .err(&["steps.csv: scenario steps, but a.csv has hover"]),
        Row::new("merge: different run counts", &["sweep-merge", "a.csv", "runs3.csv"], 1)
            .err(&["runs3.csv: 3 runs, but a.csv has 2"]),
        Row::new("merge: different shard counts", &["sweep-merge", "a.csv", "count3.csv"], 1)
            .err(&["count3.csv: shard 1/3, but a.csv has 0/2"]),
        Row::new("merge: a missing shard", &["sweep-merge", "a.csv"], 1)
            .err(&["shard 1/2 missing"]),
        Row::new("merge: the same file twice", &["sweep-merge", "a.csv", "a.csv"], 1)
            .err(&["a.csv: shard 0/2 again (also a.csv)"]),
        Row::new("merge: the shards of one sweep", &["sweep-merge", "b.csv", "a.csv", "--json"], 0)
            .out(&["\"nmpc\":{\"runs\":2,"]),
        // Negative numbers get their range.
        Row::new("--horizon -1", &["sim", "--plant", "ideal", "--horizon", "-1"], 2)
            .err(&["'--horizon <N>': -1 is out of range: allowed 1..=400"]),
        Row::new("--tf -1", &["sim", "--plant", "ideal", "--tf", "-1"], 1)
            .err(&["--tf (horizon.tf_s): -1 is out of range: allowed (0, 60] s"]),
        Row::new("--mass -1", &["sim", "--plant", "ideal", "--mass", "-1"], 1)
            .err(&["--mass (vehicle.mass_kg): -1 is out of range: allowed (0, 10] kg"]),
        // Any length on the host.
        Row::new("40 waypoints", &["sim", "many.csv", "--plant", "ideal", "--json"], 0)
            .out(&["\"steps\":410", "\"failures\":0"]),
        Row::new("70 polynomial pieces", &["sim", "pieces.csv", "--plant", "ideal", "--json"], 0)
            .out(&["\"steps\":370", "\"failures\":0"]),
        // Unknown scenarios list the names.
        Row::new("compare nosuch", &["compare", "nosuch"], 1)
            .err(&["unknown scenario `nosuch`: allowed hover, steps, takeoff-cruise-land, helix"]),
        Row::new("sweep file.csv", &["sweep", "file.csv", "--runs", "1"], 1)
            .err(&["unknown scenario `file.csv`: allowed hover", "corridor"]),
        // A crash is not an error, and not a success either.
        Row::new("a run whose vehicle crashed", &["sim", "pillar", "--constraints", "off"], 3)
            .out(&["crashed                yes"])
            .err(&["a vehicle crashed (exit status 3)"]),
    ]
}

#[test]
fn every_bad_input_is_refused_before_any_work() {
    let dir = common::tmp_in("table", "rows");
    files(&dir);
    let mut failures = Vec::new();
    for row in table(&dir) {
        for cmd in &row.before {
            let (code, _, stderr) = run(&dir, cmd);
            assert_eq!(code, 0, "{}: setup {cmd:?}: {stderr}", row.input);
        }
        let (code, stdout, stderr) = run(&dir, &row.args);
        let mut bad = Vec::new();
        if code != row.status {
            bad.push(format!("exit status {code}, expected {}", row.status));
        }
        bad.extend(
            row.stderr
                .iter()
                .filter(|w| !stderr.contains(**w))
                .map(|w| format!("stderr lacks `{w}`")),
        );
        bad.extend(
            row.stdout
                .iter()
                .filter(|w| !stdout.contains(**w))
                .map(|w| format!("stdout lacks `{w}`")),
        );
        bad.extend(
            row.not_stdout
                .iter()
                .filter(|w| stdout.contains(**w))
                .map(|w| format!("stdout has `{w}`")),
        );
        bad.extend(
            row.absent
                .iter()
                .filter(|f| f.exists())
                .map(|f| format!("{} was left", f.display())),
        );
        if row.status != 0 && row.status != 3 && !stdout.is_empty() {
            bad.push("stdout is not empty".into());
        }
        if !bad.is_empty() {
            failures.push(format!(
                "{} ({:?}):\n  {}\n  stderr: {stderr}  stdout: {stdout}",
                row.input,
                row.args,
                bad.join("\n  ")
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
