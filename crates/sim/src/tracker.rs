//! From ranger readings to obstacle estimates for the controller: point tracks (vertical
//! cylinders with a velocity) and walls fitted to a side ranger's hits.
//!
//! ## What it assumes
//! - The pose given with each reading is right (the tracker places hits with it; an estimate
//!   lagging the truth by the plant's latency puts the hits slightly towards the drone, which
//!   errs on the safe side for an approach).
//! - Everything a horizontal ranger hits is a vertical pillar (a cylinder unbounded in z) or a
//!   vertical wall. A ranger cannot tell a ball from a pillar, so a sphere is estimated as a
//!   cylinder: conservative (the controller may not fly over or under it).
//! - An obstacle is at least as large as it looks: a hit becomes a cylinder of
//!   `assumed_radius_m` whose centre is the hit point pushed back along the ray by that radius,
//!   so the estimated surface passes through the hit point (the true surface), and lies beyond
//!   it only where the true obstacle is larger than assumed.
//!
//! ## Point tracks
//! Each hit of the front, back, left or right ranger (the `up` ranger is ignored: no ceilings
//! here; hits below `floor_margin_m`, the floor, too) gives a measured centre, the hit pushed
//! back along the ray by `R = assumed_radius_m`. It joins the track whose predicted centre is
//! nearest within `gate_m` (horizontal distance) or starts a new one there; when `max_tracks`
//! are alive, the one seen longest ago (then: farthest from the drone) is dropped.
//!
//! A track is an alpha-beta filter on the horizontal centre: `c <- c_pred + alpha r`,
//! `v <- v + (beta / dt) (r . u) u / (1 + (s / sweep_speed_m_s)^2)`, with the residual
//! `r = measured - predicted`, `u` the ray's horizontal direction and `s` the drone's speed
//! across the ray. A single ranger measures range only, so only the residual's component along
//! the ray updates the velocity: the motion of an obstacle across a ray is not observable from
//! that ray (a crossing obstacle is seen where and when it crosses the rays, with the velocity
//! component along them). And while the ray sweeps sideways over a curved surface, the range
//! changes with the curvature, not with any motion (a pillar passed by the side ranger is first
//! hit on its edge, then nearer, then on its other edge): the velocity gain falls with the
//! sweep speed so that a resting pillar passed at 0.5 m/s does not look like it moves.
//!
//! Speeds below `static_speed_m_s` are reported as zero, speeds are clamped to
//! `max_speed_m_s`. A track unseen for more than `coast_s` is reported at rest where it was
//! predicted `coast_s` after its last hit (an obstacle that left the rays is kept where it was
//! last believed to be, not extrapolated on an unobserved velocity). A track is reported once
//! it has `confirm_hits` hits and dropped `forget_s` after its last hit, or after `miss_limit`
//! consecutive rays that passed through its core (within `R / 2` of its centre) and measured
//! free space more than `miss_margin_m` beyond its near surface (a reading `None` counts as free space up to
//! `free_range_m`).
//!
//! ## Walls
//! Each side ranger (front, back, left, right) keeps its recent hits (the last
//! `wall_history_s`, restarted when a hit jumps by more than `gate_m` from the previous one).
//! When at least `wall_min_hits` of them spread over at least `wall_min_length_m` along their
//! principal line (total least squares in the horizontal plane) with an RMS distance to it of at
//! most `wall_tol_m`, and the line is not within 30 degrees of the rays (hits along a ray are
//! one object moving along it, not a wall), they are a vertical wall through that line, normal
//! towards the drone. A fit that agrees with a known wall (normals within 15 degrees, centroid
//! within `wall_gate_m` of its plane) replaces it; the wall's known extent along its line is
//! the union of the fits' and the hits it absorbed. Later hits within `wall_gate_m` of a wall's
//! plane and within `gate_m` of its extent belong to it and make no point tracks, and point
//! tracks centred there are removed. Walls are forgotten like tracks; at most `max_walls`.
//!
//! ## Where it fails
//! - A reported wall is the whole plane (the controller's half-space): it blocks the way past
//!   the end of a short wall segment, and it swallows a pillar standing against it.
//! - Obstacles thinner than the gap between rays go unseen between them; an obstacle larger
//!   than `assumed_radius_m` seen only on its edge is estimated too small on the far side.
//! - Two obstacles closer than `gate_m` become one track.
//! - An obstacle crossing a ray that is not sweeping makes the range dip and rise as the ray
//!   passes over its curved face: a spurious velocity along the ray while it crosses. The
//!   drone's own turning (yaw rate) sweeps the rays too and is not compensated.
//! - A forgotten obstacle is gone: an obstacle left behind and out of view for `forget_s` is no
//!   longer avoided if the drone turns back before seeing it again.

use crate::plant::State;
use crate::ranger::{RANGERS, RangerReading, UP, ranger_direction};
use nanompc_quad::{Obstacle, Wall};
use std::collections::VecDeque;

/// What the controller is told about the obstacles.
///
/// Convention: every obstacle's `center` is its centre at time `t_s` (not at time 0), so a
/// consumer at time `t` predicting `tau` seconds ahead uses `center_at(t + tau - t_s)`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Estimates {
    /// Time in s the centres refer to.
    pub t_s: f64,
    /// Spheres and vertical cylinders (centres at `t_s`).
    pub obstacles: Vec<Obstacle<f64>>,
    /// Walls (planes, normals into free space).
    pub walls: Vec<Wall<f64>>,
}

impl Estimates {
    /// The truth of `world` at time `t_s` (for controllers given the true obstacles).
    pub fn truth(world: &crate::world::World, t_s: f64) -> Self {
        Self {
            t_s,
            obstacles: world.obstacles.iter().map(|o| o.predicted(t_s)).collect(),
            walls: world.walls.clone(),
        }
    }

    /// Whether there is nothing to avoid.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty() && self.walls.is_empty()
    }

    /// The smallest signed distance in m from `p` to an estimated surface at time `t`
    /// (`+inf` if there is none).
    pub fn clearance(&self, p: &[f64; 3], t: f64) -> f64 {
        let o = self.obstacles.iter().map(|o| o.distance(p, t - self.t_s));
        let w = self.walls.iter().map(|w| w.distance(p));
        o.chain(w).fold(f64::INFINITY, f64::min)
    }
}

/// Settings of the [`Tracker`] (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Radius in m given to a point-like detection.
    pub assumed_radius_m: f64,
    /// Association gate in m (horizontal distance between a measured and a predicted centre).
    pub gate_m: f64,
    /// Largest number of point tracks.
    pub max_tracks: usize,
    /// A track or wall not seen for this long is dropped, s.
    pub forget_s: f64,
    /// Position gain of the alpha-beta filter, in (0, 1].
    pub alpha: f64,
    /// Velocity gain of the alpha-beta filter, in [0, 1).
    pub beta: f64,
    /// Sideways speed of a ray (the drone's velocity across it) at which the velocity gain is
    /// halved, m/s.
    pub sweep_speed_m_s: f64,
    /// Speeds below this are reported as zero, m/s.
    pub static_speed_m_s: f64,
    /// Speeds are clamped to this, m/s.
    pub max_speed_m_s: f64,
    /// Hits before a track is reported.
    pub confirm_hits: usize,
    /// A track unseen for longer is reported at rest, s.
    pub coast_s: f64,
    /// Consecutive rays through a track that saw free space beyond it before it is dropped.
    pub miss_limit: usize,
    /// Free space a ray must see beyond a track's near surface to count as a miss, m.
    pub miss_margin_m: f64,
    /// Free space a reading of `None` (nothing within range) stands for, m.
    pub free_range_m: f64,
    /// Hits below this height are the floor and ignored, m.
    pub floor_margin_m: f64,
    /// Fewest hits for a wall fit.
    pub wall_min_hits: usize,
    /// Shortest spread of a wall fit's hits along its line, m.
    pub wall_min_length_m: f64,
    /// Largest RMS distance of a wall fit's hits to its line, m.
    pub wall_tol_m: f64,
    /// How far back a side ranger's hits are kept for wall fits, s.
    pub wall_history_s: f64,
    /// Hits and fits within this distance of a wall's plane belong to it, m.
    pub wall_gate_m: f64,
    /// Largest number of walls.
    pub max_walls: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            assumed_radius_m: 0.15,
            gate_m: 0.35,
            max_tracks: 8,
            forget_s: 3.0,
            alpha: 0.2,
            beta: 0.02,
            sweep_speed_m_s: 0.1,
            static_speed_m_s: 0.1,
            max_speed_m_s: 3.0,
            confirm_hits: 2,
            coast_s: 0.5,
            miss_limit: 5,
            miss_margin_m: 0.1,
            free_range_m: 2.0,
            floor_margin_m: 0.05,
            wall_min_hits: 5,
            wall_min_length_m: 0.3,
            wall_tol_m: 0.03,
            wall_history_s: 2.0,
            wall_gate_m: 0.1,
            max_walls: 4,
        }
    }
}

impl TrackerConfig {
    /// Checks every field; the error names the field and its valid range.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("assumed_radius_m", self.assumed_radius_m),
            ("gate_m", self.gate_m),
            ("forget_s", self.forget_s),
            ("max_speed_m_s", self.max_speed_m_s),
            ("sweep_speed_m_s", self.sweep_speed_m_s),
            ("wall_min_length_m", self.wall_min_length_m),
            ("wall_tol_m", self.wall_tol_m),
            ("wall_history_s", self.wall_history_s),
            ("wall_gate_m", self.wall_gate_m),
            ("miss_margin_m", self.miss_margin_m),
            ("free_range_m", self.free_range_m),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!(
                    "tracker.{name} must be positive and finite (got {v})"
                ));
            }
        }
        let non_negative = [
            ("static_speed_m_s", self.static_speed_m_s),
            ("floor_margin_m", self.floor_margin_m),
            ("coast_s", self.coast_s),
        ];
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("tracker.{name} must be >= 0 and finite (got {v})"));
            }
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(format!(
                "tracker.alpha must be in (0, 1] (got {})",
                self.alpha
            ));
        }
        if !(self.beta >= 0.0 && self.beta < 1.0) {
            return Err(format!(
                "tracker.beta must be in [0, 1) (got {})",
                self.beta
            ));
        }
        let counts = [
            ("max_tracks", self.max_tracks),
            ("confirm_hits", self.confirm_hits),
            ("miss_limit", self.miss_limit),
            ("max_walls", self.max_walls),
        ];
        for (name, v) in counts {
            if !(1..=1000).contains(&v) {
                return Err(format!("tracker.{name} must be in 1..=1000 (got {v})"));
            }
        }
        if !(self.wall_min_hits >= 3 && self.wall_min_hits <= 10_000) {
            return Err(format!(
                "tracker.wall_min_hits must be in 3..=10000 (got {})",
                self.wall_min_hits
            ));
        }
        Ok(())
    }
}

/// One point track (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Track {
    /// Horizontal centre at `last_seen_s`, m.
    pub center_xy: [f64; 2],
    /// Height of the last hit, m.
    pub z_m: f64,
    /// Horizontal velocity estimate, m/s.
    pub velocity_xy: [f64; 2],
    /// Time of the last hit, s.
    pub last_seen_s: f64,
    /// Number of hits.
    pub hits: usize,
    /// Consecutive rays that saw free space through it.
    pub misses: usize,
}

impl Track {
    /// The predicted horizontal centre at `t` (with the filter's velocity).
    fn predict(&self, t: f64) -> [f64; 2] {
        let dt = t - self.last_seen_s;
        [
            self.center_xy[0] + self.velocity_xy[0] * dt,
            self.center_xy[1] + self.velocity_xy[1] * dt,
        ]
    }
}

/// One wall estimate (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallTrack {
    /// The plane.
    pub wall: Wall<f64>,
    /// Known extent along the wall's line: signed distances from `wall.point` along
    /// `(-n_y, n_x)`, m.
    pub extent_m: [f64; 2],
    /// Time of the last fit or absorbed hit, s.
    pub last_seen_s: f64,
}

impl WallTrack {
    fn along(&self, p: &[f64; 2]) -> f64 {
        let n = &self.wall.normal;
        (p[0] - self.wall.point[0]) * -n[1] + (p[1] - self.wall.point[1]) * n[0]
    }

    /// Whether horizontal point `p` at height `z` is within `gate` of the plane and within
    /// `margin` of the known extent.
    fn holds(&self, p: &[f64; 2], z: f64, gate: f64, margin: f64) -> bool {
        let s = self.along(p);
        self.wall.distance(&[p[0], p[1], z]).abs() < gate
            && s >= self.extent_m[0] - margin
            && s <= self.extent_m[1] + margin
    }
}

/// A ranger's ray in the horizontal plane: origin and unit direction.
#[derive(Clone, Copy, Debug)]
struct Ray {
    o: [f64; 2],
    u: [f64; 2],
}

impl Ray {
    /// The unit vector across the ray (`u` turned by +90 degrees).
    fn across(&self) -> [f64; 2] {
        [-self.u[1], self.u[0]]
    }

    /// `c`'s distances along and across the ray.
    fn coordinates(&self, c: &[f64; 2]) -> (f64, f64) {
        let rel = [c[0] - self.o[0], c[1] - self.o[1]];
        let p = self.across();
        (
            rel[0] * self.u[0] + rel[1] * self.u[1],
            rel[0] * p[0] + rel[1] * p[1],
        )
    }
}

/// A side ranger's recent hit: time, horizontal point, horizontal ray direction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Hit {
    t: f64,
    p: [f64; 2],
    u: [f64; 2],
}

/// A line fitted to hits.
struct LineFit {
    centroid: [f64; 2],
    /// Unit direction of the line.
    dir: [f64; 2],
    /// Extent along `dir` from the centroid.
    extent: [f64; 2],
    rms: f64,
    /// |cos| of the angle between the line and the mean ray direction.
    along_rays: f64,
}

/// Total least squares line through `hits` (at least 2).
fn fit_line(hits: &VecDeque<Hit>) -> LineFit {
    let n = hits.len() as f64;
    let mut m = [0.0; 2];
    let mut u = [0.0; 2];
    for h in hits {
        m[0] += h.p[0] / n;
        m[1] += h.p[1] / n;
        u[0] += h.u[0];
        u[1] += h.u[1];
    }
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for h in hits {
        let (dx, dy) = (h.p[0] - m[0], h.p[1] - m[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let dir = [th.cos(), th.sin()];
    let (mut lo, mut hi, mut ss) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for h in hits {
        let (dx, dy) = (h.p[0] - m[0], h.p[1] - m[1]);
        let s = dx * dir[0] + dy * dir[1];
        let r = -dx * dir[1] + dy * dir[0];
        lo = lo.min(s);
        hi = hi.max(s);
        ss += r * r;
    }
    let un = (u[0] * u[0] + u[1] * u[1]).sqrt();
    let along_rays = if un > 0.0 {
        ((u[0] * dir[0] + u[1] * dir[1]) / un).abs()
    } else {
        1.0
    };
    LineFit {
        centroid: m,
        dir,
        extent: [lo, hi],
        rms: (ss / n).sqrt(),
        along_rays,
    }
}

/// cos(30 deg): a wall's line must be further than this from the rays.
const ALONG_RAYS_MAX: f64 = 0.866;
/// cos(15 deg): a fit whose normal is within this of a wall's updates it.
const SAME_WALL_COS: f64 = 0.966;
/// Rays steeper than this (horizontal part below 0.3) are not used.
const MIN_HORIZONTAL: f64 = 0.3;
/// Hits kept per ranger for wall fits, at most.
const HISTORY_MAX: usize = 256;

/// The tracker (module docs).
#[derive(Clone, Debug)]
pub struct Tracker {
    cfg: TrackerConfig,
    tracks: Vec<Track>,
    walls: Vec<WallTrack>,
    history: [VecDeque<Hit>; UP],
}

impl Tracker {
    /// A tracker of `cfg`; an invalid `cfg` is an error naming the field
    /// ([`TrackerConfig::validate`]).
    pub fn new(cfg: TrackerConfig) -> Result<Self, String> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            tracks: Vec::new(),
            walls: Vec::new(),
            history: Default::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The point tracks alive (reported or not yet confirmed).
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The walls alive.
    pub fn walls(&self) -> &[WallTrack] {
        &self.walls
    }

    /// Takes in `reading`, taken from the pose of `state` (module docs).
    pub fn update(&mut self, reading: &RangerReading, state: &State) {
        let t = reading.t_s;
        if !(t.is_finite() && state.pos.iter().all(|v| v.is_finite())) {
            return;
        }
        self.forget(t);
        let drone = [state.pos[0], state.pos[1]];
        for i in 0..RANGERS {
            if i == UP {
                continue;
            }
            let d = ranger_direction(&state.quat, i);
            let h = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if h < MIN_HORIZONTAL {
                continue;
            }
            let u = [d[0] / h, d[1] / h];
            let ray = Ray { o: drone, u };
            let r = reading.ranges[i].filter(|r| r.is_finite() && *r >= 0.0);
            let Some(r) = r else {
                self.free_space(t, &ray, self.cfg.free_range_m, None);
                continue;
            };
            let p3: [f64; 3] = core::array::from_fn(|k| state.pos[k] + r * d[k]);
            if p3[2] < self.cfg.floor_margin_m {
                // The floor: free space up to it.
                self.free_space(t, &ray, r * h, None);
                continue;
            }
            let p = [p3[0], p3[1]];
            self.record(i, Hit { t, p, u }, &drone, p3[2]);
            let margin = self.cfg.gate_m;
            let gate = self.cfg.wall_gate_m;
            if let Some(w) = self
                .walls
                .iter_mut()
                .find(|w| w.holds(&p, p3[2], gate, margin))
            {
                let s = w.along(&p);
                w.extent_m = [w.extent_m[0].min(s), w.extent_m[1].max(s)];
                w.last_seen_s = t;
                self.free_space(t, &ray, r * h, None);
                continue;
            }
            let p = ray.across();
            let sweep = (state.vel[0] * p[0] + state.vel[1] * p[1]).abs();
            let k = self.associate(t, &ray, r * h, p3[2], sweep);
            self.free_space(t, &ray, r * h, Some(k));
        }
        let limit = self.cfg.miss_limit;
        self.tracks.retain(|k| k.misses < limit);
    }

    /// Counts a miss for every track (but `skip`) whose core the ray passes through with free
    /// space `free_m` reaching more than `miss_margin_m` beyond its near surface.
    fn free_space(&mut self, t: f64, ray: &Ray, free_m: f64, skip: Option<usize>) {
        let r = self.cfg.assumed_radius_m;
        let margin = self.cfg.miss_margin_m;
        let coast = self.cfg.coast_s;
        for (k, tr) in self.tracks.iter_mut().enumerate() {
            if Some(k) == skip {
                continue;
            }
            let c = tr.predict(t.min(tr.last_seen_s + coast));
            let (a, e) = ray.coordinates(&c);
            if a > 0.0 && e.abs() < 0.5 * r && a - (r * r - e * e).sqrt() + margin < free_m {
                tr.misses += 1;
            }
        }
    }

    /// Drops tracks and walls not seen for `forget_s` before `t`.
    fn forget(&mut self, t: f64) {
        let f = self.cfg.forget_s;
        self.tracks.retain(|k| t - k.last_seen_s <= f);
        self.walls.retain(|w| t - w.last_seen_s <= f);
    }

    /// Feeds the horizontal range `range_m` along `ray` (hit at height `z`) to the nearest track
    /// in the gate, or starts one; returns the track's index.
    fn associate(&mut self, t: f64, ray: &Ray, range_m: f64, z: f64, sweep_m_s: f64) -> usize {
        let rad = self.cfg.assumed_radius_m;
        let u = ray.u;
        let c = [
            ray.o[0] + (range_m + rad) * u[0],
            ray.o[1] + (range_m + rad) * u[1],
        ];
        let drone = &ray.o;
        let best = self
            .tracks
            .iter()
            .enumerate()
            .map(|(k, tr)| (k, dist2(&tr.predict(t), &c)))
            .filter(|(_, d)| d.sqrt() <= self.cfg.gate_m)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, _)) = best {
            let cfg = &self.cfg;
            let tr = &mut self.tracks[k];
            let dt = t - tr.last_seen_s;
            let pred = tr.predict(t);
            let res = [c[0] - pred[0], c[1] - pred[1]];
            tr.center_xy = [pred[0] + cfg.alpha * res[0], pred[1] + cfg.alpha * res[1]];
            if dt > 1e-6 {
                // Only along the ray, and the less the faster the ray sweeps sideways.
                let along = res[0] * u[0] + res[1] * u[1];
                let q = sweep_m_s / cfg.sweep_speed_m_s;
                let g = cfg.beta / dt * along / (1.0 + q * q);
                let mut v = [tr.velocity_xy[0] + g * u[0], tr.velocity_xy[1] + g * u[1]];
                let s = (v[0] * v[0] + v[1] * v[1]).sqrt();
                if s > cfg.max_speed_m_s {
                    v = [v[0] * cfg.max_speed_m_s / s, v[1] * cfg.max_speed_m_s / s];
                }
                tr.velocity_xy = v;
            }
            tr.z_m = z;
            tr.last_seen_s = t;
            tr.hits += 1;
            tr.misses = 0;
            return k;
        }
        if self.tracks.len() >= self.cfg.max_tracks {
            // Drop the one seen longest ago, then the farthest.
            if let Some((k, _)) = self.tracks.iter().enumerate().max_by(|a, b| {
                let ka = (-a.1.last_seen_s, dist2(&a.1.center_xy, drone));
                let kb = (-b.1.last_seen_s, dist2(&b.1.center_xy, drone));
                ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
            }) {
                self.tracks.remove(k);
            }
        }
        self.tracks.push(Track {
            center_xy: c,
            z_m: z,
            velocity_xy: [0.0; 2],
            last_seen_s: t,
            hits: 1,
            misses: 0,
        });
        self.tracks.len() - 1
    }

    /// Adds a side ranger's hit to its history and fits a wall to it (module docs).
    fn record(&mut self, i: usize, hit: Hit, drone: &[f64; 2], z: f64) {
        let cfg = &self.cfg;
        let hist = &mut self.history[i];
        if let Some(last) = hist.back()
            && dist2(&last.p, &hit.p).sqrt() > cfg.gate_m
        {
            hist.clear();
        }
        hist.push_back(hit);
        while hist.len() > HISTORY_MAX
            || hist
                .front()
                .is_some_and(|h| hit.t - h.t > cfg.wall_history_s)
        {
            hist.pop_front();
        }
        if hist.len() < cfg.wall_min_hits {
            return;
        }
        let f = fit_line(hist);
        if f.extent[1] - f.extent[0] < cfg.wall_min_length_m
            || f.rms > cfg.wall_tol_m
            || f.along_rays > ALONG_RAYS_MAX
        {
            return;
        }
        // Normal perpendicular to the line, towards the drone.
        let mut n = [-f.dir[1], f.dir[0]];
        let to_drone = [drone[0] - f.centroid[0], drone[1] - f.centroid[1]];
        if n[0] * to_drone[0] + n[1] * to_drone[1] < 0.0 {
            n = [-n[0], -n[1]];
        }
        let point = [f.centroid[0], f.centroid[1], z];
        let Some(wall) = Wall::new(point, [n[0], n[1], 0.0]) else {
            return;
        };
        // The fit's extent in the new wall's coordinate along (-n_y, n_x).
        let sign = -n[1] * f.dir[0] + n[0] * f.dir[1];
        let (a, b) = (f.extent[0] * sign, f.extent[1] * sign);
        let mut fresh = WallTrack {
            wall,
            extent_m: [a.min(b), a.max(b)],
            last_seen_s: hit.t,
        };
        let same = self.walls.iter().position(|w| {
            let c = w.wall.normal[0] * n[0] + w.wall.normal[1] * n[1];
            c >= SAME_WALL_COS && w.wall.distance(&point).abs() < cfg.wall_gate_m
        });
        if let Some(k) = same {
            let old = self.walls[k];
            for s_old in old.extent_m {
                // The old extent's end points, re-expressed along the new line.
                let e = [
                    old.wall.point[0] - old.wall.normal[1] * s_old,
                    old.wall.point[1] + old.wall.normal[0] * s_old,
                ];
                let s = fresh.along(&e);
                fresh.extent_m = [fresh.extent_m[0].min(s), fresh.extent_m[1].max(s)];
            }
            self.walls[k] = fresh;
        } else {
            if self.walls.len() >= cfg.max_walls
                && let Some((k, _)) = self
                    .walls
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1.last_seen_s.total_cmp(&b.1.last_seen_s))
            {
                self.walls.remove(k);
            }
            self.walls.push(fresh);
        }
        // Point tracks on the wall (centred up to an assumed radius behind it) are the wall.
        let (r, gate, margin) = (cfg.assumed_radius_m, cfg.wall_gate_m, cfg.gate_m);
        self.tracks.retain(|k| {
            let c = [k.center_xy[0], k.center_xy[1], k.z_m];
            let d = fresh.wall.distance(&c);
            let s = fresh.along(&k.center_xy);
            let on_wall = d > -(r + gate)
                && d < gate
                && s >= fresh.extent_m[0] - margin
                && s <= fresh.extent_m[1] + margin;
            !on_wall
        });
    }

    /// The estimates at time `t` (centres predicted to `t`; tracks and walls seen within
    /// `forget_s` before `t`; tracks with at least `confirm_hits` hits).
    pub fn estimates(&self, t: f64) -> Estimates {
        let cfg = &self.cfg;
        let obstacles = self
            .tracks
            .iter()
            .filter(|k| k.hits >= cfg.confirm_hits && t - k.last_seen_s <= cfg.forget_s)
            .map(|k| {
                let v = k.velocity_xy;
                let v = if (v[0] * v[0] + v[1] * v[1]).sqrt() < cfg.static_speed_m_s {
                    [0.0; 2]
                } else {
                    v
                };
                let mut dt = t - k.last_seen_s;
                let coasting = dt > cfg.coast_s;
                if coasting {
                    dt = cfg.coast_s;
                }
                let v_report = if coasting { [0.0; 2] } else { v };
                Obstacle::cylinder(
                    k.center_xy[0] + v[0] * dt,
                    k.center_xy[1] + v[1] * dt,
                    cfg.assumed_radius_m,
                )
                .moving([v_report[0], v_report[1], 0.0])
            })
            .collect();
        let walls = self
            .walls
            .iter()
            .filter(|w| t - w.last_seen_s <= cfg.forget_s)
            .map(|w| w.wall)
            .collect();
        Estimates {
            t_s: t,
            obstacles,
            walls,
        }
    }
}

fn dist2(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_settings_name_the_field() {
        let c = TrackerConfig {
            gate_m: -1.0,
            ..TrackerConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("tracker.gate_m"));
        let c = TrackerConfig {
            max_tracks: 0,
            ..TrackerConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("tracker.max_tracks"));
        assert!(Tracker::new(TrackerConfig::default()).is_ok());
    }

    #[test]
    fn a_line_of_hits_is_fitted() {
        let hits: VecDeque<Hit> = (0..10)
            .map(|k| Hit {
                t: k as f64,
                p: [0.1 * k as f64, 0.5],
                u: [0.0, 1.0],
            })
            .collect();
        let f = fit_line(&hits);
        assert!(f.rms < 1e-12);
        assert!((f.extent[1] - f.extent[0] - 0.9).abs() < 1e-12);
        assert!(f.along_rays < 1e-12);
        assert!((f.centroid[1] - 0.5).abs() < 1e-12);
    }
}
