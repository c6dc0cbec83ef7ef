//! A user's whole script through the firmware's high-level commander, on the
//! firmware-in-the-loop plant: `takeoff`, `go_to`, `start_trajectory` (of uploaded `poly4d`
//! pieces) and `land` issued at their times, as a cflib or Crazyswarm2 script sends them, the
//! commander's setpoints flown by the firmware's PID or Mellinger controller or by nanompc's
//! out-of-tree NMPC (selected with `stabilizer.controller`). The error of each phase is the
//! vehicle's true position against the commander's setpoint, at the commander's 100 Hz.

use crate::flight::{FlightError, Flyer, Onboard};
use crate::hlc::{Poly4d, Refused};
use crate::stabilizer::{Commander, FirmwareStabilizer, Positioning};
use crate::{Firmware, FirmwareTree};
use nanompc_sim::plant13::{Crash, PlantConfig, RealisticPlant};
use nanompc_sim::{RunOptions, Scenario, State, run_with};
use nanompc_traj::Trajectory;

/// One command of the high-level commander.
#[derive(Clone, Debug, PartialEq)]
pub enum HlCommand {
    /// `takeoff(height, duration)`.
    Takeoff {
        /// Absolute height, m.
        height_m: f32,
        /// Duration, s.
        duration_s: f32,
    },
    /// `go_to(x, y, z, yaw, duration, relative=False)`.
    GoTo {
        /// Position, m.
        pos_m: [f32; 3],
        /// Yaw, rad.
        yaw_rad: f32,
        /// Duration, s.
        duration_s: f32,
    },
    /// `start_trajectory(id, time_scale, relative, reversed)`.
    StartTrajectory {
        /// The trajectory's id.
        id: u8,
        /// Time scale (1: as uploaded, 2: twice as slow).
        time_scale: f32,
        /// Relative to the current position.
        relative: bool,
        /// Played backwards.
        reversed: bool,
    },
    /// `land(height, duration)`.
    Land {
        /// Absolute height, m.
        height_m: f32,
        /// Duration, s.
        duration_s: f32,
    },
}

impl HlCommand {
    /// The cflib name of the command.
    pub fn name(&self) -> &'static str {
        match self {
            HlCommand::Takeoff { .. } => "takeoff",
            HlCommand::GoTo { .. } => "go_to",
            HlCommand::StartTrajectory { .. } => "start_trajectory",
            HlCommand::Land { .. } => "land",
        }
    }

    /// Sends it to `fw`'s commander (at the firmware's current time).
    pub fn issue(&self, fw: &mut Firmware) -> Result<(), Refused> {
        match *self {
            HlCommand::Takeoff {
                height_m,
                duration_s,
            } => fw.hlc_takeoff(height_m, duration_s),
            HlCommand::GoTo {
                pos_m,
                yaw_rad,
                duration_s,
            } => fw.hlc_go_to(pos_m, yaw_rad, duration_s, false),
            HlCommand::StartTrajectory {
                id,
                time_scale,
                relative,
                reversed,
            } => fw.hlc_start(id, time_scale, relative, reversed),
            HlCommand::Land {
                height_m,
                duration_s,
            } => fw.hlc_land(height_m, duration_s),
        }
    }
}

/// A script: trajectories uploaded before the flight, then commands at their times.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    /// Where the vehicle stands on the ground at the start, m.
    pub start_m: [f64; 3],
    /// Trajectories uploaded (`upload_trajectory`, `define_trajectory`): id and pieces.
    pub uploads: Vec<(u8, Vec<Poly4d>)>,
    /// Commands and the time they are sent, s (in order).
    pub commands: Vec<(f64, HlCommand)>,
    /// Length of the flight, s.
    pub duration_s: f64,
}

/// Seconds of figure8-fast's reference ([`nanompc_traj::Figure8::fast`]) that
/// [`Script::takeoff_figure8_land`] uploads.
pub const FIGURE8_S: f64 = 12.0;

impl Script {
    /// A user's script: standing at (-1, 0, 0) m, `takeoff(1 m, 2 s)` at 0 s, `go_to` the
    /// start of the uploaded trajectory (2 s) at 3 s, `start_trajectory` at 6 s with
    /// `time_scale` (the first [`FIGURE8_S`] s of figure8-fast, 31 pieces, from rest), and
    /// `land(0 m, 2 s)` 1 s after it ends; 3 s more on the ground.
    pub fn takeoff_figure8_land(time_scale: f32) -> Self {
        let reference = nanompc_traj::Figure8::fast();
        let pieces = crate::hlc::pieces_of(&reference, FIGURE8_S, crate::hlc::MAX_PIECES);
        let p0 = reference.sample(0.0).pos.map(|v| v as f32);
        let land_at = 6.0 + FIGURE8_S * f64::from(time_scale) + 1.0;
        Self {
            start_m: [-1.0, 0.0, 0.0],
            uploads: vec![(1, pieces)],
            commands: vec![
                (
                    0.0,
                    HlCommand::Takeoff {
                        height_m: 1.0,
                        duration_s: 2.0,
                    },
                ),
                (
                    3.0,
                    HlCommand::GoTo {
                        pos_m: p0,
                        yaw_rad: 0.0,
                        duration_s: 2.0,
                    },
                ),
                (
                    6.0,
                    HlCommand::StartTrajectory {
                        id: 1,
                        time_scale,
                        relative: false,
                        reversed: false,
                    },
                ),
                (
                    land_at,
                    HlCommand::Land {
                        height_m: 0.0,
                        duration_s: 2.0,
                    },
                ),
            ],
            duration_s: land_at + 3.0,
        }
    }
}

/// The vehicle and the commander's setpoint at one of the commander's updates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// The setpoint's position, m.
    pub setpoint_m: [f64; 3],
    /// The true position, m.
    pub truth_m: [f64; 3],
    /// The out-of-tree NMPC's `nmpc.traj` (1: its last step's horizon came from the uploaded
    /// pieces); 0 for the firmware's controllers.
    pub traj: u8,
}

/// What a script's flight records.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScriptLog {
    /// The commander's updates.
    pub samples: Vec<Sample>,
    /// When each command was sent, s.
    pub issued: Vec<f64>,
    /// The first command the commander refused.
    pub refused: Option<Refused>,
}

/// The tracking error of one phase (from its command to the next).
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// The command (cflib's name).
    pub command: &'static str,
    /// From, s.
    pub from_s: f64,
    /// To, s.
    pub to_s: f64,
    /// RMS of `|p - p_setpoint|`, m.
    pub rms_m: f64,
    /// Largest `|p - p_setpoint|`, m.
    pub max_m: f64,
}

/// A finished script.
#[derive(Clone, Debug)]
pub struct ScriptFlight {
    /// Who flew.
    pub flyer: Flyer,
    /// Each phase's error.
    pub phases: Vec<Phase>,
    /// The crash, if any.
    pub crash: Option<Crash>,
    /// Kalman resets.
    pub kalman_resets: u32,
    /// Firmware assertions that failed.
    pub firmware_asserts: u32,
    /// The record.
    pub log: ScriptLog,
}

/// The phases' errors of `log` for the commands of `script`.
pub fn phases(script: &Script, log: &ScriptLog) -> Vec<Phase> {
    let n = script.commands.len();
    (0..n)
        .map(|k| {
            let from_s = script.commands[k].0;
            let to_s = script
                .commands
                .get(k + 1)
                .map_or(script.duration_s, |c| c.0);
            let e: Vec<f64> = log
                .samples
                .iter()
                .filter(|s| s.t_s >= from_s && s.t_s < to_s)
                .map(|s| {
                    (0..3)
                        .map(|i| (s.truth_m[i] - s.setpoint_m[i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            let rms_m = if e.is_empty() {
                f64::NAN
            } else {
                (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
            };
            Phase {
                command: script.commands[k].1.name(),
                from_s,
                to_s,
                rms_m,
                max_m: e.iter().copied().fold(0.0, f64::max),
            }
        })
        .collect()
}

/// Flies `script` with `flyer` (the out-of-tree NMPC, or a firmware controller; not the host
/// NMPC, which takes no setpoints) on `plant_cfg` with the firmware of `tree`. The out-of-tree
/// controller's statics allow one such flight per process ([`crate::stabilizer`]).
pub fn fly_script(
    flyer: Flyer,
    script: &Script,
    plant_cfg: &PlantConfig,
    positioning: Positioning,
    seed: u64,
    tree: &FirmwareTree,
) -> Result<ScriptFlight, FlightError> {
    let kind = match flyer {
        Flyer::OutOfTree => {
            if !crate::stabilizer::claim_out_of_tree() {
                return Err(FlightError::OutOfTreeUsed);
            }
            None
        }
        Flyer::Onboard(kind) => Some(kind),
        Flyer::HostNmpc => {
            return Err(FlightError::Campaign(
                nanompc_sim::campaign::CampaignError::Invalid(
                    "a script flies the commander's setpoints: the out-of-tree NMPC or a \
                     firmware controller"
                        .into(),
                ),
            ));
        }
    };
    let mut fw = Firmware::load_instance(tree)?;
    if kind.is_none() {
        crate::stabilizer::select_out_of_tree(&mut fw)?;
    }
    fw.hlc_init();
    fw.set_time_us(0);
    for (id, pieces) in &script.uploads {
        fw.hlc_upload(*id, pieces)
            .map_err(|e| crate::Error::Interface {
                what: e.to_string(),
            })?;
    }
    let commander = Commander::Script {
        kind,
        script: script.clone(),
        period_ms: nanompc_cf::PERIOD_MS,
    };
    let stab = FirmwareStabilizer::new(fw, commander, positioning, plant_cfg.power.clone(), seed);
    let scenario = Scenario {
        name: "script".into(),
        reference: Box::new(nanompc_traj::Hover {
            pos: script.start_m,
            yaw: 0.0,
        }),
        initial: State::at_rest(script.start_m),
        duration_s: script.duration_s,
        settled_from_s: script.duration_s,
        world: None,
    };
    let mut plant = RealisticPlant::with_stabilizer(plant_cfg, scenario.initial, seed, stab)?;
    let opts = RunOptions {
        duration_s: None,
        gravity_m_s2: plant_cfg.nominal_vehicle()?.gravity_m_s2,
    };
    run_with(&mut Onboard, &mut plant, &scenario, &opts, &mut |_, _| {});
    let fwl = plant.stabilizer().firmware();
    let log = plant.stabilizer().script_log().clone();
    if let Some(e) = &log.refused {
        return Err(FlightError::Firmware(crate::Error::Interface {
            what: e.to_string(),
        }));
    }
    Ok(ScriptFlight {
        flyer,
        phases: phases(script, &log),
        crash: plant.crash(),
        kalman_resets: fwl.kalman_resets(),
        firmware_asserts: fwl.assertions_failed().0,
        log,
    })
}
