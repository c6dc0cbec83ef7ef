//! Obstacles streamed from a PC: up to [`MAX_OBSTACLES`] spheres (centre and radius, world
//! frame) set through the firmware's parameters (group `nmpcObs`), checked as a set, published to
//! the controller and shown in the log group `nmpcObs`.
//!
//! The interface is the parameter port, not a CRTP app channel: cfclient, cflib
//! (`param.set_value`) and Crazyswarm2 (`set_param`, the ROS parameters) all write parameters
//! without changes, and the firmware's parameter code validates each write's type and calls the
//! app; an app channel would need a client-side packer and is not reachable from Crazyswarm2.
//! A set is written field by field (`x0`, `y0`, `z0`, `r0`, ..., `n`) and committed by writing a
//! new `seq`: only then is it checked as a whole and, if it passes, taken at once, so the
//! controller never sees a half-written obstacle. A refused set is put back to the one in force
//! and the clients are told (as for the `nmpc` group).
//!
//! The app task gives the set in force to the controller's obstacle rows at every step (the
//! nearest ones first, `Task::apply_obstacles`) when the flashed controller has rows
//! (`crate::Rows`); without rows they are accepted, published ([`ObstacleExchange::latest`]) and
//! logged only.

use crate::exchange::{Reader, SeqLock, Words};
use core::sync::atomic::{AtomicU8, AtomicU32, Ordering};

/// Obstacles a set holds.
pub const MAX_OBSTACLES: usize = 4;
/// Largest distance of an obstacle's centre from the origin on any axis, m (a lab).
pub const MAX_COORD_M: f32 = 100.0;
/// Radius range, m.
pub const RADIUS_M: (f32, f32) = (0.01, 5.0);

/// `nmpc_obstacles_t`: the parameter group's storage.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Obstacles {
    /// `x, y, z, r` of obstacle `i` at `4 i .. 4 i + 4`, m.
    pub obs: [f32; 4 * MAX_OBSTACLES],
    /// The commit counter: a set is taken when it changes.
    pub seq: u32,
    /// Obstacles in use (the first `n`).
    pub n: u8,
}

/// Why a set was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObstacleRefused {
    /// More than [`MAX_OBSTACLES`].
    Count,
    /// Obstacle `i` has a centre that is not finite or beyond [`MAX_COORD_M`].
    Centre(usize),
    /// Obstacle `i` has a radius outside [`RADIUS_M`].
    Radius(usize),
}

impl Obstacles {
    /// Checks the set as a whole (only the first `n` obstacles count).
    pub fn check(&self) -> Result<(), ObstacleRefused> {
        if self.n as usize > MAX_OBSTACLES {
            return Err(ObstacleRefused::Count);
        }
        for i in 0..self.n as usize {
            let o = &self.obs[4 * i..4 * i + 4];
            if !o[..3]
                .iter()
                .all(|c| c.is_finite() && c.abs() <= MAX_COORD_M)
            {
                return Err(ObstacleRefused::Centre(i));
            }
            if !(o[3] >= RADIUS_M.0 && o[3] <= RADIUS_M.1) {
                return Err(ObstacleRefused::Radius(i));
            }
        }
        Ok(())
    }
}

/// Words of a published set.
const WORDS: usize = 4 * MAX_OBSTACLES + 2;

/// `nmpc_obs_log_t`: the log group `nmpcObs` (the set in force, its `seq`, and how many commits
/// were refused).
#[repr(C)]
#[derive(Debug)]
pub struct ObstacleLog {
    /// `x0 .. r3` (float bits).
    pub obs: [AtomicU32; 4 * MAX_OBSTACLES],
    /// `seq` of the set in force.
    pub seq: AtomicU32,
    /// Commits refused.
    pub refused: AtomicU32,
    /// Obstacles in force.
    pub n: AtomicU8,
}

impl Default for ObstacleLog {
    fn default() -> Self {
        Self::new()
    }
}

impl ObstacleLog {
    /// Nothing in force.
    pub const fn new() -> Self {
        Self {
            obs: [const { AtomicU32::new(0) }; 4 * MAX_OBSTACLES],
            seq: AtomicU32::new(0),
            refused: AtomicU32::new(0),
            n: AtomicU8::new(0),
        }
    }
}

/// The set in force, between the parameter task (writer) and the controller (reader).
#[derive(Debug)]
pub struct ObstacleExchange<'a> {
    set: SeqLock<WORDS>,
    writer: core::sync::atomic::AtomicBool,
    /// The log variables.
    pub log: &'a ObstacleLog,
}

impl<'a> ObstacleExchange<'a> {
    /// Nothing in force.
    pub const fn new(log: &'a ObstacleLog) -> Self {
        Self {
            set: SeqLock::new(),
            writer: core::sync::atomic::AtomicBool::new(false),
            log,
        }
    }

    /// Commits `o`: checked as a whole, then in force and logged. A refused set (or a second
    /// writer at the same moment, `Err(None)`) changes nothing but the refusal count.
    pub fn commit(&self, o: &Obstacles) -> Result<(), Option<ObstacleRefused>> {
        if let Err(e) = o.check() {
            let r = &self.log.refused;
            r.store(r.load(Ordering::Relaxed).wrapping_add(1), Ordering::Relaxed);
            return Err(Some(e));
        }
        if self
            .writer
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return Err(None);
        }
        let mut w = [0u32; WORDS];
        let mut c = Words::new(&mut w);
        for v in o.obs {
            c.putf(v);
        }
        c.put(o.seq).put(u32::from(o.n));
        self.set.write(&w);
        for (l, v) in self.log.obs.iter().zip(o.obs) {
            l.store(v.to_bits(), Ordering::Relaxed);
        }
        self.log.seq.store(o.seq, Ordering::Relaxed);
        self.log.n.store(o.n, Ordering::Relaxed);
        self.writer.store(false, Ordering::Release);
        Ok(())
    }

    /// The set in force (all zero before the first commit).
    pub fn latest(&self) -> Obstacles {
        let Some((seq, w)) = self.set.read(8) else {
            return Obstacles::default();
        };
        if seq == 0 {
            return Obstacles::default();
        }
        let mut r = Reader::new(&w);
        let mut o = Obstacles::default();
        for v in o.obs.iter_mut() {
            *v = r.getf();
        }
        o.seq = r.get();
        o.n = r.get() as u8;
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(x: f32, r: f32) -> Obstacles {
        let mut o = Obstacles {
            n: 1,
            seq: 1,
            ..Obstacles::default()
        };
        o.obs[..4].copy_from_slice(&[x, 0.5, 1.0, r]);
        o
    }

    #[test]
    fn a_valid_set_is_taken_and_logged_a_bad_one_refused() {
        let log = ObstacleLog::new();
        let ex = ObstacleExchange::new(&log);
        assert_eq!(ex.latest(), Obstacles::default());
        assert_eq!(ex.commit(&one(1.5, 0.3)), Ok(()));
        assert_eq!(ex.latest(), one(1.5, 0.3));
        assert_eq!(log.n.load(Ordering::Relaxed), 1);
        assert_eq!(f32::from_bits(log.obs[0].load(Ordering::Relaxed)), 1.5);
        let mut bad = one(2.0, 0.0);
        bad.seq = 2;
        assert_eq!(ex.commit(&bad), Err(Some(ObstacleRefused::Radius(0))));
        assert_eq!(ex.latest(), one(1.5, 0.3), "the set in force stays");
        assert_eq!(log.refused.load(Ordering::Relaxed), 1);
        assert_eq!(log.seq.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn the_check_covers_count_centres_and_radii() {
        assert_eq!(one(1.0, 0.2).check(), Ok(()));
        assert_eq!(one(f32::NAN, 0.2).check(), Err(ObstacleRefused::Centre(0)));
        assert_eq!(one(101.0, 0.2).check(), Err(ObstacleRefused::Centre(0)));
        assert_eq!(one(1.0, 5.5).check(), Err(ObstacleRefused::Radius(0)));
        assert_eq!(one(1.0, f32::NAN).check(), Err(ObstacleRefused::Radius(0)));
        let mut many = one(1.0, 0.2);
        many.n = 5;
        assert_eq!(many.check(), Err(ObstacleRefused::Count));
        // Unused slots are not checked.
        let mut unused = one(1.0, 0.2);
        unused.obs[4] = f32::NAN;
        assert_eq!(unused.check(), Ok(()));
    }
}
