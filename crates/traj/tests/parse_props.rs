//! Property tests of the trajectory file parsers: any bytes give a trajectory or an error that
//! names a line and a column; never a panic, an abort or a hang.
#![cfg(feature = "std")]

use nanompc_traj::file::{self, FileError, FileErrorKind};
use nanompc_traj::{MAX_DURATION_S, PiecewisePolyVec, Trajectory};
use proptest::prelude::*;

/// An error located in the text: line and column at least 1 and the line at most one past the
/// last (a missing row is expected there).
fn located(e: &FileError, text_lines: usize) -> Result<(), TestCaseError> {
    prop_assert!(!matches!(e.kind, FileErrorKind::Io(_)), "{e}");
    prop_assert!(e.line >= 1 && e.column >= 1, "{e}");
    prop_assert!(e.line <= text_lines + 1, "{e} ({text_lines} lines)");
    let at = format!("p.csv:{}:{}", e.line, e.column);
    prop_assert!(e.to_string().contains(&at), "{e}");
    Ok(())
}

/// A trajectory that loaded: ends within the cap, finite everywhere.
fn sane(p: &PiecewisePolyVec) -> Result<(), TestCaseError> {
    prop_assert!(p.end_s() <= MAX_DURATION_S && p.start_s() >= 0.0);
    for i in 0..=16 {
        let t = p.start_s() + (p.end_s() - p.start_s()) * i as f64 / 16.0;
        let s = p.sample(t);
        prop_assert!(
            s.pos
                .iter()
                .chain(&s.vel)
                .chain(&s.acc)
                .all(|v| v.is_finite())
        );
    }
    Ok(())
}

fn check(bytes: &[u8]) -> Result<(), TestCaseError> {
    let lines = bytes.split(|b| *b == b'\n').count();
    match file::parse_bytes(bytes, "p.csv") {
        Ok(p) => sane(&p),
        Err(e) => located(&e, lines),
    }
}

/// A cell: a number of any size, a plausible one, or something that is not one.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (-3.0f64..3.0).prop_map(|v| format!("{v}")),
        2 => any::<f64>().prop_map(|v| format!("{v}")),
        1 => (-400i32..400).prop_map(|e| format!("1e{e}")),
        1 => prop::sample::select(vec!["", "abc", "NaN", "inf", "-0", "1e400", " 2 ", "0x10"])
            .prop_map(String::from),
    ]
}

/// Waypoint rows: increasing times mostly, cells from [`cell`].
fn waypoint_text() -> impl Strategy<Value = String> {
    (
        prop::bool::ANY,
        prop::collection::vec((0.0f64..5.0, cell(), cell(), cell(), cell()), 0..40),
    )
        .prop_map(|(yaw, rows)| {
            let mut t = 0.0;
            let mut s = String::from(if yaw { "t,x,y,z,yaw\n" } else { "t,x,y,z\n" });
            for (dt, x, y, z, w) in rows {
                t += dt;
                let yaw_cell = if yaw { format!(",{w}") } else { String::new() };
                s.push_str(&format!("{t},{x},{y},{z}{yaw_cell}\n"));
            }
            s
        })
}

/// uav_trajectories rows: durations and 32 coefficients from [`cell`].
fn uav_text() -> impl Strategy<Value = String> {
    let row = (
        prop_oneof![3 => (0.0f64..4.0).prop_map(|v| format!("{v}")), 1 => cell()],
        prop::collection::vec(cell(), 32),
    );
    prop::collection::vec(row, 0..6).prop_map(|rows| {
        let mut s = String::from("Duration");
        for a in ["x", "y", "z", "yaw"] {
            for k in 0..8 {
                s.push_str(&format!(",{a}^{k}"));
            }
        }
        s.push('\n');
        for (d, c) in rows {
            s.push_str(&format!("{d},{}\n", c.join(",")));
        }
        s
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        check(&bytes)?;
    }

    #[test]
    fn bytes_after_a_header(
        header in prop::sample::select(vec!["t,x,y,z\n", "t,x,y,z,yaw\n", "# Duration\n"]),
        bytes in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let mut all = header.as_bytes().to_vec();
        all.extend(bytes);
        check(&all)?;
    }

    #[test]
    fn waypoint_files(text in waypoint_text()) {
        check(text.as_bytes())?;
    }

    #[test]
    fn uav_trajectories_files(text in uav_text()) {
        check(text.as_bytes())?;
    }
}
