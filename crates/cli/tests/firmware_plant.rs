//! The firmware plant's command lines: without a checkout each says how to get one, before any
//! work, and bad arguments are refused first; with a checkout (`CRAZYFLIE_FIRMWARE`), sharded
//! sweeps, `--json` and `compare --out`. (`crates/cfsil/tests/checkout.rs` flies the plant.)

mod common;
use common::{err, json, ok, s, tmp_in};

/// A firmware-plant comparison on a folder that is not a checkout.
const COMPARE_WITHOUT_CHECKOUT: [&str; 6] = [
    "compare",
    "hover",
    "--plant",
    "firmware",
    "--cf-firmware",
    "/nonexistent/fw",
];

/// A firmware-plant sweep of 2 draws on a folder that is not a checkout.
const SWEEP_WITHOUT_CHECKOUT: [&str; 8] = [
    "sweep",
    "hover",
    "--runs",
    "2",
    "--plant",
    "firmware",
    "--cf-firmware",
    "/nonexistent/fw",
];

#[test]
fn the_firmware_plant_without_a_checkout_says_how_to_get_one() {
    // The environment of the test run may name a checkout; these calls name a folder that is
    // not one, which takes precedence.
    for args in [
        &[
            "sim",
            "hover",
            "--plant",
            "firmware",
            "--cf-firmware",
            "/nonexistent/fw",
        ][..],
        &COMPARE_WITHOUT_CHECKOUT,
        &SWEEP_WITHOUT_CHECKOUT,
        &["firmware", "check", "--cf-firmware", "/nonexistent/fw"],
        &[
            "firmware",
            "fly",
            "hover",
            "--cf-firmware",
            "/nonexistent/fw",
        ],
    ] {
        let e = err(args);
        assert!(
            e.contains("/nonexistent/fw (from --cf-firmware) is not a crazyflie-firmware checkout"),
            "{args:?}: {e}"
        );
        assert!(e.contains("git clone --recursive"), "{args:?}: {e}");
    }
    let e = err(&[
        "firmware",
        "fly",
        "hover",
        "--controller",
        "indi",
        "--cf-firmware",
        "/x",
    ]);
    assert!(
        e.contains("--controller indi: one of all, nmpc, oot, pid, mellinger, brescianini, lee"),
        "{e}"
    );
}

/// `--shard` is checked before the checkout is looked for (and the checkout before any work).
#[test]
fn the_firmware_sweeps_shard_is_checked_first() {
    // `nanompc sweep --plant firmware` and `nanompc firmware sweep`.
    let firmware_sweep = [
        "firmware",
        "sweep",
        "hover",
        "--runs",
        "2",
        "--cf-firmware",
        "/nonexistent/fw",
    ];
    for base in [&SWEEP_WITHOUT_CHECKOUT[..], &firmware_sweep] {
        for (shard, want) in [
            ("2/2", "shard '2/2': expected i/n with 0 <= i < n"),
            ("x", "shard 'x': expected i/n"),
            ("0/0", "shard '0/0'"),
            ("3/4", "shard 3/4 holds none of the 2 draws"),
        ] {
            let e = err(&[base, &["--shard", shard]].concat());
            assert!(e.contains(want), "{base:?} {shard}: {e}");
        }
        for extra in [&["--shard", "1/2"][..], &["--json"]] {
            let e = err(&[base, extra].concat());
            assert!(e.contains("is not a crazyflie-firmware checkout"), "{e}");
        }
    }
}

/// `compare --plant firmware --out DIR` checks the folder, then the checkout.
#[test]
fn the_firmware_comparisons_out_is_checked_first() {
    let d = tmp_in("firmware-plant", "out-is-a-file");
    let file = d.join("file");
    std::fs::write(&file, "").unwrap();
    let e = err(&[&COMPARE_WITHOUT_CHECKOUT[..], &["--out", s(&file)]].concat());
    assert!(e.contains(s(&file)), "{e}");
    let e = err(&[&COMPARE_WITHOUT_CHECKOUT[..], &["--out", s(&d.join("cmp"))]].concat());
    assert!(e.contains("is not a crazyflie-firmware checkout"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

fn checkout() -> Option<String> {
    let dir = std::env::var("CRAZYFLIE_FIRMWARE").ok();
    if dir.is_none() {
        eprintln!(
            "CRAZYFLIE_FIRMWARE not set: the checkout's own run is not part of this test run"
        );
    }
    dir
}

/// With a checkout: the two shards of a sweep hold exactly the rows of the unsharded sweep
/// (the same draws, flown the same), and `--json` gives every controller's summary.
#[test]
fn with_a_checkout_the_firmware_sweeps_shards_make_the_whole() {
    let Some(fw) = checkout() else { return };
    let d = tmp_in("firmware-plant", "shards");
    let sweep = [
        "sweep",
        "hover",
        "--runs",
        "3",
        "--plant",
        "firmware",
        "--cf-firmware",
        &fw,
    ];
    let run = |extra: &[&str], file: &str| {
        let out = d.join(file);
        let text = ok(&[&sweep[..], &["--out", s(&out)], extra].concat());
        let csv = std::fs::read_to_string(&out).unwrap();
        (text, csv)
    };
    let (_, whole) = run(&[], "whole.csv");
    let (text, a) = run(&["--shard", "0/2"], "a.csv");
    assert!(text.contains("2 draws of 3 (shard 0/2)"), "{text}");
    let (_, b) = run(&["--shard", "1/2"], "b.csv");
    let rows = |t: &str| t.lines().skip(1).map(str::to_string).collect::<Vec<_>>();
    let mut merged = [rows(&a), rows(&b)].concat();
    // Rows in draw order, then controller order within a draw (the unsharded file's order).
    merged.sort_by_key(|r| r.split(',').next().unwrap().parse::<u64>().unwrap());
    assert_eq!(rows(&whole).len(), 15);
    assert_eq!(merged, rows(&whole));
    let j = json(&ok(&[&sweep[..], &["--json"]].concat()));
    for c in [
        "nmpc (host)",
        "pid (firmware)",
        "mellinger (firmware)",
        "brescianini (firmware)",
        "lee (firmware)",
    ] {
        assert_eq!(j[c]["runs"], 3, "{c}: {j}");
        assert_eq!(j[c]["crashes"], 0, "{c}: {j}");
        assert!(
            j[c]["rmse_pos_m"]["median"].as_f64().unwrap() > 0.0,
            "{c}: {j}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// With a checkout: `compare --plant firmware --out DIR` writes the summaries of the six
/// flyers, their logs and the figures, as on the other plants.
#[test]
fn with_a_checkout_the_firmware_comparison_writes_its_folder() {
    let Some(fw) = checkout() else { return };
    let d = tmp_in("firmware-plant", "compare");
    let out = d.join("cmp");
    let text = ok(&[
        "compare",
        "hover",
        "--plant",
        "firmware",
        "--cf-firmware",
        &fw,
        "--out",
        s(&out),
    ]);
    // compare.json, six logs, and three figures as SVG and PNG.
    assert!(text.contains("wrote 13 files to"), "{text}");
    let j = json(&std::fs::read_to_string(out.join("compare.json")).unwrap());
    for k in [
        "nmpc-host",
        "nmpc-oot",
        "pid",
        "mellinger",
        "brescianini",
        "lee",
    ] {
        assert!(j[k]["rmse_pos_m"].as_f64().unwrap() > 0.0, "{k}: {j}");
        assert_eq!(j[k]["crashed"], false, "{k}: {j}");
        let log = std::fs::read_to_string(out.join(k).join("log.csv")).unwrap();
        // 23 s at 100 Hz, and the header.
        assert!(
            log.lines().count() > 2000,
            "{k}: {} lines",
            log.lines().count()
        );
    }
    for f in [
        "trajectory_3d.svg",
        "trajectory_3d.png",
        "position.svg",
        "position.png",
        "position_error.svg",
        "position_error.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
