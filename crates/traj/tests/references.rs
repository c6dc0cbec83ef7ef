//! Every reference: continuity, derivatives against finite differences, and its stated facts.

mod common;

use common::{assert_close, check_continuous, check_derivatives, smooth_times};
use nanompc_traj::{
    Circle, Figure8, Helix, Hover, Piece, PiecewisePoly, RampIn, Sample, Step, Steps,
    TakeoffCruiseLand, TrajError, Trajectory, Waypoint, min_jerk, min_snap,
};

/// Waypoints exercising all four axes, uneven spacing, yaw winding past pi.
fn waypoints() -> [Waypoint; 6] {
    let w = |t_s, x, y, z, yaw| Waypoint {
        t_s,
        pos: [x, y, z],
        yaw,
    };
    [
        w(0.5, 0.0, 0.0, 1.0, 0.0),
        w(1.5, 1.0, 0.5, 1.2, 0.8),
        w(2.2, 1.5, 1.5, 1.5, 2.0),
        w(3.5, 0.0, 2.0, 1.0, 3.5),
        w(4.0, -0.5, 1.0, 0.8, 4.0),
        w(6.0, 0.0, 0.0, 1.0, 6.0),
    ]
}

#[test]
fn analytic_shapes_are_smooth() {
    let shapes: [(&str, &dyn Trajectory); 5] = [
        ("helix", &Helix::REFERENCE),
        ("helix-fast", &Helix::FAST),
        ("circle", &Circle::default()),
        ("figure8", &Figure8::default()),
        ("figure8-fast", &Figure8::FAST),
    ];
    for (name, s) in shapes {
        for t in smooth_times(-1.0, 12.0, 97, &[]) {
            check_derivatives(name, s, t);
        }
    }
    let h = Hover {
        pos: [1.0, 2.0, 3.0],
        yaw: 0.5,
    };
    assert_eq!(h.sample(7.0), Sample::at_rest([1.0, 2.0, 3.0], 0.5));
}

#[test]
fn shapes_start_where_documented() {
    assert_eq!(Helix::FAST.sample(0.0).pos, [1.0, 0.0, 1.0]);
    assert_eq!(Figure8::FAST.sample(0.0).pos, [0.0, 0.0, 1.0]);
    assert_eq!(Circle::default().sample(0.0).pos, [1.0, 0.0, 1.0]);
    // A figure-8 closes after one period and crosses itself at the centre at half a period.
    let f = Figure8::default();
    let (a, b) = (f.sample(0.0), f.sample(f.period_s));
    for i in 0..3 {
        assert_close("figure8 closes", a.pos[i], b.pos[i], 1e-12);
    }
    let half = f.sample(0.5 * f.period_s);
    assert_close("figure8 crossing x", half.pos[0], 0.0, 1e-12);
    assert_close("figure8 crossing y", half.pos[1], 0.0, 1e-12);
}

#[test]
fn ramped_fast_variants_start_at_rest_and_are_c4() {
    let helix = Helix::fast();
    let fig = Figure8::fast();
    for (name, s, start) in [
        ("helix-fast", &helix as &dyn Trajectory, [1.0, 0.0, 1.0]),
        ("figure8-fast", &fig as &dyn Trajectory, [0.0, 0.0, 1.0]),
    ] {
        // At rest at the shape's start before t = 0 and at t = 0.
        assert_eq!(s.sample(-1.0), Sample::at_rest(start, 0.0));
        assert_eq!(s.sample(0.0), Sample::at_rest(start, 0.0));
        // Continuous up to snap where the ramp starts and ends.
        for b in [0.0, 4.0] {
            check_continuous(name, s, b, 4);
        }
        for t in smooth_times(-0.5, 14.0, 131, &[0.0, 4.0]) {
            check_derivatives(name, s, t);
        }
    }
    // After the ramp: the shape at full speed, ramp_s / 2 behind.
    let (a, b) = (helix.sample(9.0), Helix::FAST.sample(7.0));
    for i in 0..3 {
        assert_close("helix after ramp pos", a.pos[i], b.pos[i], 1e-12);
        assert_close("helix after ramp acc", a.acc[i], b.acc[i], 1e-12);
    }
}

/// Peak horizontal acceleration and peak thrust (27 g vehicle) over a 20 s run, sampled at 1 ms.
fn peaks(s: &dyn Trajectory) -> (f64, f64) {
    let (m, g) = (0.027, 9.81);
    let (mut acc, mut thrust) = (0.0f64, 0.0f64);
    for i in 0..=20_000 {
        let a = s.sample(i as f64 * 1e-3).acc;
        acc = acc.max(a[0].hypot(a[1]));
        thrust = thrust.max(m * (a[0] * a[0] + a[1] * a[1] + (a[2] + g) * (a[2] + g)).sqrt());
    }
    (acc, thrust)
}

#[test]
fn fast_variants_reach_their_documented_peak_lateral_acceleration() {
    for (name, s, doc) in [
        (
            "helix-fast",
            &Helix::fast() as &dyn Trajectory,
            Helix::FAST_PEAK_LATERAL_ACC_M_S2,
        ),
        (
            "figure8-fast",
            &Figure8::fast() as &dyn Trajectory,
            Figure8::FAST_PEAK_LATERAL_ACC_M_S2,
        ),
    ] {
        let (acc, thrust) = peaks(s);
        // Within 5 % of the documented value (the task's bound); in fact the 1 ms grid and the
        // 3-digit constant agree to 0.1 %, and the ramp never exceeds the steady peak.
        assert!(
            (acc - doc).abs() <= 0.05 * doc,
            "{name}: peak {acc} m/s^2 vs {doc}"
        );
        assert!(acc <= doc * 1.001, "{name}: ramp overshoots: {acc}");
        assert!((acc - 9.0).abs() < 0.5, "{name}: not near 1 g: {acc}");
        // Within the 27 g vehicle's 0.6 N.
        assert!(thrust < 0.37, "{name}: {thrust} N");
    }
}

#[test]
fn steps_follow_the_paper_schedule() {
    let s = Steps::paper();
    for (t, z) in [
        (-1.0, 0.3),
        (0.0, 0.3),
        (0.999, 0.3),
        (2.0, 1.0),
        (2.9, 1.0),
        (4.0, 1.5),
        (4.99, 1.5),
        (6.0, 2.0),
        (7.99, 2.0),
        (10.0, 0.2),
        (20.0, 0.2),
    ] {
        let p = s.sample(t);
        assert_close(&format!("steps z({t})"), p.pos[2], z, 1e-12);
        assert_eq!([p.pos[0], p.pos[1]], [0.0, 0.0]);
    }
    // Midway through each move: halfway between the levels.
    for (t, z) in [(1.5, 0.65), (3.5, 1.25), (5.5, 1.75), (9.0, 1.1)] {
        assert_close("steps midpoint", s.sample(t).pos[2], z, 1e-12);
    }
    assert_eq!(s.duration_s(), Some(10.0));
    // Peak vertical accelerations as documented (7.5132 dz / T^2).
    let peak = |t0: f64, t1: f64| {
        (0..=1000)
            .map(|i| s.sample(t0 + (t1 - t0) * i as f64 / 1000.0).acc[2])
            .fold((f64::MAX, f64::MIN), |(lo, hi), a| (lo.min(a), hi.max(a)))
    };
    assert_close("rise 1", peak(1.0, 2.0).1, 5.26, 0.01);
    assert_close("descent", peak(8.0, 10.0).0, -3.38, 0.01);
    // Continuous up to jerk everywhere (snap jumps where moves meet holds).
    let breaks = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0];
    for b in breaks {
        check_continuous("steps", &s, b, 3);
    }
    for t in smooth_times(-0.5, 12.0, 157, &breaks) {
        check_derivatives("steps", &s, t);
    }
    // The same reference as polynomials.
    let p = s.to_piecewise().unwrap();
    for i in 0..=1200 {
        let t = -0.5 + i as f64 * 0.01;
        let (a, b) = (s.sample(t), p.sample(t));
        assert_close("steps as polynomials", a.pos[2], b.pos[2], 1e-9);
        assert_close("steps as polynomials, acc", a.acc[2], b.acc[2], 1e-7);
    }
}

#[test]
fn sharp_steps_and_step_errors() {
    let s = Steps::paper_sharp();
    assert_eq!(s.sample(0.999_999).pos[2], 0.3);
    assert_eq!(s.sample(1.0).pos[2], 1.0);
    assert_eq!(s.sample(8.0).pos[2], 0.2);
    assert_eq!(
        s.to_piecewise(),
        Err(TrajError::BadParameter {
            name: "transition_s"
        })
    );
    let overlapping = [
        Step {
            at_s: 1.0,
            to_m: 1.0,
            transition_s: 1.0,
        },
        Step {
            at_s: 1.5,
            to_m: 2.0,
            transition_s: 1.0,
        },
    ];
    assert_eq!(
        Steps::new([0.0, 0.0], 0.3, &overlapping),
        Err(TrajError::BadParameter { name: "at_s" })
    );
    let negative = [Step {
        at_s: 1.0,
        to_m: 1.0,
        transition_s: -1.0,
    }];
    assert!(Steps::new([0.0, 0.0], 0.3, &negative).is_err());
    let custom = Steps::new([1.0, 2.0], 0.5, &overlapping[..1]).unwrap();
    assert_eq!(custom.sample(5.0).pos, [1.0, 2.0, 1.0]);
}

#[test]
fn takeoff_cruise_land_lands_softly_at_b() {
    let r = TakeoffCruiseLand::default();
    r.validate().unwrap();
    assert_eq!(r.total_s(), 20.0);
    assert_eq!(r.duration_s(), Some(18.0));
    for (t, p) in [
        (-1.0, [0.0, 0.0, 0.0]),
        (0.0, [0.0, 0.0, 0.0]),
        (3.0, [0.0, 0.0, 1.0]),
        (5.0, [0.0, 0.0, 1.0]),
        (12.0, [2.0, 1.0, 1.0]),
        (14.0, [2.0, 1.0, 1.0]),
        (18.0, [2.0, 1.0, 0.0]),
        (20.0, [2.0, 1.0, 0.0]),
    ] {
        let s = r.sample(t);
        for i in 0..3 {
            assert_close(&format!("tcl pos({t})"), s.pos[i], p[i], 1e-12);
        }
    }
    // Soft touchdown: velocity, acceleration and jerk go to zero at 18 s.
    let before = r.sample(18.0 - 1e-6);
    for i in 0..3 {
        assert!(before.vel[i].abs() < 1e-12 && before.acc[i].abs() < 1e-9);
    }
    // Never below the ground, and the cruise is a straight line at 1 m.
    for i in 0..=2000 {
        let s = r.sample(i as f64 * 0.01);
        assert!(s.pos[2] >= -1e-12, "below ground at {}", i as f64 * 0.01);
        if (5.0..=12.0).contains(&(i as f64 * 0.01)) {
            assert_close("cruise altitude", s.pos[2], 1.0, 1e-12);
            assert_close("straight line", s.pos[1], 0.5 * s.pos[0], 1e-12);
        }
    }
    let breaks = [0.0, 3.0, 5.0, 12.0, 14.0, 18.0];
    for b in breaks {
        check_continuous("takeoff-cruise-land", &r, b, 3);
    }
    for t in smooth_times(-0.5, 20.0, 173, &breaks) {
        check_derivatives("takeoff-cruise-land", &r, t);
    }
    let p = r.to_piecewise().unwrap();
    for i in 0..=2000 {
        let t = i as f64 * 0.01;
        let (a, b) = (r.sample(t), p.sample(t));
        for k in 0..3 {
            assert_close("tcl as polynomials", a.pos[k], b.pos[k], 1e-9);
            assert_close("tcl as polynomials, vel", a.vel[k], b.vel[k], 1e-8);
        }
    }
    let bad = TakeoffCruiseLand {
        cruise_m: -1.0,
        ..r
    };
    assert_eq!(
        bad.validate(),
        Err(TrajError::BadParameter { name: "cruise_m" })
    );
    let bad = TakeoffCruiseLand { land_s: 0.0, ..r };
    assert_eq!(
        bad.validate(),
        Err(TrajError::BadParameter { name: "land_s" })
    );
}

#[test]
fn min_snap_passes_through_every_waypoint_smoothly() {
    let w = waypoints();
    for (name, p) in [
        ("min-snap", min_snap(&w).unwrap()),
        ("min-jerk", min_jerk(&w).unwrap()),
    ] {
        assert_eq!(p.len(), 5);
        assert_eq!(p.start_s(), 0.5);
        assert_eq!(p.end_s(), 6.0);
        for wp in &w {
            let s = p.sample(wp.t_s);
            for i in 0..3 {
                assert_close(&format!("{name} at {}", wp.t_s), s.pos[i], wp.pos[i], 1e-9);
            }
            assert_close(&format!("{name} yaw at {}", wp.t_s), s.yaw, wp.yaw, 1e-9);
        }
        // At rest at both ends.
        for t in [0.5, 6.0] {
            let s = p.sample(t);
            for i in 0..3 {
                assert!(
                    s.vel[i].abs() < 1e-12 && s.acc[i].abs() < 1e-9,
                    "{name} {t}"
                );
            }
            assert!(s.yaw_rate.abs() < 1e-12);
        }
        // Interior knots: continuous up to snap (min-snap) or jerk (min-jerk: C4, but its snap
        // is the derivative of a C4 function's jerk and continuous too); the ends up to jerk
        // (min-snap) or acceleration (min-jerk).
        let ends = [0.5, 6.0];
        let top_end = if name == "min-snap" { 3 } else { 2 };
        for b in p.knots() {
            let top = if ends.contains(&b) { top_end } else { 4 };
            check_continuous(name, &p, b, top);
        }
        for t in smooth_times(0.0, 6.5, 211, &ends) {
            check_derivatives(name, &p, t);
        }
    }
}

#[test]
fn piecewise_poly_holds_outside_and_checks_joins() {
    let a = Piece::rest_to_rest([0.0; 3], 0.0, [1.0, 0.0, 1.0], 1.0, 1.0);
    let b = Piece::rest_to_rest([1.0, 0.0, 1.0], 1.0, [1.0, 1.0, 1.0], 0.0, 2.0);
    let p: PiecewisePoly = PiecewisePoly::from_pieces(&[a, b]).unwrap();
    assert_eq!(p.sample(-5.0), Sample::at_rest([0.0; 3], 0.0));
    assert_eq!(p.sample(3.0), Sample::at_rest([1.0, 1.0, 1.0], 0.0));
    assert_eq!(p.sample(1e9), Sample::at_rest([1.0, 1.0, 1.0], 0.0));
    for k in p.knots() {
        check_continuous("two pieces", &p, k, 3);
    }
    let c = Piece::hold([1.0, 1.0, 1.002], 0.0, 1.0);
    assert!(matches!(
        PiecewisePoly::<4>::from_pieces(&[a, b, c]),
        Err(TrajError::Discontinuous {
            piece: 2,
            axis: 2,
            ..
        })
    ));
}

#[test]
fn ramp_of_a_polynomial_is_still_a_trajectory() {
    // RampIn works on any trajectory, here a min-snap one started at 0.
    let mut w = waypoints();
    for p in &mut w {
        p.t_s -= 0.5;
    }
    let r = RampIn::new(min_snap(&w).unwrap(), 1.0);
    assert_eq!(r.duration_s(), Some(6.0));
    for t in smooth_times(0.0, 6.0, 61, &[0.0, 6.0]) {
        check_derivatives("ramped min-snap", &r, t);
    }
}

/// A helix whose jerk is 1 % off and which jumps by 1 mm at t = 1: the checkers must catch both.
struct Broken;

impl Trajectory for Broken {
    fn sample(&self, t: f64) -> Sample {
        let mut s = Helix::REFERENCE.sample(t);
        s.jerk[0] *= 1.01;
        if t >= 1.0 {
            s.pos[1] += 1e-3;
        }
        s
    }
}

#[test]
#[should_panic(expected = "d/dt of x^(2)")]
fn the_derivative_check_catches_a_wrong_jerk() {
    check_derivatives("broken", &Broken, 0.7);
}

#[test]
#[should_panic(expected = "y^(0) jumps")]
fn the_continuity_check_catches_a_jump() {
    check_continuous("broken", &Broken, 1.0, 0);
}
