//! Flights on the firmware-in-the-loop plant: the simulator's realistic plant (13-state rigid
//! body, motors, ground, wind, drag) with the firmware's own stabilizer loop
//! ([`crate::stabilizer`]) between its sensors and its motors.
//!
//! - [`Flyer::HostNmpc`]: the campaign's NMPC on the host, fed the firmware's Kalman estimate
//!   (after the plant's measurement latency), its `[T, w]` into the firmware's PID in rate mode;
//! - [`Flyer::Onboard`]: one of the firmware's own controllers following the scenario's
//!   reference as high-level-commander setpoints.

use crate::stabilizer::{Commander, FirmwareStabilizer, Positioning};
use crate::{ControllerKind, Error, Firmware, FirmwareTree};
use nanompc_sim::campaign::{self, ControllerSet, RunSummary};
use nanompc_sim::obstacle_plant::{ObstaclePlant, ObstacleSource};
use nanompc_sim::plant13::{Crash, CrashReason, PlantConfig, RealisticPlant};
use nanompc_sim::ranger::RangerConfig;
use nanompc_sim::{Command, Controller, RunOptions, RunResult, State, StepStats, run_with};
use nanompc_traj::Trajectory;

/// Who flies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flyer {
    /// The host's NMPC, through the firmware's rate loop.
    HostNmpc,
    /// A firmware controller.
    Onboard(ControllerKind),
    /// nanompc's out-of-tree controller (the flashed `f32` NMPC, through its C ABI).
    OutOfTree,
}

impl Flyer {
    /// Every flyer, in table order.
    pub const ALL: [Flyer; 6] = [
        Flyer::HostNmpc,
        Flyer::OutOfTree,
        Flyer::Onboard(ControllerKind::Pid),
        Flyer::Onboard(ControllerKind::Mellinger),
        Flyer::Onboard(ControllerKind::Brescianini),
        Flyer::Onboard(ControllerKind::Lee),
    ];

    /// A name for files and folders (`compare --out`): nmpc-host, nmpc-oot, pid, mellinger,
    /// brescianini, lee.
    pub fn key(self) -> &'static str {
        match self {
            Flyer::HostNmpc => "nmpc-host",
            Flyer::OutOfTree => "nmpc-oot",
            Flyer::Onboard(k) => k.name(),
        }
    }

    /// The name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Flyer::HostNmpc => "nmpc (host)",
            Flyer::Onboard(ControllerKind::Pid) => "pid (firmware)",
            Flyer::Onboard(ControllerKind::Mellinger) => "mellinger (firmware)",
            Flyer::Onboard(ControllerKind::Brescianini) => "brescianini (firmware)",
            Flyer::Onboard(ControllerKind::Lee) => "lee (firmware)",
            Flyer::OutOfTree => "nmpc (out-of-tree, f32)",
        }
    }
}

/// A finished flight.
#[derive(Clone, Debug)]
pub struct Flight {
    /// Who flew.
    pub flyer: Flyer,
    /// The runner's log (true states).
    pub result: RunResult,
    /// The crash, if any.
    pub crash: Option<Crash>,
    /// The summary (efforts are the host controller's commands; for the firmware's own
    /// controllers they are not logged and read 0).
    pub summary: RunSummary,
    /// Kalman resets (the estimate left the supervisor's bounds).
    pub kalman_resets: u32,
    /// Firmware assertions that failed.
    pub firmware_asserts: u32,
}

/// What went wrong.
#[derive(Debug)]
pub enum FlightError {
    /// The firmware could not be built or loaded.
    Firmware(Error),
    /// The out-of-tree controller was flown already in this process.
    OutOfTreeUsed,
    /// The scenario, plant or controller.
    Campaign(campaign::CampaignError),
}

impl std::fmt::Display for FlightError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FlightError::Firmware(e) => write!(f, "{e}"),
            FlightError::Campaign(e) => write!(f, "{e}"),
            FlightError::OutOfTreeUsed => write!(
                f,
                "the out-of-tree controller's statics allow one flight per process; it has flown"
            ),
        }
    }
}

impl std::error::Error for FlightError {}

impl From<Error> for FlightError {
    fn from(e: Error) -> Self {
        FlightError::Firmware(e)
    }
}

impl From<campaign::CampaignError> for FlightError {
    fn from(e: campaign::CampaignError) -> Self {
        FlightError::Campaign(e)
    }
}

impl From<nanompc_sim::plant13::PlantError> for FlightError {
    fn from(e: nanompc_sim::plant13::PlantError) -> Self {
        FlightError::Campaign(e.into())
    }
}

/// The runner's controller when the firmware's own controller flies: it commands nothing (the
/// stabilizer ignores the runner's command) at the position controller's 100 Hz.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Onboard;

impl Controller for Onboard {
    fn name(&self) -> &'static str {
        "onboard"
    }
    fn period_s(&self) -> f64 {
        campaign::PERIOD_S
    }
    fn step(&mut self, _t: f64, _s: &State, _r: &dyn Trajectory) -> (Command, StepStats) {
        (Command::default(), StepStats::default())
    }
}

/// Flies `flyer` through the campaign scenario `name` (from the ground) on `plant_cfg` with
/// the firmware of `tree`, `positioning`, and the random streams of `seed`; the host NMPC is
/// the campaign's ([`ControllerSet::realistic`]).
pub fn fly(
    flyer: Flyer,
    name: &str,
    plant_cfg: &PlantConfig,
    positioning: Positioning,
    seed: u64,
    tree: &FirmwareTree,
) -> Result<Flight, FlightError> {
    let scenario = campaign::scenario(name)?;
    let reference = match flyer {
        Flyer::HostNmpc => None,
        _ => Some(campaign::scenario(name)?.reference),
    };
    let set = ControllerSet::realistic(plant_cfg.nominal_vehicle()?);
    fly_with(
        flyer,
        &set,
        &scenario,
        reference,
        plant_cfg,
        positioning,
        seed,
        tree,
    )
}

/// As [`fly`] for a built `scenario` (already started from the ground as the campaigns start
/// it) with the host controllers of `set` (the NMPC compensating [`ESTIMATE_HOLD_S`] more than
/// `set` says: [`with_estimate_hold`]); `reference` is the scenario's reference again, for a
/// firmware controller to follow (required unless `flyer` is the host NMPC). In a scenario with
/// obstacles, `set.obstacles` feeds the host NMPC, the deck read at the firmware's rate
/// ([`firmware_multiranger`]).
pub fn fly_with(
    flyer: Flyer,
    set: &ControllerSet,
    scenario: &nanompc_sim::Scenario,
    reference: Option<Box<dyn Trajectory + Send + Sync>>,
    plant_cfg: &PlantConfig,
    positioning: Positioning,
    seed: u64,
    tree: &FirmwareTree,
) -> Result<Flight, FlightError> {
    let v = plant_cfg.nominal_vehicle()?;
    let need = || {
        FlightError::Campaign(campaign::CampaignError::Invalid(
            "a firmware controller needs the scenario's reference".into(),
        ))
    };
    let commander = match flyer {
        Flyer::HostNmpc => Commander::HostRates,
        Flyer::Onboard(kind) => Commander::Onboard {
            kind,
            reference: reference.ok_or_else(need)?,
        },
        Flyer::OutOfTree => {
            let reference = reference.ok_or_else(need)?;
            if !crate::stabilizer::claim_out_of_tree() {
                return Err(FlightError::OutOfTreeUsed);
            }
            Commander::OutOfTree {
                reference,
                period_ms: nanompc_cf::PERIOD_MS,
            }
        }
    };
    let mut fw = Firmware::load_instance(tree)?;
    if let Commander::OutOfTree { reference, .. } = &commander {
        crate::stabilizer::select_out_of_tree(&mut fw)?;
        crate::stabilizer::upload_reference(&mut fw, reference.as_ref(), scenario.duration_s)?;
    }
    let stab = FirmwareStabilizer::new(fw, commander, positioning, plant_cfg.power.clone(), seed);
    let mut plant = RealisticPlant::with_stabilizer(plant_cfg, scenario.initial, seed, stab)?;
    let thrust0 = if plant.on_ground() {
        0.0
    } else {
        v.hover_thrust_n()
    };
    let link = plant.sensor_link();
    let set = &with_estimate_hold(set);
    let controller = |set: &ControllerSet, obstacles| -> Result<Box<dyn Controller>, FlightError> {
        Ok(match flyer {
            Flyer::HostNmpc => campaign::build_controller(
                campaign::ControllerKind::Nmpc,
                set,
                link.clone(),
                thrust0,
                obstacles,
            )?,
            Flyer::Onboard(_) | Flyer::OutOfTree => Box::new(Onboard),
        })
    };
    let opts = RunOptions {
        duration_s: None,
        gravity_m_s2: v.gravity_m_s2,
    };
    let counts = |p: &RealisticPlant<FirmwareStabilizer>| {
        let fw = p.stabilizer().firmware();
        (fw.kalman_resets(), fw.assertions_failed().0)
    };
    let (result, crash, min_dist, (kalman_resets, firmware_asserts)) = match &scenario.world {
        None => {
            let mut ctrl = controller(set, None)?;
            let result = run_with(ctrl.as_mut(), &mut plant, scenario, &opts, &mut |_, _| {});
            (result, plant.crash(), None, counts(&plant))
        }
        Some(world) => {
            // The Multi-ranger deck's readings as the firmware's driver takes them, into the host
            // NMPC's obstacle tracker and path constraints; the firmware's own controllers and
            // the out-of-tree controller follow the reference (they know no obstacles).
            let source = match &set.obstacles {
                ObstacleSource::Ranger(r, t) => ObstacleSource::Ranger(
                    RangerConfig {
                        rate_hz: firmware_multiranger().rate_hz,
                        ..r.clone()
                    },
                    t.clone(),
                ),
                other => other.clone(),
            };
            let mut plant = ObstaclePlant::new(plant, world.clone(), source, seed)
                .map_err(campaign::CampaignError::Invalid)?;
            let mut set = set.clone();
            if set.nmpc.constraints.is_none() {
                set.nmpc.constraints = set.obstacle_constraints;
            }
            let mut ctrl = controller(&set, Some(plant.feed()))?;
            let result = run_with(ctrl.as_mut(), &mut plant, scenario, &opts, &mut |_, _| {});
            let crash = plant.inner().crash().or_else(|| {
                plant.collided().map(|t_s| Crash {
                    t_s,
                    reason: CrashReason::Collision,
                    vz_m_s: nanompc_sim::Plant::state(&plant).vel[2],
                    tilt_deg: plant.inner().tilt_deg(),
                })
            });
            let min = plant.min_clearance_m();
            (result, crash, Some(min), counts(plant.inner()))
        }
    };
    let mut summary = campaign::summarize_named(flyer.name(), &result, crash, v.hover_thrust_n());
    summary.min_obstacle_dist_m = min_dist;
    Ok(Flight {
        flyer,
        summary,
        result,
        crash,
        kalman_resets,
        firmware_asserts,
    })
}

/// How much older the firmware's estimate is than the stabilizer tick it is read at, at most:
/// its position and velocity move only when the Kalman filter predicts, every 10 ms
/// (`estimator_kalman.c`'s 100 Hz prediction; `c/nanompc_sil.c`), so the controller's samples,
/// taken through the plant's link latency at the end of the 100 Hz control period, are that much
/// older (measured: on helix-fast the host NMPC's error is least with 20 ms of compensation for
/// the plant's 10 ms latency, 8.6 mm against 3.2 cm with 10 ms; docs/realism.md).
pub const ESTIMATE_HOLD_S: f64 = 0.010;

/// `set` with [`ESTIMATE_HOLD_S`] added to the host NMPC's latency compensation and to its
/// offset-free observer's latency: what the NMPC must make up for on the firmware plant.
pub fn with_estimate_hold(set: &ControllerSet) -> ControllerSet {
    let mut s = set.clone();
    if let Some(p) = s.nmpc_prediction.as_mut() {
        p.latency_s += ESTIMATE_HOLD_S;
    }
    s.nmpc_guard.estimator.latency_s += ESTIMATE_HOLD_S;
    s
}

/// The Multi-ranger deck as the firmware's driver reads it (`multiranger.c`): all five
/// VL53L1x rangers every 100 ms (10 Hz), up to the sensor's 4 m; the simulator's noise model
/// otherwise ([`RangerConfig`]). The driver reports whole millimetres, which this leaves out
/// (below the noise of 5 mm and more).
pub fn firmware_multiranger() -> RangerConfig {
    RangerConfig {
        rate_hz: 10.0,
        ..RangerConfig::default()
    }
}

/// One flight of a firmware-in-the-loop sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepFlight {
    /// The draw (mass, inertia, thrust, wind, gusts, latency, noise; `campaign::Envelope`).
    pub draw: campaign::Draw,
    /// Who flew.
    pub flyer: Flyer,
    /// The crash, if any.
    pub crash: Option<Crash>,
    /// RMS position error of the whole run, m.
    pub rmse_pos_m: f64,
    /// RMS position error from the scenario's settling time, m.
    pub rmse_pos_settled_m: f64,
    /// Kalman resets.
    pub kalman_resets: u32,
}

/// A randomised campaign on the firmware-in-the-loop plant: the draws of index `draws` of the
/// default envelope (`campaign::Envelope`, the draws of `nanompc sweep` with the same seed; all
/// of a sweep: `0..runs`, a shard's: `campaign::Shard::indices`), each flown by every flyer of
/// `flyers` (not [`Flyer::OutOfTree`], whose statics allow one flight per process), on
/// `threads` threads (each flight loads its own library instance). Rows in the order of
/// `draws`, then flyer order.
pub fn sweep_draws(
    name: &str,
    draws: &[u64],
    seed: u64,
    flyers: &[Flyer],
    positioning: Positioning,
    tree: &FirmwareTree,
    threads: usize,
) -> Result<Vec<SweepFlight>, FlightError> {
    let runs = draws.len();
    if flyers.contains(&Flyer::OutOfTree) {
        return Err(FlightError::OutOfTreeUsed);
    }
    campaign::scenario(name)?;
    let envelope = campaign::Envelope::default();
    let base = PlantConfig::default();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: std::sync::Mutex<Vec<(usize, Vec<SweepFlight>)>> = std::sync::Mutex::new(Vec::new());
    let failure: std::sync::Mutex<Option<FlightError>> = std::sync::Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= runs || failure.lock().map(|f| f.is_some()).unwrap_or(true) {
                        break;
                    }
                    let d = envelope.draw(seed, draws[i]);
                    let plant = envelope.apply(&base, &d);
                    let mut rows = Vec::with_capacity(flyers.len());
                    for &f in flyers {
                        match fly(f, name, &plant, positioning, d.run_seed, tree) {
                            Ok(r) => rows.push(SweepFlight {
                                draw: d,
                                flyer: f,
                                crash: r.crash,
                                rmse_pos_m: r.summary.metrics.rmse_pos_m,
                                rmse_pos_settled_m: r.summary.metrics.rmse_pos_settled_m,
                                kalman_resets: r.kalman_resets,
                            }),
                            Err(e) => {
                                if let Ok(mut g) = failure.lock() {
                                    *g = Some(e);
                                }
                                return;
                            }
                        }
                    }
                    if let Ok(mut g) = out.lock() {
                        g.push((i, rows));
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut v = out.into_inner().unwrap_or_default();
    v.sort_by_key(|(i, _)| *i);
    Ok(v.into_iter().flat_map(|(_, r)| r).collect())
}
