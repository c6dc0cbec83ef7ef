//! Trajectory files: the figure-8 fixture, round trips, both formats, and every kind of bad file.
#![cfg(feature = "std")]

mod common;

use common::{assert_close, check_continuous, check_derivatives, smooth_times};
use nanompc_traj::file::{self, FileError, FileErrorKind, FileFormat};
use nanompc_traj::{MAX_PIECES, MAX_WAYPOINTS, PiecewisePoly, Trajectory, Waypoint, min_snap};
use std::f64::consts::PI;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// The figure-8 fixture's waypoints: `x = sin(th)`, `y = sin(2 th) / 2` at 11 phases
/// `th = 2 pi k / 10`, 0.75 s apart (10 pieces, 7.5 s), z = 0 and yaw = 0 (flown relative to
/// the start, like the well-known Crazyswarm figure8.csv).
fn figure8_waypoints() -> Vec<Waypoint> {
    (0..=10)
        .map(|k| {
            let th = 2.0 * PI * k as f64 / 10.0;
            Waypoint {
                t_s: 0.75 * k as f64,
                pos: [th.sin(), 0.5 * (2.0 * th).sin(), 0.0],
                yaw: 0.0,
            }
        })
        .collect()
}

/// `NANOMPC_WRITE_FIXTURES=1 cargo test -p nanompc-traj --test files` rewrites the fixture from
/// the generator (done once; the file is committed). Without it, the test checks that the
/// committed file is what the generator makes.
#[test]
fn figure8_fixture_is_our_minimum_snap_figure8() {
    let path = fixture("figure8.csv");
    let generated = min_snap(&figure8_waypoints()).unwrap();
    if std::env::var_os("NANOMPC_WRITE_FIXTURES").is_some() {
        std::fs::write(&path, generated.to_uav_trajectories_csv()).unwrap();
    }
    let parsed = PiecewisePoly::from_uav_trajectories_csv(&path).unwrap();
    assert_eq!(parsed.len(), 10);
    assert_close("duration", parsed.end_s(), 7.5, 1e-12);
    // Coefficients equal to the generator's to rounding (the file holds exact shortest digits;
    // 1e-9 relative leaves room for a different libm's sin in the waypoints).
    for (a, b) in parsed.pieces().iter().zip(generated.pieces()) {
        assert_close("piece duration", a.duration_s, b.duration_s, 1e-12);
        for (ca, cb) in a.coeffs.iter().flatten().zip(b.coeffs.iter().flatten()) {
            assert_close("coefficient", *ca, *cb, 1e-9 * (1.0 + cb.abs()));
        }
    }
}

#[test]
fn figure8_fixture_evaluates_as_a_figure8() {
    let p = PiecewisePoly::from_uav_trajectories_csv(fixture("figure8.csv")).unwrap();
    // Through the waypoints, at rest at both ends, z and yaw zero, crossing at the centre.
    for w in figure8_waypoints() {
        let s = p.sample(w.t_s);
        assert_close("x", s.pos[0], w.pos[0], 1e-9);
        assert_close("y", s.pos[1], w.pos[1], 1e-9);
        assert_eq!((s.pos[2], s.yaw), (0.0, 0.0));
    }
    for t in [0.0, 7.5] {
        let s = p.sample(t);
        assert!(s.vel.iter().chain(&s.acc).all(|v| v.abs() < 1e-9), "{t}");
    }
    let mid = p.sample(3.75);
    assert!(mid.pos[0].abs() < 1e-12 && mid.pos[1].abs() < 1e-12);
    // The lobes: x reaches about +-1 m, y about +-0.5 m.
    let (mut xmax, mut ymax) = (0.0f64, 0.0f64);
    for i in 0..=750 {
        let s = p.sample(i as f64 * 0.01);
        xmax = xmax.max(s.pos[0].abs());
        ymax = ymax.max(s.pos[1].abs());
    }
    assert!(
        (0.95..1.2).contains(&xmax) && (0.45..0.65).contains(&ymax),
        "{xmax} {ymax}"
    );
    // Continuous up to snap at every join (C6 inside), up to jerk at both ends; derivatives
    // against finite differences between.
    let knots: Vec<f64> = p.knots().collect();
    for &k in &knots {
        let top = if k == 0.0 || (k - 7.5).abs() < 1e-9 {
            3
        } else {
            4
        };
        check_continuous("figure8.csv", &p, k, top);
    }
    for t in smooth_times(-0.5, 8.0, 173, &[0.0, 7.5]) {
        check_derivatives("figure8.csv", &p, t);
    }
}

#[test]
fn uav_trajectories_round_trip_exactly() {
    let text = std::fs::read_to_string(fixture("figure8.csv")).unwrap();
    let a = PiecewisePoly::from_uav_trajectories_str(&text, "figure8.csv").unwrap();
    let written = a.to_uav_trajectories_csv();
    // The fixture was written by the writer, so writing it again gives the same text.
    assert_eq!(written, text);
    let b = PiecewisePoly::from_uav_trajectories_str(&written, "again.csv").unwrap();
    assert_eq!(a.pieces(), b.pieces());
    // All four axes in use, awkward magnitudes included: still bit-exact.
    let w = [
        Waypoint {
            t_s: 0.0,
            pos: [0.0, 0.0, 1.0],
            yaw: 0.0,
        },
        Waypoint {
            t_s: 1.3,
            pos: [1e-7, -2.5, 1.5],
            yaw: 3.0,
        },
        Waypoint {
            t_s: 2.0,
            pos: [1.0, 1.0 / 3.0, 0.5],
            yaw: -1.0,
        },
    ];
    let p = min_snap(&w).unwrap();
    let q =
        PiecewisePoly::from_uav_trajectories_str(&p.to_uav_trajectories_csv(), "w.csv").unwrap();
    assert_eq!(p.pieces(), q.pieces());
    for i in 0..=40 {
        let t = i as f64 * 0.05;
        assert_eq!(p.sample(t), q.sample(t));
    }
}

#[test]
fn header_variants_are_accepted() {
    let text = std::fs::read_to_string(fixture("figure8.csv")).unwrap();
    let reference = PiecewisePoly::from_uav_trajectories_str(&text, "f.csv").unwrap();
    // `# duration,...` lowercase header, CRLF line endings, a comment, trailing commas, blanks.
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_lowercase();
    let mut variant = format!("\r\n# {header}\r\n# a comment\r\n");
    for l in lines {
        variant.push_str(&format!("{l},\r\n\r\n"));
    }
    let p = PiecewisePoly::from_uav_trajectories_str(&variant, "variant.csv").unwrap();
    assert_eq!(p.pieces(), reference.pieces());
    assert_eq!(
        FileFormat::detect(&variant),
        Some(FileFormat::UavTrajectories)
    );
    assert_eq!(FileFormat::detect(&text), Some(FileFormat::UavTrajectories));
    assert_eq!(
        FileFormat::detect("T, x, y, z\n0,0,0,0\n"),
        Some(FileFormat::Waypoints)
    );
    assert_eq!(FileFormat::detect("time,x,y,z\n"), None);
    assert_eq!(FileFormat::detect(""), None);
    assert_eq!(
        FileFormat::of_file(fixture("figure8.csv")),
        Ok(FileFormat::UavTrajectories)
    );
    assert_eq!(
        FileFormat::of_file(fixture("square_waypoints.csv")),
        Ok(FileFormat::Waypoints)
    );
}

#[test]
fn waypoint_files_become_minimum_snap_trajectories() {
    let path = fixture("square_waypoints.csv");
    let p = PiecewisePoly::from_waypoints_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let w = file::parse_waypoints(&text, "square_waypoints.csv").unwrap();
    assert_eq!(w.len(), 6);
    assert_eq!(p.len(), 5);
    for wp in &w {
        let s = p.sample(wp.t_s);
        for i in 0..3 {
            assert_close("through waypoint", s.pos[i], wp.pos[i], 1e-9);
        }
        assert_close("yaw", s.yaw, wp.yaw, 1e-9);
    }
    // `load` tells the formats apart.
    assert_eq!(file::load(&path).unwrap(), p);
    assert_eq!(file::load(fixture("figure8.csv")).unwrap().len(), 10);
    // Without a yaw column, yaw is 0; round trip through the waypoint writer.
    let no_yaw = "t,x,y,z\n0,0,0,1\n2,1,0,1\n";
    let q = file::parse(no_yaw, "two.csv").unwrap();
    assert_eq!(q.sample(1.0).yaw, 0.0);
    assert_close("midpoint", q.sample(1.0).pos[0], 0.5, 1e-12);
    let again = file::parse_waypoints(&file::waypoints_to_csv(&w), "w.csv").unwrap();
    assert_eq!(again, w);
}

/// Parses `text` as either format (by header) and returns the error.
fn error_of(text: &str, name: &str) -> FileError {
    match file::parse(text, name) {
        Ok(_) => panic!("{name}: parsed without error"),
        Err(e) => e,
    }
}

/// Checks an error's fields and that its message names the file, line, column and column name.
fn expect(e: &FileError, file: &str, line: usize, column: usize, column_name: &str) {
    assert_eq!(
        (e.file.as_str(), e.line, e.column, e.column_name.as_str()),
        (file, line, column, column_name),
        "{e}"
    );
    let msg = e.to_string();
    assert!(msg.contains(file), "{msg}");
    assert!(msg.contains(&format!(":{line}:{column} ")), "{msg}");
    assert!(msg.contains(&format!("`{column_name}`")), "{msg}");
}

fn uav_header() -> String {
    let mut h = String::from("Duration");
    for a in ["x", "y", "z", "yaw"] {
        for k in 0..8 {
            h.push_str(&format!(",{a}^{k}"));
        }
    }
    h
}

/// A uav_trajectories row holding `(x, y, z)` for `duration`.
fn hold_row(duration: &str, x: f64, y: f64, z: f64) -> String {
    let mut cells = vec![duration.to_string()];
    for v in [x, y, z, 0.0] {
        cells.push(v.to_string());
        cells.extend(std::iter::repeat_n("0".to_string(), 7));
    }
    cells.join(",")
}

#[test]
fn bad_uav_files_name_file_line_and_column() {
    let h = uav_header();
    let ok = hold_row("1", 0.0, 0.0, 1.0);

    // Missing column in the header (no yaw^7).
    let short_header = h.rsplit_once(',').unwrap().0;
    let e = error_of(&format!("{short_header}\n{ok}\n"), "a.csv");
    expect(&e, "a.csv", 1, 33, "yaw^7");
    assert_eq!(e.kind, FileErrorKind::MissingColumn);

    // A wrong header name.
    let e = error_of(&format!("{}\n{ok}\n", h.replace("y^3", "y3")), "b.csv");
    expect(&e, "b.csv", 1, 13, "y^3");
    assert_eq!(e.kind, FileErrorKind::BadHeader { found: "y3".into() });

    // A row missing its last cells.
    let short_row = ok.split(',').take(20).collect::<Vec<_>>().join(",");
    let e = error_of(&format!("{h}\n{ok}\n{short_row}\n"), "c.csv");
    expect(&e, "c.csv", 3, 21, "z^3");
    assert_eq!(e.kind, FileErrorKind::MissingColumn);

    // Non-numeric cells: text, and a non-finite number.
    let mut cells: Vec<String> = ok.split(',').map(String::from).collect();
    cells[11] = "abc".into();
    let e = error_of(&format!("{h}\n{}\n", cells.join(",")), "d.csv");
    expect(&e, "d.csv", 2, 12, "y^2");
    assert_eq!(e.kind, FileErrorKind::NotANumber { cell: "abc".into() });
    cells[11] = "NaN".into();
    let e = error_of(&format!("{h}\n\n{ok}\n{}\n", cells.join(",")), "d2.csv");
    expect(&e, "d2.csv", 4, 12, "y^2");

    // Non-positive durations.
    let e = error_of(
        &format!("{h}\n{ok}\n{}\n", hold_row("0", 0.0, 0.0, 1.0)),
        "e.csv",
    );
    expect(&e, "e.csv", 3, 1, "Duration");
    assert_eq!(e.kind, FileErrorKind::NonPositiveDuration { value: 0.0 });
    let e = error_of(
        &format!("{h}\n{}\n", hold_row("-0.5", 0.0, 0.0, 1.0)),
        "e2.csv",
    );
    expect(&e, "e2.csv", 2, 1, "Duration");

    // Discontinuous pieces: piece 3 starts 2 cm higher (line 4, column z^0).
    let text = format!("{h}\n{ok}\n{ok}\n{}\n", hold_row("1", 0.0, 0.0, 1.02));
    let e = error_of(&text, "f.csv");
    expect(&e, "f.csv", 4, 18, "z^0");
    match e.kind {
        FileErrorKind::Discontinuous { gap, tolerance } => {
            assert_close("gap", gap, 0.02, 1e-12);
            assert_eq!(tolerance, 1e-3);
        }
        k => panic!("{k:?}"),
    }
    assert!(e.to_string().contains("2.000e-2"), "{e}");
    // A gap below the tolerance is accepted.
    let text = format!("{h}\n{ok}\n{}\n", hold_row("1", 0.0, 0.0, 1.0005));
    assert!(file::parse(&text, "g.csv").is_ok());

    // Too few rows: a header alone (the row was expected on line 2).
    let e = error_of(&format!("{h}\n"), "h.csv");
    expect(&e, "h.csv", 2, 1, "Duration");
    assert_eq!(e.kind, FileErrorKind::TooFewRows { found: 0, min: 1 });

    // More pieces than the fixed capacity: `parse` takes them all; the fixed-capacity reader
    // names the first row too many.
    let mut text = format!("{h}\n");
    for _ in 0..=MAX_PIECES {
        text.push_str(&ok);
        text.push('\n');
    }
    let p = file::parse(&text, "i.csv").unwrap();
    assert_eq!(p.len(), MAX_PIECES + 1);
    assert_close("end", p.end_s(), (MAX_PIECES + 1) as f64, 1e-12);
    let e = PiecewisePoly::from_uav_trajectories_str(&text, "i.csv").unwrap_err();
    expect(&e, "i.csv", MAX_PIECES + 2, 1, "Duration");
    assert_eq!(e.kind, FileErrorKind::TooManyRows { max: MAX_PIECES });

    // An extra cell beyond the header.
    let e = error_of(&format!("{h}\n{ok},7\n"), "j.csv");
    expect(&e, "j.csv", 2, 34, "(beyond the header)");
    assert_eq!(e.kind, FileErrorKind::ExtraColumn { found: "7".into() });
}

#[test]
fn bad_waypoint_files_name_file_line_and_column() {
    // Times not increasing (line 4 repeats line 3's time).
    let e = error_of("t,x,y,z,yaw\n0,0,0,1,0\n1,1,0,1,0\n1,2,0,1,0\n", "w1.csv");
    expect(&e, "w1.csv", 4, 1, "t");
    assert_eq!(
        e.kind,
        FileErrorKind::TimeNotIncreasing {
            previous: 1.0,
            value: 1.0
        }
    );
    // Too few rows.
    let e = error_of("t,x,y,z\n0,0,0,1\n", "w2.csv");
    expect(&e, "w2.csv", 3, 1, "t");
    assert_eq!(e.kind, FileErrorKind::TooFewRows { found: 1, min: 2 });
    // Missing column: in the header, and in a row (no yaw cell where the header has one).
    let e = error_of("t,x,y\n0,0,0\n1,1,1\n", "w3.csv");
    expect(&e, "w3.csv", 1, 4, "z");
    assert_eq!(e.kind, FileErrorKind::MissingColumn);
    let e = error_of("t,x,y,z,yaw\n0,0,0,1,0\n1,1,0,1\n", "w4.csv");
    expect(&e, "w4.csv", 3, 5, "yaw");
    // Non-numeric cell.
    let e = error_of("t,x,y,z\n0,0,0,1\n1,1,one,1\n", "w5.csv");
    expect(&e, "w5.csv", 3, 3, "y");
    // More waypoints than the fixed capacity: `parse` takes them all (through every one); the
    // fixed-capacity reader names the first row too many.
    let mut text = String::from("t,x,y,z\n");
    for i in 0..=MAX_WAYPOINTS {
        text.push_str(&format!("{i},{},0,1\n", (i % 3) as f64 * 0.5));
    }
    let p = file::parse(&text, "w6.csv").unwrap();
    assert_eq!(p.len(), MAX_WAYPOINTS);
    for i in 0..=MAX_WAYPOINTS {
        assert_close(
            "through",
            p.sample(i as f64).pos[0],
            (i % 3) as f64 * 0.5,
            1e-9,
        );
    }
    let e = PiecewisePoly::from_waypoints_str(&text, "w6.csv").unwrap_err();
    expect(&e, "w6.csv", MAX_WAYPOINTS + 2, 1, "t");
    assert_eq!(e.kind, FileErrorKind::TooManyRows { max: MAX_WAYPOINTS });
}

#[test]
fn unknown_unreadable_and_bad_files_on_disk() {
    let e = error_of("time,x,y,z\n0,0,0,0\n", "u.csv");
    expect(&e, "u.csv", 1, 1, "time");
    assert_eq!(
        e.kind,
        FileErrorKind::UnknownFormat {
            found: "time".into()
        }
    );
    // A file that does not exist: named, no line.
    let missing = fixture("does_not_exist.csv");
    let e = file::load(&missing).unwrap_err();
    assert_eq!((e.line, e.column), (0, 0));
    assert!(matches!(e.kind, FileErrorKind::Io(_)));
    assert!(e.to_string().contains("does_not_exist.csv"), "{e}");
    // A bad file on disk is named by its path.
    let path = fixture("bad_discontinuous.csv");
    let e = file::load(&path).unwrap_err();
    expect(&e, &path.display().to_string(), 3, 2, "x^0");
    let e = PiecewisePoly::from_uav_trajectories_csv(&path).unwrap_err();
    assert!(matches!(e.kind, FileErrorKind::Discontinuous { .. }));
    // The error is a std error.
    let boxed: Box<dyn std::error::Error> = Box::new(e);
    assert!(boxed.to_string().contains("bad_discontinuous.csv"));
}

#[test]
fn limits_refuse_what_no_quadrotor_flies_at_the_cell_or_the_piece() {
    use nanompc_traj::{Floor, Limits};
    // Cells out of range: the cell itself.
    let e = error_of("t,x,y,z\n0,0,0,1\n1e6,1,0,1\n", "t.csv");
    expect(&e, "t.csv", 3, 1, "t");
    assert!(
        e.to_string()
            .contains("1000000 s is out of range: allowed [0, 3600] s"),
        "{e}"
    );
    let e = error_of("t,x,y,z\n0,0,0,1\n1,1e300,0,1\n2,0,0,1\n", "x.csv");
    expect(&e, "x.csv", 3, 2, "x");
    assert!(
        e.to_string()
            .contains("1e300 m is out of range: allowed [-1000, 1000] m"),
        "{e}"
    );
    // Waypoints too close in time for the distance: the speed, at the segment's end row and the
    // axis that moves.
    let e = error_of("t,x,y,z\n0,0,0,1\n2,0,25,1\n", "v.csv");
    expect(&e, "v.csv", 3, 3, "y");
    match e.kind {
        FileErrorKind::NotFlyable {
            quantity,
            value,
            max,
            ..
        } => {
            // Minimum snap from rest to rest over 25 m in 2 s peaks at 2.1875 * 25 / 2 =
            // 27.3 m/s (and 7.5132 * 25 / 4 = 47 m/s^2); the first sample beyond 20 m/s is
            // reported.
            assert_eq!((quantity.name(), max), ("speed", 20.0));
            assert!(value > 20.0 && value < 27.35, "{value}");
        }
        k => panic!("{k:?}"),
    }
    // A 1 ms-apart pair of waypoints.
    let e = error_of("t,x,y,z\n0,0,0,1\n0.0005,0,0,1\n", "dt.csv");
    expect(&e, "dt.csv", 3, 1, "t");
    assert!(
        matches!(e.kind, FileErrorKind::IntervalTooShort { .. }),
        "{e}"
    );
    // Polynomials: a coefficient of 1e12 on x^3 of a 2 s piece (the position at its end is
    // 8e12 m), at the row and the column of x^0.
    let h = uav_header();
    let mut cells: Vec<String> = hold_row("2", 0.0, 0.0, 1.0)
        .split(',')
        .map(String::from)
        .collect();
    cells[4] = "1e12".into();
    let e = error_of(&format!("{h}\n{}\n", cells.join(",")), "c.csv");
    expect(&e, "c.csv", 2, 2, "x^0");
    assert!(e.to_string().contains("position"), "{e}");
    // A speed of 25 m/s in y from the start: the column y^1.
    let mut cells: Vec<String> = hold_row("1", 0.0, 0.0, 1.0)
        .split(',')
        .map(String::from)
        .collect();
    cells[10] = "25".into();
    let e = error_of(&format!("{h}\n{}\n", cells.join(",")), "s.csv");
    expect(&e, "s.csv", 2, 11, "y^1");
    match e.kind {
        FileErrorKind::NotFlyable {
            quantity,
            value,
            t_s,
            ..
        } => {
            assert_eq!((quantity.name(), t_s), ("speed", 0.0));
            assert_close("speed", value, 25.0, 1e-12);
        }
        k => panic!("{k:?}"),
    }
    // Durations whose sum passes the cap (or overflows): the row where it does.
    let e = error_of(
        &format!(
            "{h}\n{}\n{}\n",
            hold_row("3000", 0.0, 0.0, 1.0),
            hold_row("1e308", 0.0, 0.0, 1.0)
        ),
        "d.csv",
    );
    expect(&e, "d.csv", 3, 1, "Duration");
    assert!(e.to_string().contains("allowed at most 3600 s"), "{e}");
    assert!(e.to_string().contains("1e308"), "{e}");
    // A floor: a waypoint below it at its z cell; without a floor the same file loads.
    let below = "t,x,y,z\n0,0,0,1\n3,0,0,-5\n";
    assert!(file::parse(below, "f.csv").is_ok());
    let ground = Limits::default().with_floor(Some(Floor {
        z_m: 0.0,
        what: "the ground",
    }));
    let e = file::parse_with(below, "f.csv", &ground).unwrap_err();
    expect(&e, "f.csv", 3, 4, "z");
    assert!(
        e.to_string()
            .contains("below the floor z = 0 m (the ground)"),
        "{e}"
    );
    // Bytes that are not UTF-8: where the first bad byte is.
    let e = file::parse_bytes(b"t,x,y,z\n0,0,\xff,1\n", "b.csv").unwrap_err();
    expect(&e, "b.csv", 2, 5, "");
    assert_eq!(e.kind, FileErrorKind::NotUtf8);
}
