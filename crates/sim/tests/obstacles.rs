//! Obstacles: exact ray casts against hand-computed distances, the ranger deck's noise and
//! rate, the tracker's estimates of a pillar, a moving ball and a wall, forgetting, the
//! obstacle plant's clearance and collision bookkeeping, and the obstacle scenarios.

mod common;
use common::assert_close;

use nanompc_quad::{Obstacle, Shape, Wall};
use nanompc_sim::controller::Command;
use nanompc_sim::disturbance::Rng;
use nanompc_sim::obstacle_plant::{ObstacleFeed, ObstaclePlant, ObstacleSource};
use nanompc_sim::plant::{Plant, State};
use nanompc_sim::ranger::{MultiRanger, RANGER_NAMES, RangerConfig, RangerReading};
use nanompc_sim::scenario::{self, OBSTACLE_NAMES, Scenario};
use nanompc_sim::tracker::{Estimates, Tracker, TrackerConfig};
use nanompc_sim::world::{Surface, World};

/// A point mass moving at constant velocity, level: the simplest plant.
#[derive(Clone, Debug)]
struct ConstVel {
    pos: [f64; 3],
    vel: [f64; 3],
}

impl Plant for ConstVel {
    fn state(&self) -> State {
        State {
            vel: self.vel,
            ..State::at_rest(self.pos)
        }
    }

    fn advance(&mut self, _cmd: &Command, dt: f64) {
        for i in 0..3 {
            self.pos[i] += self.vel[i] * dt;
        }
    }
}

fn flying(pos: [f64; 3], vel: [f64; 3]) -> ConstVel {
    ConstVel { pos, vel }
}

/// Flies `plant` for `seconds` in steps of `dt`.
fn fly<P: Plant>(plant: &mut ObstaclePlant<P>, seconds: f64, dt: f64) {
    let steps = (seconds / dt).round() as usize;
    for _ in 0..steps {
        plant.advance(&Command::default(), dt);
    }
}

// --- Ray casts ------------------------------------------------------------------------------

#[test]
fn ray_hits_a_sphere_where_the_algebra_says() {
    let w = World::new().with_obstacle(Obstacle::sphere([3.0, 0.5, 1.0], 1.0));
    // Along +x at offset 0.5 from the centre: 3 - sqrt(1 - 0.25).
    let s = w
        .ray(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0)
        .unwrap();
    assert_close(s, 3.0 - 0.75f64.sqrt(), 1e-9, "sphere, offset ray");
    // Oblique ray straight at a centre 5 m away: 5 - 1.
    let w = World::new().with_obstacle(Obstacle::sphere([3.0, 4.0, 1.0], 1.0));
    let s = w
        .ray(&[0.0, 0.0, 1.0], &[0.6, 0.8, 0.0], 0.0, 10.0)
        .unwrap();
    assert_close(s, 4.0, 1e-9, "sphere, through the centre");
    // A moving sphere at t = 2: centre (3 + 2 * 0.5, 0, 1), so 4 - 0.5.
    let w =
        World::new().with_obstacle(Obstacle::sphere([3.0, 0.0, 1.0], 0.5).moving([0.5, 0.0, 0.0]));
    let s = w
        .ray(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0], 2.0, 10.0)
        .unwrap();
    assert_close(s, 3.5, 1e-9, "moving sphere");
}

#[test]
fn ray_hits_a_vertical_cylinder_at_any_elevation() {
    let w = World::new().with_obstacle(Obstacle::cylinder(2.0, 0.1, 0.15));
    // Climbing ray (0.8, 0, 0.6): the horizontal part reaches x = 2 - sqrt(0.15^2 - 0.1^2).
    let x = 2.0 - (0.0225f64 - 0.01).sqrt();
    let s = w
        .ray(&[0.0, 0.0, 1.0], &[0.8, 0.0, 0.6], 0.0, 10.0)
        .unwrap();
    assert_close(s, x / 0.8, 1e-9, "cylinder, climbing ray");
    let (surface, _) = w
        .ray_hit(&[0.0, 0.0, 1.0], &[0.8, 0.0, 0.6], 0.0, 10.0)
        .unwrap();
    assert_eq!(surface, Surface::Obstacle(0));
    // Horizontal ray from the side through the axis: 1 - 0.15.
    let s = w
        .ray(&[2.0, 1.1, 5.0], &[0.0, -1.0, 0.0], 0.0, 10.0)
        .unwrap();
    assert_close(s, 0.85, 1e-9, "cylinder, through the axis");
    // A vertical ray outside never meets it.
    assert_eq!(w.ray(&[0.0, 0.0, 1.0], &[0.0, 0.0, 1.0], 0.0, 10.0), None);
}

#[test]
fn ray_hits_walls_and_the_floor() {
    let wall = Wall::new([0.0, 0.5, 0.0], [0.0, -1.0, 0.0]).unwrap();
    let w = World::new().with_wall(wall);
    let s = w
        .ray(&[1.0, 0.0, 1.0], &[0.6, 0.8, 0.0], 0.0, 10.0)
        .unwrap();
    assert_close(s, 0.625, 1e-9, "wall, oblique");
    // Pointing away from the wall: nothing, the horizontal ray never meets the floor.
    assert_eq!(w.ray(&[1.0, 0.0, 1.0], &[0.0, -1.0, 0.0], 0.0, 10.0), None);
    // A tilted wall: plane x + z = 3 (normal towards the origin).
    let tilted = Wall::new([3.0, 0.0, 0.0], [-1.0, 0.0, -1.0]).unwrap();
    let s = World::new()
        .with_wall(tilted)
        .ray(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0)
        .unwrap();
    assert_close(s, 2.0, 1e-9, "tilted wall");
    // The floor stops a downward ray: from 1 m along (0.8, 0, -0.6), 1 / 0.6.
    let d = [0.8, 0.0, -0.6];
    let (surface, s) = World::new()
        .ray_hit(&[0.0, 0.0, 1.0], &d, 0.0, 10.0)
        .unwrap();
    assert_eq!(surface, Surface::Floor);
    assert_close(s, 1.0 / 0.6, 1e-9, "floor");
    // On the ground, level rays see past the floor; a downward one hits it at once.
    let ground = [0.0, 0.0, 0.0];
    assert_eq!(World::new().ray(&ground, &[1.0, 0.0, 0.0], 0.0, 10.0), None);
    assert_eq!(World::new().ray(&ground, &d, 0.0, 10.0), Some(0.0));
    // ... before a pillar behind it (at x = 2, the ray is below the floor).
    let w = World::new().with_obstacle(Obstacle::cylinder(2.0, 0.0, 0.2));
    assert_close(
        w.ray(&[0.0, 0.0, 1.0], &d, 0.0, 10.0).unwrap(),
        1.0 / 0.6,
        1e-9,
        "floor before the pillar",
    );
    // The nearer of two surfaces wins: the pillar at 1.8 / 0.8 = 2.25 before the wall at 4.
    let w = World::new()
        .with_obstacle(Obstacle::cylinder(2.0, 0.0, 0.2))
        .with_wall(Wall::new([4.0, 0.0, 0.0], [-1.0, 0.0, 0.0]).unwrap());
    assert_close(
        w.ray(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0)
            .unwrap(),
        1.8,
        1e-9,
        "nearest surface",
    );
}

#[test]
fn rays_that_miss_inside_or_beyond_range() {
    let w = World::new()
        .with_obstacle(Obstacle::sphere([3.0, 2.0, 1.0], 0.5))
        .with_obstacle(Obstacle::cylinder(-3.0, 0.0, 0.2));
    // Misses everything (the sphere 2 m to the side, the pillar behind).
    assert_eq!(w.ray(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0), None);
    // The pillar is 2.8 m behind: beyond a 2.5 m range, within a 3 m one.
    assert_eq!(w.ray(&[0.0, 0.0, 1.0], &[-1.0, 0.0, 0.0], 0.0, 2.5), None);
    assert_close(
        w.ray(&[0.0, 0.0, 1.0], &[-1.0, 0.0, 0.0], 0.0, 3.0)
            .unwrap(),
        2.8,
        1e-9,
        "pillar behind",
    );
    // Inside the sphere or the pillar: 0.
    assert_eq!(
        w.ray(&[3.1, 2.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0),
        Some(0.0)
    );
    assert_eq!(
        w.ray(&[-3.0, 0.1, 7.0], &[0.0, 0.0, 1.0], 0.0, 10.0),
        Some(0.0)
    );
    // Degenerate input: no panic, no hit.
    assert_eq!(w.ray(&[0.0, 0.0, 1.0], &[0.0; 3], 0.0, 10.0), None);
    assert_eq!(
        w.ray(&[f64::NAN, 0.0, 1.0], &[1.0, 0.0, 0.0], 0.0, 10.0),
        None
    );
    assert_eq!(w.ray(&[0.0, 0.0, 1.0], &[-1.0, 0.0, 0.0], 0.0, -1.0), None);
}

#[test]
fn clearance_is_the_nearest_signed_distance() {
    let w = World::new()
        .with_obstacle(Obstacle::sphere([2.0, 0.0, 1.0], 0.5))
        .with_wall(Wall::new([0.0, 0.5, 0.0], [0.0, -1.0, 0.0]).unwrap());
    assert_close(w.clearance(&[0.0, 0.0, 1.0], 0.0), 0.5, 1e-12, "wall");
    assert_close(w.clearance(&[1.8, 0.0, 1.0], 0.0), -0.3, 1e-12, "inside");
    assert_eq!(World::new().clearance(&[0.0; 3], 0.0), f64::INFINITY);
}

// --- The ranger deck ------------------------------------------------------------------------

#[test]
fn ranger_noise_has_the_configured_statistics() {
    let wall = Wall::new([2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]).unwrap();
    let w = World::new().with_wall(wall);
    let cfg = RangerConfig::default();
    let std = cfg.noise_std_m + cfg.noise_rel * 2.0; // 0.025 m at 2 m
    let mut deck = MultiRanger::new(cfg, Rng::new(7)).unwrap();
    let s = State::at_rest([0.0, 0.0, 1.0]);
    let n = 4000;
    let xs: Vec<f64> = (0..n)
        .map(|k| {
            let r = deck.sample(k as f64 * 0.02, &s, &w);
            // Only the front ranger sees something (horizontal rays, no ceiling).
            assert!(r.ranges[1..].iter().all(|x| x.is_none()), "{r:?}");
            r.ranges[0].unwrap()
        })
        .collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    assert_close(mean, 2.0, 3.0 * std / (n as f64).sqrt(), "mean range");
    assert_close(var.sqrt(), std, 0.1 * std, "range std");
    assert_eq!(RANGER_NAMES, ["front", "back", "left", "right", "up"]);
}

#[test]
fn dropouts_and_rotated_rangers() {
    // Dropout 1: every reading missing.
    let w = World::new().with_wall(Wall::new([2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]).unwrap());
    let cfg = RangerConfig {
        dropout: 1.0,
        ..RangerConfig::exact()
    };
    let mut deck = MultiRanger::new(cfg, Rng::new(1)).unwrap();
    let r = deck.sample(0.0, &State::at_rest([0.0, 0.0, 1.0]), &w);
    assert_eq!(r.ranges, [None; 5]);
    // Yawed 90 degrees left: the right ranger looks along world +x and sees the wall at 2 m;
    // its hit point is on the wall.
    let mut deck = MultiRanger::new(RangerConfig::exact(), Rng::new(1)).unwrap();
    let h = core::f64::consts::FRAC_PI_4;
    let s = State {
        quat: [h.cos(), 0.0, 0.0, h.sin()],
        ..State::at_rest([0.0, 0.0, 1.0])
    };
    let r = deck.sample(0.0, &s, &w);
    assert_eq!(r.ranges[0], None);
    assert_close(r.ranges[3].unwrap(), 2.0, 1e-9, "right ranger, yawed");
    let hits: Vec<_> = r.hit_points(&s).collect();
    assert_eq!(hits.len(), 1);
    assert_eq!(hits[0].0, 3);
    assert_close(hits[0].1[0], 2.0, 1e-9, "hit x");
    assert_close(hits[0].1[1], 0.0, 1e-9, "hit y");
    // Pitched 45 degrees nose down at 1 m: the front ranger sees the floor at sqrt(2).
    let s = State {
        quat: [(h / 2.0).cos(), 0.0, (h / 2.0).sin(), 0.0],
        ..State::at_rest([0.0, 0.0, 1.0])
    };
    let r = deck.sample(0.0, &s, &World::new());
    assert_close(r.ranges[0].unwrap(), 2f64.sqrt(), 1e-9, "floor, pitched");
    // Bad settings are refused, naming the field.
    let bad = RangerConfig {
        max_range_m: 0.0,
        ..RangerConfig::default()
    };
    let e = MultiRanger::new(bad, Rng::new(1)).unwrap_err();
    assert!(e.contains("ranger.max_range_m"), "{e}");
}

#[test]
fn rangers_are_read_at_50_hz_whatever_the_control_period() {
    for dt in [0.01, 0.0137, 0.05] {
        let world = World::new().with_obstacle(Obstacle::cylinder(3.0, 0.0, 0.15));
        let mut p = ObstaclePlant::new(
            flying([0.0, 0.0, 1.0], [0.2, 0.0, 0.0]),
            world,
            ObstacleSource::ranger(),
            1,
        )
        .unwrap();
        fly(&mut p, 1.0, dt);
        let flown = p.time_s();
        let r = p.readings();
        // Readings at k / 50 s, k = 0, 1, ..., for every instant flown.
        let expected = (flown * 50.0 + 1e-9).floor() as usize + 1;
        assert_eq!(r.len(), expected, "dt {dt}");
        for (k, x) in r.iter().enumerate() {
            assert_close(x.t_s, k as f64 * 0.02, 1e-9, "reading time");
        }
        // The front ranger measures the pillar's surface: 2.85 m minus the distance flown.
        let last = r.last().unwrap();
        let truth = 2.85 - 0.2 * last.t_s;
        let tol = 5.0 * (0.005 + 0.01 * truth);
        assert_close(last.ranges[0].unwrap(), truth, tol, "front range");
    }
}

// --- The tracker ----------------------------------------------------------------------------

#[test]
fn tracker_places_a_pillar_at_its_surface_on_approach() {
    // True radii below, at and above the assumed 0.15 m; slightly off the path.
    for radius in [0.1, 0.15, 0.2] {
        let pillar = Obstacle::cylinder(3.0, 0.03, radius);
        let world = World::new().with_obstacle(pillar);
        let mut p = ObstaclePlant::new(
            flying([0.0, 0.0, 1.0], [0.5, 0.0, 0.0]),
            world,
            ObstacleSource::ranger(),
            3,
        )
        .unwrap();
        let feed: ObstacleFeed = p.feed();
        for k in 0..400 {
            p.advance(&Command::default(), 0.01);
            let e = feed.get();
            // Reported from the second reading (confirm_hits = 2) on.
            assert_eq!(
                e.obstacles.len(),
                usize::from(k >= 1),
                "radius {radius}, step {k}"
            );
            let s = p.state();
            let t = p.time_s();
            let truth = pillar.distance(&s.pos, t);
            if k == 0 {
                continue;
            }
            // Never more than 5 cm inside the true obstacle (seen from the drone).
            assert!(
                e.clearance(&s.pos, t) <= truth + 0.05,
                "radius {radius}, t {t}: estimate {} vs truth {truth}",
                e.clearance(&s.pos, t)
            );
        }
        let e = feed.get();
        let s = p.state();
        assert_eq!(e.obstacles.len(), 1, "radius {radius}: {e:?}");
        assert!(e.walls.is_empty());
        let o = &e.obstacles[0];
        assert_eq!(o.shape, Shape::Cylinder);
        assert_close(o.radius, 0.15, 1e-12, "assumed radius");
        assert!(o.velocity[0].hypot(o.velocity[1]) < 0.1, "static: {o:?}");
        // After 4 s the drone is at x = 2, 0.85 m (minus the radius) from the surface.
        let truth = pillar.distance(&s.pos, 4.0);
        assert_close(
            e.clearance(&s.pos, 4.0),
            truth,
            0.05,
            &format!("surface, radius {radius}"),
        );
    }
}

#[test]
fn tracker_estimates_the_velocity_of_an_approaching_ball() {
    // Head-on along the front ranger, and from the left along the left ranger (0.8 m/s).
    let cases = [
        ([3.5, 0.0, 1.0], [-0.5, 0.0, 0.0]),
        ([0.0, 3.5, 1.0], [0.0, -0.8, 0.0]),
        ([1.5, 0.0, 1.0], [0.6, 0.0, 0.0]),
    ];
    for (c, v) in cases {
        let ball = Obstacle::sphere(c, 0.2).moving(v);
        let mut p = ObstaclePlant::new(
            flying([0.0, 0.0, 1.0], [0.0; 3]),
            World::new().with_obstacle(ball),
            ObstacleSource::ranger(),
            5,
        )
        .unwrap();
        fly(&mut p, 3.0, 0.01);
        let e = p.feed().get();
        assert_eq!(e.obstacles.len(), 1, "{v:?}: {e:?}");
        let o = &e.obstacles[0];
        assert_close(o.velocity[0], v[0], 0.1, "vx");
        assert_close(o.velocity[1], v[1], 0.1, "vy");
        // The estimate predicts the surface: centre at t_s (the convention), 1 s ahead.
        let s = p.state();
        let t = e.t_s + 1.0;
        assert_close(
            e.clearance(&s.pos, t),
            ball.distance(&s.pos, t),
            0.1,
            "predicted clearance",
        );
    }
}

#[test]
fn tracker_fits_a_wall_along_a_side_ranger() {
    // A wall 0.6 m to the left, turned 3 degrees, flown along x for 2 s at 0.5 m/s.
    let a = 3f64.to_radians();
    let normal = [a.sin(), -a.cos(), 0.0];
    let wall = Wall::new([0.0, 0.6, 0.0], normal).unwrap();
    let mut p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [0.5, 0.0, 0.0]),
        World::new().with_wall(wall),
        ObstacleSource::ranger(),
        11,
    )
    .unwrap();
    fly(&mut p, 2.0, 0.01);
    let e = p.feed().get();
    assert!(e.obstacles.is_empty(), "point tracks left: {e:?}");
    assert_eq!(e.walls.len(), 1, "{e:?}");
    let w = &e.walls[0];
    let cos = w.normal[0] * normal[0] + w.normal[1] * normal[1] + w.normal[2] * normal[2];
    assert!(
        cos.clamp(-1.0, 1.0).acos().to_degrees() <= 2.0,
        "normal {:?} vs {normal:?}",
        w.normal
    );
    let s = p.state();
    assert_close(
        w.distance(&s.pos),
        wall.distance(&s.pos),
        0.02,
        "wall offset",
    );
    // The tracker's own state agrees.
    let tr = p.tracker().unwrap();
    assert_eq!(tr.walls().len(), 1);
    assert!(tr.tracks().is_empty());
}

#[test]
fn a_pillar_passed_sideways_is_no_wall() {
    // Flying past a pillar 0.4 m to the left: the left ranger sweeps its face (an arc).
    let world = World::new().with_obstacle(Obstacle::cylinder(1.5, 0.55, 0.15));
    let mut p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [0.5, 0.0, 0.0]),
        world,
        ObstacleSource::ranger(),
        2,
    )
    .unwrap();
    fly(&mut p, 5.0, 0.01);
    let e = p.feed().get();
    assert!(e.walls.is_empty(), "{e:?}");
    assert!(!e.obstacles.is_empty());
    // Every estimate lies near the pillar (within the gate of its axis).
    for o in &e.obstacles {
        assert!(o.center[0] > 1.2 && o.center[0] < 1.8, "{o:?}");
        assert!(o.center[1] > 0.4 && o.center[1] < 1.0, "{o:?}");
        assert!(o.velocity[0].hypot(o.velocity[1]) < 0.15, "static: {o:?}");
    }
}

fn reading(t: f64, front: Option<f64>) -> RangerReading {
    RangerReading {
        t_s: t,
        ranges: [front, None, None, None, None],
    }
}

#[test]
fn tracker_forgets_and_caps_its_tracks() {
    let cfg = TrackerConfig::default();
    let mut tr = Tracker::new(cfg.clone()).unwrap();
    let s = State::at_rest([0.0, 0.0, 1.0]);
    // Seen for 1 s at 2 m, then nothing.
    for k in 0..=50 {
        tr.update(&reading(k as f64 * 0.02, Some(2.0)), &s);
    }
    // Nothing ahead (the up ranger reads the ceiling, which the tracker ignores): the front
    // ray's `None` would contradict the track, so these readings have no front ray at all...
    for k in 51..=195 {
        let r = RangerReading {
            t_s: k as f64 * 0.02,
            ranges: [None, None, None, None, Some(1.0)],
        };
        tr.update(&r, &s);
    }
    // ... and the track is kept: last seen at 1 s, reported until 1 + forget_s, then gone.
    assert_eq!(tr.estimates(3.9).obstacles.len(), 1);
    let o = tr.estimates(3.9).obstacles[0];
    assert_close(o.center[0], 2.0 + cfg.assumed_radius_m, 1e-9, "centre");
    assert_eq!(o.velocity, [0.0; 3]);
    assert!(tr.estimates(4.1).obstacles.is_empty());
    tr.update(&reading(4.1, Some(3.9)), &s);
    // The update at 4.1 s dropped it (and the hit at 3.9 m is a new, unconfirmed track).
    assert_eq!(tr.tracks().len(), 1);
    assert!(tr.estimates(4.1).obstacles.is_empty());
    let mut tr = Tracker::new(cfg.clone()).unwrap();
    // Seen at 1.5 m, then free space through it (nothing within range): dropped after
    // miss_limit readings.
    for k in 0..10 {
        tr.update(&reading(k as f64 * 0.02, Some(1.5)), &s);
    }
    for k in 10..(10 + cfg.miss_limit - 1) {
        tr.update(&reading(k as f64 * 0.02, None), &s);
    }
    assert_eq!(tr.tracks().len(), 1);
    tr.update(&reading(1.0, Some(3.5)), &s);
    assert_eq!(
        tr.tracks().len(),
        1,
        "the old track gone, the new hit a new one"
    );
    assert_close(tr.tracks()[0].center_xy[0], 3.65, 1e-9, "new track");
    let mut tr = Tracker::new(cfg.clone()).unwrap();
    // A single hit is not confirmed yet (confirm_hits = 2).
    tr.update(&reading(6.02, Some(1.0)), &s);
    assert!(tr.estimates(6.02).obstacles.is_empty());
    tr.update(&reading(6.04, Some(1.0)), &s);
    assert_eq!(tr.estimates(6.04).obstacles.len(), 1);
    // Ten distinct objects 1 m away, 36 degrees apart (the drone turning): at most
    // max_tracks, the two oldest dropped.
    let mut tr = Tracker::new(cfg.clone()).unwrap();
    let yawed = |k: usize| {
        let h = 0.5 * (k as f64 * 36f64).to_radians();
        State {
            quat: [h.cos(), 0.0, 0.0, h.sin()],
            ..s
        }
    };
    for k in 0..10 {
        tr.update(&reading(k as f64 * 0.02, Some(1.0)), &yawed(k));
    }
    assert_eq!(tr.tracks().len(), cfg.max_tracks);
    let oldest = tr
        .tracks()
        .iter()
        .map(|k| k.last_seen_s)
        .fold(f64::INFINITY, f64::min);
    assert_close(oldest, 0.04, 1e-12, "oldest kept");
    // Bad settings are refused, naming the field.
    let bad = TrackerConfig {
        forget_s: f64::NAN,
        ..TrackerConfig::default()
    };
    assert!(Tracker::new(bad).unwrap_err().contains("tracker.forget_s"));
}

#[test]
fn up_ranger_and_floor_hits_are_ignored() {
    let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
    let s = State::at_rest([0.0, 0.0, 1.0]);
    for k in 0..20 {
        let r = RangerReading {
            t_s: k as f64 * 0.02,
            ranges: [None, None, None, None, Some(0.5)],
        };
        tr.update(&r, &s);
    }
    // Pitched 45 degrees nose down, the front ranger's floor hits.
    let h = core::f64::consts::FRAC_PI_8;
    let pitched = State {
        quat: [h.cos(), 0.0, h.sin(), 0.0],
        ..s
    };
    for k in 20..40 {
        tr.update(&reading(k as f64 * 0.02, Some(2f64.sqrt())), &pitched);
    }
    assert!(tr.estimates(1.0).is_empty());
}

// --- The obstacle plant ---------------------------------------------------------------------

#[test]
fn obstacle_plant_records_the_closest_approach() {
    // Along x at 1 m/s past a ball 0.5 m to the side: closest at t = 2 s,
    // 0.5 - 0.2 - 0.05 = 0.25 m.
    let ball = Obstacle::sphere([2.0, 0.5, 1.0], 0.2);
    let mut p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        World::new().with_obstacle(ball),
        ObstacleSource::Truth,
        1,
    )
    .unwrap();
    // At the start: 2.06 - 0.25.
    assert_close(
        p.min_clearance_m(),
        (4.0f64 + 0.25).sqrt() - 0.25,
        1e-12,
        "initial clearance",
    );
    fly(&mut p, 4.0, 0.01);
    assert_close(p.min_clearance_m(), 0.25, 1e-3, "closest approach");
    assert_eq!(p.collided(), None);
    assert_eq!(p.halted(), None);
    assert!(p.readings().is_empty());
    // The truth feed: the world at t_s = 4 s, centre at t_s.
    let e: Estimates = p.feed().get();
    assert_close(e.t_s, 4.0, 1e-9, "t_s");
    assert_eq!(e.obstacles, vec![ball]);
    // Bigger body, smaller clearance.
    let p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        World::new().with_obstacle(ball),
        ObstacleSource::Truth,
        1,
    )
    .unwrap()
    .with_body_radius_m(0.1)
    .unwrap();
    assert_close(p.body_radius_m(), 0.1, 0.0, "body radius");
    assert_close(
        p.min_clearance_m(),
        (4.0f64 + 0.25).sqrt() - 0.3,
        1e-12,
        "initial clearance, bigger body",
    );
}

#[test]
fn truth_feed_moves_with_the_obstacles() {
    let w = scenario::world_of("crossing").unwrap();
    let mut p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [0.0; 3]),
        w.clone(),
        ObstacleSource::Truth,
        1,
    )
    .unwrap();
    fly(&mut p, 1.0, 0.01);
    let e = p.feed().get();
    assert_close(e.t_s, 1.0, 1e-9, "t_s");
    let c = e.obstacles[0].center_at(2.0 - e.t_s);
    let truth = w.obstacles[0].center_at(2.0);
    for i in 0..3 {
        assert_close(c[i], truth[i], 1e-9, "predicted centre");
    }
}

#[test]
fn obstacle_plant_halts_on_collision() {
    // The body reaches 0.25 m from the ball's centre (0.1 m off the path) at
    // x = 2 - sqrt(0.25^2 - 0.1^2).
    let ball = Obstacle::sphere([2.0, 0.1, 1.0], 0.2);
    let mut p = ObstaclePlant::new(
        flying([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        World::new().with_obstacle(ball),
        ObstacleSource::ranger(),
        1,
    )
    .unwrap();
    fly(&mut p, 4.0, 0.01);
    let t_hit = 2.0 - (0.0625f64 - 0.01).sqrt();
    let (t, why) = p.halted().unwrap();
    assert_eq!(why, "collision");
    assert!(t >= t_hit && t <= t_hit + 0.005 + 1e-9, "{t} vs {t_hit}");
    assert_eq!(p.collided(), Some(t));
    assert!(p.min_clearance_m() < 0.0 && p.min_clearance_m() > -0.006);
    // Frozen at the collision.
    assert_close(p.state().pos[0], t, 1e-9, "stopped");
    assert_close(p.time_s(), t, 1e-9, "clock stopped");
}

#[test]
fn bad_worlds_and_settings_are_refused() {
    let bad = World::new().with_obstacle(Obstacle::sphere([0.0; 3], -0.1));
    let e =
        ObstaclePlant::new(flying([0.0; 3], [0.0; 3]), bad, ObstacleSource::Truth, 1).unwrap_err();
    assert!(e.contains("world.obstacles[0]"), "{e}");
    let src = ObstacleSource::Ranger(
        RangerConfig {
            rate_hz: 0.0,
            ..RangerConfig::default()
        },
        TrackerConfig::default(),
    );
    let e = ObstaclePlant::new(flying([0.0; 3], [0.0; 3]), World::new(), src, 1).unwrap_err();
    assert!(e.contains("ranger.rate_hz"), "{e}");
    let p = ObstaclePlant::new(
        flying([0.0; 3], [0.0; 3]),
        World::new(),
        ObstacleSource::Truth,
        1,
    )
    .unwrap();
    let e = p.with_body_radius_m(-1.0).unwrap_err();
    assert!(e.contains("body_radius_m"), "{e}");
}

// --- The obstacle scenarios -----------------------------------------------------------------

#[test]
fn obstacle_scenarios_run_into_their_worlds() {
    for name in OBSTACLE_NAMES {
        let s = Scenario::by_name(name).expect(name);
        let w = scenario::world_of(name).expect(name);
        assert_eq!(s.name, name);
        assert!(scenario::describe(name).is_some(), "{name}");
        assert!(!scenario::NAMES.contains(&name));
        // At rest, level, at the reference's start, and well clear.
        let r0 = s.reference.sample(0.0);
        assert_eq!(s.initial.pos, r0.pos, "{name}");
        assert_eq!(s.initial.vel, [0.0; 3]);
        assert_eq!(s.initial.quat, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(r0.vel, [0.0; 3]);
        let c0 = w.clearance(&s.initial.pos, 0.0) - 0.05;
        assert!(c0 > 0.3, "{name}: starts {c0} m clear");
        // Followed exactly, the reference collides.
        let steps = (s.duration_s * 1000.0) as usize;
        let min = (0..=steps)
            .map(|k| {
                let t = k as f64 * 1e-3;
                w.clearance(&s.reference.sample(t).pos, t) - 0.05
            })
            .fold(f64::INFINITY, f64::min);
        assert!(min < -0.09, "{name}: reference clearance {min}");
        // At rest at the end, settled window after the motion.
        let end = s.reference.sample(s.duration_s);
        assert!(end.vel.iter().all(|v| v.abs() < 1e-9), "{name}: {end:?}");
        assert!(s.settled_from_s > 5.0 && s.settled_from_s < s.duration_s);
        let done = s.reference.duration_s().unwrap();
        assert!(
            done <= s.settled_from_s + 1e-9 && done < s.duration_s,
            "{name}"
        );
    }
}

#[test]
fn obstacle_scenario_geometry_as_documented() {
    // Peak speeds: 0.9, 0.6 and 0.5 m/s along x.
    for (name, v) in [("pillar", 0.9), ("crossing", 0.6), ("corridor", 0.5)] {
        let s = Scenario::by_name(name).unwrap();
        let peak = (0..=12_000)
            .map(|k| s.reference.sample(k as f64 * 1e-3).vel[0])
            .fold(0.0, f64::max);
        assert_close(peak, v, 1e-9, name);
    }
    // Pillar: x = 2 at 2.97 s; crossing: x = 1.95 at 4 s, the ball's centre at (2, 0, 1).
    let p = Scenario::pillar();
    let t = 1.5 + (2.0 - 0.675) / 0.9;
    assert_close(p.reference.sample(t).pos[0], 2.0, 1e-9, "pillar passage");
    let c = Scenario::crossing();
    assert_close(
        c.reference.sample(4.0).pos[0],
        1.95,
        1e-9,
        "crossing passage",
    );
    let ball = scenario::world_of("crossing").unwrap().obstacles[0];
    let at4 = ball.center_at(4.0);
    assert_close(at4[0], 2.0, 1e-12, "ball x");
    assert_close(at4[1], 0.0, 1e-12, "ball y");
    // Corridor: weaves to +-0.6 m between walls at +-0.5 m; ends at (4.5, 0, 1).
    let k = Scenario::corridor();
    let ymax = (0..=12_000)
        .map(|i| k.reference.sample(i as f64 * 1e-3).pos[1].abs())
        .fold(0.0, f64::max);
    assert_close(ymax, 0.6, 1e-6, "weave amplitude");
    let end = k.reference.sample(12.0).pos;
    assert_close(end[0], 4.5, 1e-9, "corridor end x");
    assert_close(end[1], 0.0, 1e-9, "corridor end y");
    let walls = scenario::world_of("corridor").unwrap().walls;
    assert_eq!(walls.len(), 2);
    assert_close(walls[0].distance(&[1.0, 0.0, 1.0]), 0.5, 1e-12, "left wall");
    assert_close(
        walls[1].distance(&[1.0, 0.0, 1.0]),
        0.5,
        1e-12,
        "right wall",
    );
}

#[test]
fn weave_derivatives_agree_with_finite_differences() {
    let k = Scenario::corridor();
    let h = 1e-4;
    for t in [0.7, 2.0, 4.3, 8.9, 10.0] {
        let a = k.reference.sample(t - h);
        let b = k.reference.sample(t + h);
        let m = k.reference.sample(t);
        for i in 0..3 {
            let d = |f: fn(&nanompc_traj::Sample) -> [f64; 3]| (f(&b)[i] - f(&a)[i]) / (2.0 * h);
            assert_close(d(|s| s.pos), m.vel[i], 1e-6, "velocity");
            assert_close(d(|s| s.vel), m.acc[i], 1e-5, "acceleration");
            assert_close(d(|s| s.acc), m.jerk[i], 1e-4, "jerk");
            assert_close(d(|s| s.jerk), m.snap[i], 1e-3, "snap");
        }
    }
    // The straight cruise is continuous up to jerk at its joins (ramp end at 1.5 s).
    let p = Scenario::pillar();
    let (a, b) = (
        p.reference.sample(1.5 - 1e-9),
        p.reference.sample(1.5 + 1e-9),
    );
    assert_close(a.vel[0], b.vel[0], 1e-6, "velocity at the join");
    assert_close(a.acc[0], b.acc[0], 1e-6, "acceleration at the join");
    assert_close(a.jerk[0], b.jerk[0], 1e-5, "jerk at the join");
}

/// A plant that follows a scenario's reference exactly (level).
struct Follower {
    scenario: Scenario,
    t: f64,
}

impl Plant for Follower {
    fn state(&self) -> State {
        let r = self.scenario.reference.sample(self.t);
        State {
            vel: r.vel,
            ..State::at_rest(r.pos)
        }
    }

    fn advance(&mut self, _cmd: &Command, dt: f64) {
        self.t += dt;
    }
}

#[test]
fn the_deck_sees_each_scenario_s_obstacle_before_the_reference_hits_it() {
    for name in OBSTACLE_NAMES {
        let s = Scenario::by_name(name).unwrap();
        let world = s.world.clone().expect(name);
        assert_eq!(Some(&world), scenario::world_of(name).as_ref());
        let mut p = ObstaclePlant::new(
            Follower {
                scenario: s,
                t: 0.0,
            },
            world.clone(),
            ObstacleSource::ranger(),
            1,
        )
        .unwrap();
        fly(&mut p, 12.0, 0.01);
        let (t_hit, why) = p.halted().expect(name);
        assert_eq!(why, "collision");
        let e = p.feed().get();
        let pos = p.state().pos;
        match name {
            "pillar" => {
                // At x = 2 - sqrt(0.2^2 - 0.05^2) on the cruise (2.757 s); the pillar was seen
                // from the start, as one cylinder.
                let t = 1.5 + (2.0 - 0.0375f64.sqrt() - 0.675) / 0.9;
                assert!(t_hit >= t && t_hit <= t + 0.005 + 1e-9, "{t_hit} vs {t}");
                assert_eq!(e.obstacles.len(), 1, "{e:?}");
                assert!(e.walls.is_empty());
                let o = world.obstacles[0];
                assert_close(
                    e.clearance(&pos, t_hit),
                    o.distance(&pos, t_hit),
                    0.05,
                    name,
                );
            }
            "crossing" => {
                // Contact when |(4 - 0.5 t - 0.6 (t - 0.75), -0.48 + 0.12 t)| = 0.25 (the
                // ball's edge reached the front ray 1.9 m ahead at 2.33 s): estimated by then,
                // within 10 cm of the true clearance.
                let t = 3.819;
                assert!(t_hit >= t - 0.002 && t_hit <= t + 0.006, "{t_hit} vs {t}");
                assert_eq!(e.obstacles.len(), 1, "{e:?}");
                let truth = world.obstacles[0].distance(&pos, t_hit);
                assert_close(e.clearance(&pos, t_hit), truth, 0.1, "crossing: clearance");
            }
            "corridor" => {
                // Both walls fitted while weaving, before the reference leaves the corridor.
                assert!(t_hit > 1.0, "{t_hit}");
                assert_eq!(e.walls.len(), 2, "{e:?}");
                for w in &world.walls {
                    let est = e
                        .walls
                        .iter()
                        .find(|x| x.normal[1] * w.normal[1] > 0.0)
                        .expect("both sides");
                    let cos = est.normal[0] * w.normal[0] + est.normal[1] * w.normal[1];
                    assert!(cos.min(1.0).acos().to_degrees() < 3.0, "{est:?}");
                    assert_close(est.distance(&pos), w.distance(&pos), 0.03, "corridor wall");
                }
            }
            _ => unreachable!(),
        }
    }
}
