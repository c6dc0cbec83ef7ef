//! What the 1 kHz callback hands the rate PID: the NMPC's command, or a safe one.
//!
//! | condition (checked in this order) | command |
//! |---|---|
//! | setpoint not a position setpoint (x, y, z not all `modeAbs`) | the setpoint itself, to the PID (manual flight, the supervisor's level-out and null setpoints keep their meaning) |
//! | newest solution succeeded and is at most `stale_level_ms` old | its `[T, w]` as body-rate setpoints |
//! | the last successful solution is at most `stale_off_ms` old (a solver error, or solutions late) | level: roll = pitch = 0, zero yaw rate, hover thrust |
//! | otherwise (never solved, or no success for `stale_off_ms`) | motors off: thrust 0 |
//!
//! Ages are in stabilizer steps (1 kHz, so ms), taken against the time stamp of the *state* a
//! solution was computed from, with wrapping arithmetic. `stale_off_ms` defaults to the
//! supervisor's 2 s commander time-out.

use crate::convert::{RateCommand, thrust_to_cmd};

/// Staleness limits in ms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Older than this, the NMPC's command is not used (level instead).
    pub stale_level_ms: u32,
    /// Without a successful solution for this long, the motors are stopped.
    pub stale_off_ms: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            stale_level_ms: 100,
            stale_off_ms: 2000,
        }
    }
}

/// The newest solution as the callback sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Solution {
    /// Whether any solution was ever published.
    pub valid: bool,
    /// The input `[T, wx, wy, wz]` (the model's safe hover input after an error).
    pub u: [f32; 4],
    /// Stabilizer step of the state it was computed from.
    pub stamp: u32,
    /// Whether that solve succeeded.
    pub ok: bool,
    /// Whether any solve succeeded so far.
    pub has_good: bool,
    /// Stabilizer step of the state of the last successful solve.
    pub good_stamp: u32,
}

/// The callback's decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// Hand the setpoint to the PID unchanged.
    PassThrough,
    /// Fly the NMPC's body rates and thrust.
    Rates(RateCommand),
    /// Level attitude with this thrust command (hover).
    Level {
        /// Thrust on the 0..65535 scale.
        thrust_cmd: f32,
    },
    /// Motors off.
    Off,
}

impl Decision {
    /// Its number in the log (`mode`): 0 pass-through, 1 NMPC, 2 level, 3 off.
    pub fn index(&self) -> usize {
        match self {
            Decision::PassThrough => 0,
            Decision::Rates(_) => 1,
            Decision::Level { .. } => 2,
            Decision::Off => 3,
        }
    }

    /// A short name for logs and statistics.
    pub fn name(&self) -> &'static str {
        match self {
            Decision::PassThrough => "pass_through",
            Decision::Rates(_) => "nmpc",
            Decision::Level { .. } => "level",
            Decision::Off => "off",
        }
    }
}

/// The decision at stabilizer step `now` for a position setpoint (`engaged`) or not.
pub fn decide(
    engaged: bool,
    sol: &Solution,
    now: u32,
    hover_thrust_n: f32,
    limits: &Limits,
) -> Decision {
    if !engaged {
        return Decision::PassThrough;
    }
    let fresh = |stamp: u32, limit: u32| now.wrapping_sub(stamp) <= limit;
    if sol.valid && sol.ok && fresh(sol.stamp, limits.stale_level_ms) {
        let cmd = RateCommand::from_input(&sol.u);
        if cmd.roll_dps.is_finite() && cmd.pitch_dps.is_finite() && cmd.yaw_dps.is_finite() {
            return Decision::Rates(cmd);
        }
    }
    if sol.has_good && fresh(sol.good_stamp, limits.stale_off_ms) {
        return Decision::Level {
            thrust_cmd: thrust_to_cmd(hover_thrust_n),
        };
    }
    Decision::Off
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOVER: f32 = 0.027 * 9.81;

    fn good(stamp: u32) -> Solution {
        Solution {
            valid: true,
            u: [0.3, 0.1, -0.2, 0.05],
            stamp,
            ok: true,
            has_good: true,
            good_stamp: stamp,
        }
    }

    #[test]
    fn not_a_position_setpoint_passes_through() {
        let d = decide(false, &good(1000), 1000, HOVER, &Limits::default());
        assert_eq!(d, Decision::PassThrough);
    }

    #[test]
    fn fresh_solution_is_flown() {
        let l = Limits::default();
        for age in [0, 10, 100] {
            match decide(true, &good(1000), 1000 + age, HOVER, &l) {
                Decision::Rates(c) => {
                    assert_eq!(c, RateCommand::from_input(&[0.3, 0.1, -0.2, 0.05]));
                }
                d => panic!("age {age}: {d:?}"),
            }
        }
    }

    #[test]
    fn stale_solution_levels_then_stops() {
        let l = Limits::default();
        let lvl = decide(true, &good(1000), 1101, HOVER, &l);
        assert_eq!(
            lvl,
            Decision::Level {
                thrust_cmd: thrust_to_cmd(HOVER)
            }
        );
        assert_eq!(decide(true, &good(1000), 3000, HOVER, &l), lvl);
        assert_eq!(decide(true, &good(1000), 3001, HOVER, &l), Decision::Off);
    }

    #[test]
    fn solver_error_levels_with_hover_thrust() {
        let mut s = good(1000);
        s.stamp = 1050;
        s.ok = false; // the newest solve failed; the last good one is 50 ms older
        assert_eq!(
            decide(true, &s, 1060, HOVER, &Limits::default()),
            Decision::Level {
                thrust_cmd: thrust_to_cmd(HOVER)
            }
        );
    }

    #[test]
    fn never_solved_means_motors_off() {
        let s = Solution::default();
        assert_eq!(
            decide(true, &s, 5, HOVER, &Limits::default()),
            Decision::Off
        );
        let mut s = good(0);
        s.ok = false;
        s.has_good = false;
        assert_eq!(
            decide(true, &s, 5, HOVER, &Limits::default()),
            Decision::Off
        );
    }

    #[test]
    fn non_finite_rates_are_not_flown() {
        let mut s = good(1000);
        s.u[2] = f32::NAN;
        assert!(matches!(
            decide(true, &s, 1000, HOVER, &Limits::default()),
            Decision::Level { .. }
        ));
    }

    #[test]
    fn ages_wrap_around_the_step_counter() {
        let s = good(u32::MAX - 5);
        assert!(matches!(
            decide(true, &s, 10, HOVER, &Limits::default()),
            Decision::Rates(_)
        ));
    }
}
