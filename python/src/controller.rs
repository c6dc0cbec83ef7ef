//! `Controller`: the quadrotor MPC (`nanompc_sim::nmpc::NmpcController`, the simulator's and
//! the command line's) with numpy in and out. The engine is built here and nowhere else in the
//! package, so moving it to another constructor touches this file only.

use crate::arrays::{array1, array2, rows, vector};
use crate::traj::Trajectory;
use nanompc::config::HORIZON_N;
use nanompc_ocp::{QpMethod, WarmStart};
use nanompc_quad::{NU, NX, Obstacle, Vehicle, Wall};
use nanompc_sim::nmpc::{ConstraintConfig, NmpcConfig, NmpcController, Sensitivities};
use nanompc_sim::{Command, Controller as _, ReferenceMode, State, StepStats};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};
use std::sync::Arc;

type SharedTraj = Arc<dyn nanompc_traj::Trajectory + Send + Sync>;

/// What the stages track.
enum Reference {
    /// Hover at the first measured position (until `set_reference`).
    None,
    /// A trajectory, sampled at `t + j dt` by the controller.
    Trajectory(SharedTraj),
    /// Stage references as given: `x` for stages 0..=N, `u` for 0..N.
    Arrays {
        x: Vec<[f64; NX]>,
        u: Vec<[f64; NU]>,
    },
}

/// How one step went (the Rust `StepStats`).
#[pyclass(module = "nanompc._nanompc", frozen, get_all)]
#[derive(Clone, Debug)]
pub struct StepInfo {
    /// `converged`, `max_iterations`, `qp_not_converged`, `softened`, or an error's name.
    pub status: &'static str,
    /// False when the step failed (the command is then the safe one: hover thrust, zero rates).
    pub ok: bool,
    /// Preparation phase, microseconds.
    pub prepare_us: f64,
    /// Feedback phase, microseconds.
    pub feedback_us: f64,
    /// Both phases, microseconds.
    pub solve_us: f64,
    /// QP iterations of the step.
    pub qp_iterations: usize,
    /// Largest soft slack of the path constraints (0 without).
    pub slack_max: f64,
    /// Whether the path constraints shaped the step.
    pub constrained: bool,
    /// Largest violation of the path constraints by the measured state (0 without).
    pub constraint_violation: f64,
    /// Why the dual active-set method gave up on the step's QP (`degenerate`, ...), or None.
    pub qp_fallback: Option<&'static str>,
}

#[pymethods]
impl StepInfo {
    fn __repr__(&self) -> String {
        format!(
            "StepInfo(status={:?}, ok={}, prepare_us={:.1}, feedback_us={:.1}, qp_iterations={}, slack_max={:.3e})",
            self.status,
            if self.ok { "True" } else { "False" },
            self.prepare_us,
            self.feedback_us,
            self.qp_iterations,
            self.slack_max
        )
    }
}

impl From<&StepStats> for StepInfo {
    fn from(s: &StepStats) -> Self {
        Self {
            status: s.status.as_str(),
            ok: !s.failed,
            prepare_us: s.prepare_us,
            feedback_us: s.feedback_us,
            solve_us: s.solve_us,
            qp_iterations: s.qp_iters,
            slack_max: s.slack_max,
            constrained: s.constrained,
            constraint_violation: s.constraint_violation,
            qp_fallback: s.qp_fallback.map(|e| e.as_str()),
        }
    }
}

/// The quadrotor NMPC: RTI on the rate model, x = [p, q, v] (10,), u = [T, wx, wy, wz] (4,).
///
/// Defaults are the command line's default preset (reference vehicle, N = 10 over 1 s, 10 Hz,
/// flat reference). `vehicle` is a name (reference, cf21, paper) or a dict of parameters;
/// `constraints` None, True or a dict. python/nanompc/_nanompc.pyi and docs/python.md document
/// every argument.
#[pyclass(module = "nanompc._nanompc")]
pub struct Controller {
    inner: NmpcController,
    reference: Reference,
    /// Steps since the last `set_reference` (the clock of `step(x)` without `t`).
    k: usize,
    last: StepStats,
}

fn bad(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

fn vehicle_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vehicle> {
    let names = || {
        Vehicle::ALL
            .iter()
            .map(|v| v.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let Some(obj) = obj else {
        return Ok(Vehicle::REFERENCE);
    };
    if let Ok(name) = obj.extract::<String>() {
        return Vehicle::by_name(&name)
            .ok_or_else(|| bad(format!("vehicle: unknown `{name}`, allowed {}", names())));
    }
    let d = obj
        .cast::<PyDict>()
        .map_err(|_| bad("vehicle: a name (str) or a dict of parameters"))?;
    let mut v = match d.get_item("base")? {
        Some(b) => vehicle_of(Some(&b))?,
        None => Vehicle::REFERENCE,
    };
    for (k, val) in d.iter() {
        let key: String = k.extract()?;
        let f = || -> PyResult<f64> {
            let x: f64 = val
                .extract()
                .map_err(|_| bad(format!("vehicle.{key}: a number")))?;
            if x.is_finite() && x > 0.0 || key == "thrust_min_n" && x == 0.0 {
                Ok(x)
            } else {
                Err(bad(format!(
                    "vehicle.{key}: must be positive and finite, got {x}"
                )))
            }
        };
        match key.as_str() {
            "base" => {}
            "mass_kg" => v.mass_kg = f()?,
            "gravity_m_s2" => v.gravity_m_s2 = f()?,
            "thrust_min_n" => v.thrust_min_n = f()?,
            "thrust_max_n" => v.thrust_max_n = f()?,
            "rate_max_rad_s" => v.rate_max_rad_s = f()?,
            _ => {
                return Err(bad(format!(
                    "vehicle.{key}: unknown key, allowed base, mass_kg, gravity_m_s2, thrust_min_n, thrust_max_n, rate_max_rad_s"
                )));
            }
        }
    }
    if !(v.thrust_max_n > v.hover_thrust_n() && v.thrust_min_n < v.hover_thrust_n()) {
        return Err(bad(format!(
            "vehicle: thrust bounds [{}, {}] N must contain the hover thrust m g = {:.4} N",
            v.thrust_min_n,
            v.thrust_max_n,
            v.hover_thrust_n()
        )));
    }
    Ok(v)
}

fn constraints_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<ConstraintConfig>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(on) = obj.extract::<bool>() {
        return Ok(on.then(ConstraintConfig::obstacles));
    }
    let d = obj
        .cast::<PyDict>()
        .map_err(|_| bad("constraints: None, True (the obstacle scenarios' set) or a dict"))?;
    let mut c = ConstraintConfig::obstacles();
    for (k, val) in d.iter() {
        let key: String = k.extract()?;
        let num = || -> PyResult<f64> {
            val.extract()
                .map_err(|_| bad(format!("constraints.{key}: a number")))
        };
        let opt = || -> PyResult<Option<f64>> {
            if val.is_none() {
                Ok(None)
            } else {
                num().map(Some)
            }
        };
        match key.as_str() {
            "z_min_m" => c.z_min_m = opt()?,
            "v_max_m_s" => c.v_max_m_s = opt()?,
            "tilt_max_deg" => c.tilt_max_deg = opt()?,
            "margin_m" => c.margin_m = num()?,
            "reach_m" => c.reach_m = num()?,
            "l1" => c.l1 = num()?,
            "l2" => c.l2 = num()?,
            _ => {
                return Err(bad(format!(
                    "constraints.{key}: unknown key, allowed z_min_m, v_max_m_s, tilt_max_deg, margin_m, reach_m, l1, l2"
                )));
            }
        }
    }
    c.validate().map_err(|e| bad(e.to_string()))?;
    Ok(Some(c))
}

fn pick<T: Copy>(what: &str, name: &str, options: &[(&str, T)]) -> PyResult<T> {
    options
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            bad(format!(
                "{what}: unknown `{name}`, allowed {}",
                names.join(", ")
            ))
        })
}

fn weights<const N: usize>(
    obj: Option<&Bound<'_, PyAny>>,
    name: &str,
    default: &[f64],
    positive_from: usize,
) -> PyResult<[f64; N]> {
    let w: [f64; N] = match obj {
        Some(o) => vector(o, name)?,
        None => {
            let mut w = [0.0; N];
            w.copy_from_slice(&default[..N]);
            w
        }
    };
    for (i, v) in w.iter().enumerate() {
        if *v < 0.0 || *v > 1e8 || (i >= positive_from && *v <= 0.0) {
            return Err(bad(format!(
                "{name}[{i}]: {v} outside [0, 1e8]{}",
                if i >= positive_from {
                    " (input weights > 0)"
                } else {
                    ""
                }
            )));
        }
    }
    Ok(w)
}

fn state_of(x: &[f64; NX]) -> State {
    State {
        pos: [x[0], x[1], x[2]],
        quat: [x[3], x[4], x[5], x[6]],
        vel: [x[7], x[8], x[9]],
        rates: [0.0; 3],
    }
}

impl Controller {
    /// The configuration (for the Rust-side benchmark: the same controller again).
    pub fn config(&self) -> &NmpcConfig {
        self.inner.config()
    }

    /// The trajectory being tracked, if any.
    pub fn trajectory(&self) -> Option<SharedTraj> {
        match &self.reference {
            Reference::Trajectory(t) => Some(t.clone()),
            _ => None,
        }
    }

    /// One step with the stage references given as arrays (the array path of `step`).
    fn step_arrays(
        &mut self,
        x0: &[f64; NX],
        xs: &[[f64; NX]],
        us: &[[f64; NU]],
    ) -> (Command, StepStats) {
        let n = self.inner.config().horizon;
        let s = self.inner.solver_mut();
        for j in 0..n {
            // j < n: no error possible.
            let _ = s.set_reference(j, &xs[j], &us[j]);
        }
        s.set_terminal_reference(&xs[n]);
        self.inner.step_with_references(x0)
    }
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("config", self.inner.config())
            .field("k", &self.k)
            .finish()
    }
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (vehicle=None, *, horizon=10, tf=1.0, rate_hz=None, w_stage=None, w_terminal=None,
        reference="flat", rk_stages=4, rk_steps=3, warm_start="shift", qp="auto", sens="structured",
        qp_tol=1e-8, qp_max_iter=50, constraints=None))]
    fn new(
        vehicle: Option<&Bound<'_, PyAny>>,
        horizon: usize,
        tf: f64,
        rate_hz: Option<f64>,
        w_stage: Option<&Bound<'_, PyAny>>,
        w_terminal: Option<&Bound<'_, PyAny>>,
        reference: &str,
        rk_stages: usize,
        rk_steps: usize,
        warm_start: &str,
        qp: &str,
        sens: &str,
        qp_tol: f64,
        qp_max_iter: usize,
        constraints: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        if !HORIZON_N.contains(&horizon) {
            return Err(bad(format!(
                "horizon: {horizon} outside {}..={}",
                HORIZON_N.start(),
                HORIZON_N.end()
            )));
        }
        if !(tf > 0.0 && tf <= 60.0) {
            return Err(bad(format!("tf: {tf} s outside (0, 60]")));
        }
        if let Some(r) = rate_hz
            && !(r.is_finite() && r > 0.0)
        {
            return Err(bad(format!("rate_hz: {r} must be positive and finite")));
        }
        if !(qp_tol > 0.0 && qp_tol.is_finite()) {
            return Err(bad(format!("qp_tol: {qp_tol} must be positive and finite")));
        }
        let mut c = NmpcConfig::reference(horizon);
        c.vehicle = vehicle_of(vehicle)?;
        c.tf_s = tf;
        c.control_period_s = rate_hz.map(|r| 1.0 / r);
        c.w_stage = weights(w_stage, "w_stage", &nanompc_sim::nmpc::W_REFERENCE, NX)?;
        c.w_terminal = weights(
            w_terminal,
            "w_terminal",
            &nanompc_sim::nmpc::W_REFERENCE,
            NX,
        )?;
        c.reference = pick(
            "reference",
            reference,
            &[
                ("plain", ReferenceMode::Plain),
                ("flat", ReferenceMode::Flat),
            ],
        )?;
        c.rk_stages = rk_stages;
        c.rk_steps = rk_steps;
        c.warm_start = pick(
            "warm_start",
            warm_start,
            &[("keep", WarmStart::Keep), ("shift", WarmStart::Shift)],
        )?;
        c.qp_method = pick(
            "qp",
            qp,
            &[
                ("auto", QpMethod::Auto),
                ("condensed", QpMethod::Condensed),
                ("riccati", QpMethod::Riccati),
            ],
        )?;
        c.sensitivities = pick(
            "sens",
            sens,
            &[
                ("structured", Sensitivities::Structured),
                ("dual", Sensitivities::Dual),
            ],
        )?;
        c.qp_tol = qp_tol;
        c.qp_max_iter = qp_max_iter;
        c.constraints = constraints_of(constraints)?;
        let inner = NmpcController::new(c).map_err(|e| bad(format!("controller: {e}")))?;
        Ok(Self {
            inner,
            reference: Reference::None,
            k: 0,
            last: StepStats::default(),
        })
    }

    /// Track a Trajectory, or stage references as arrays: x (10,) or (N + 1, 10), u (4,) or
    /// (N, 4) (default hover). Restarts the step clock.
    #[pyo3(signature = (x, u=None))]
    fn set_reference(
        &mut self,
        x: &Bound<'_, PyAny>,
        u: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let n = self.inner.config().horizon;
        self.k = 0;
        if let Ok(t) = x.cast::<Trajectory>() {
            if u.is_some() {
                return Err(bad("u: only with array references (x an array)"));
            }
            self.reference = Reference::Trajectory(t.get().shared());
            return Ok(());
        }
        let xs = rows::<NX>(x, "x", n + 1)?;
        let hover = self.inner.config().vehicle.hover_thrust_n();
        let us = match u {
            Some(u) => rows::<NU>(u, "u", n)?,
            None => vec![[hover, 0.0, 0.0, 0.0]; n],
        };
        self.reference = Reference::Arrays { x: xs, u: us };
        Ok(())
    }

    /// The command [T (N), wx, wy, wz (rad/s)] for the measured state x (10,) at time t (s;
    /// default: steps since set_reference times the period). The GIL is released while it solves;
    /// `info` tells how it went.
    #[pyo3(signature = (x, t=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        t: Option<f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let x0: [f64; NX] = vector(x, "x")?;
        let t = match t {
            Some(t) if !t.is_finite() => return Err(bad(format!("t: {t} is not finite"))),
            Some(t) => t,
            None => self.k as f64 * self.inner.config().period_s(),
        };
        if matches!(self.reference, Reference::None) {
            let hold = nanompc_traj::Hover {
                pos: [x0[0], x0[1], x0[2]],
                yaw: 0.0,
            };
            self.reference = Reference::Trajectory(Arc::new(hold));
        }
        // Taken out for the solve (no copy), put back after it.
        let reference = std::mem::replace(&mut self.reference, Reference::None);
        let (cmd, stats) = py.detach(|| match &reference {
            Reference::Trajectory(tr) => self.inner.step(t, &state_of(&x0), tr.as_ref()),
            Reference::Arrays { x, u } => self.step_arrays(&x0, x, u),
            Reference::None => unreachable!("a hover reference was set above"),
        });
        self.reference = reference;
        self.k += 1;
        self.last = stats;
        let r = cmd.rates_rad_s;
        Ok(array1(py, &[cmd.thrust_n, r[0], r[1], r[2]]))
    }

    /// How the last step went.
    #[getter]
    fn info(&self) -> StepInfo {
        StepInfo::from(&self.last)
    }

    /// The predicted states of the last solve, shape (N + 1, 10).
    fn predicted_states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner.solver();
        let xs: Vec<[f64; NX]> = (0..=s.horizon()).filter_map(|k| s.state(k)).collect();
        array2(py, &xs)
    }

    /// The predicted inputs of the last solve, shape (N, 4).
    fn predicted_inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner.solver();
        let us: Vec<[f64; NU]> = (0..s.horizon()).filter_map(|k| s.input(k)).collect();
        array2(py, &us)
    }

    /// Replaces the obstacles and walls (constraints only).
    #[pyo3(signature = (obstacles, walls=None, position=None))]
    fn set_obstacles(
        &mut self,
        obstacles: &Bound<'_, PyAny>,
        walls: Option<&Bound<'_, PyAny>>,
        position: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        if self.inner.config().constraints.is_none() {
            return Err(bad(
                "set_obstacles: the controller has no constraints (Controller(..., constraints=True))",
            ));
        }
        let max = nanompc_quad::constraints::MAX_OBSTACLES * 4;
        let mut obs = Vec::new();
        for (i, o) in obstacles.try_iter()?.enumerate() {
            let o = o?;
            let d = o.cast::<PyDict>().map_err(|_| {
                bad(format!(
                    "obstacles[{i}]: a dict with shape, center, radius[, velocity]"
                ))
            })?;
            let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
                d.get_item(k)?
                    .ok_or_else(|| bad(format!("obstacles[{i}]: missing `{k}`")))
            };
            let center: [f64; 3] = vector(&get("center")?, &format!("obstacles[{i}].center"))?;
            let radius: f64 = get("radius")?
                .extract()
                .map_err(|_| bad(format!("obstacles[{i}].radius: a number")))?;
            let shape: String = match d.get_item("shape")? {
                Some(s) => s.extract()?,
                None => "sphere".into(),
            };
            let mut ob = match shape.as_str() {
                "sphere" => Obstacle::sphere(center, radius),
                "cylinder" => Obstacle::cylinder(center[0], center[1], radius),
                _ => {
                    return Err(bad(format!(
                        "obstacles[{i}].shape: unknown `{shape}`, allowed sphere, cylinder"
                    )));
                }
            };
            if let Some(v) = d.get_item("velocity")? {
                ob = ob.moving(vector(&v, &format!("obstacles[{i}].velocity"))?);
            }
            if !ob.is_valid() {
                return Err(bad(format!(
                    "obstacles[{i}]: radius must be positive and every value finite"
                )));
            }
            obs.push(ob);
        }
        if obs.len() > max {
            return Err(bad(format!(
                "obstacles: {} given, at most {max}",
                obs.len()
            )));
        }
        let mut ws = Vec::new();
        if let Some(walls) = walls {
            for (i, w) in walls.try_iter()?.enumerate() {
                let w = w?;
                let name = format!("walls[{i}]");
                let (point, normal): (Bound<'_, PyAny>, Bound<'_, PyAny>) = w
                    .extract()
                    .map_err(|_| bad(format!("{name}: a (point, normal) pair")))?;
                let p: [f64; 3] = vector(&point, &format!("{name}.point"))?;
                let n: [f64; 3] = vector(&normal, &format!("{name}.normal"))?;
                ws.push(Wall::new(p, n).ok_or_else(|| bad(format!("{name}.normal: zero")))?);
            }
        }
        let pos: [f64; 3] = match position {
            Some(p) => vector(p, "position")?,
            None => self
                .inner
                .solver()
                .state(0)
                .map(|x| [x[0], x[1], x[2]])
                .unwrap_or([0.0; 3]),
        };
        self.inner.set_obstacles(0.0, &pos, 0.0, &obs, &ws);
        Ok(())
    }

    /// Shooting intervals N.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.config().horizon
    }

    /// The control period in s.
    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.config().period_s()
    }

    /// The shooting interval tf / N in s.
    #[getter]
    fn dt_s(&self) -> f64 {
        self.inner.config().dt()
    }

    /// Hover thrust m g in N.
    #[getter]
    fn hover_thrust_n(&self) -> f64 {
        self.inner.config().vehicle.hover_thrust_n()
    }

    /// Input bounds `(u_min, u_max)`.
    #[getter]
    fn input_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray1<f64>>,
    ) {
        let v = self.inner.config().vehicle;
        let r = v.rate_max_rad_s;
        (
            array1(py, &[v.thrust_min_n, -r, -r, -r]),
            array1(py, &[v.thrust_max_n, r, r, r]),
        )
    }

    /// The vehicle's parameters as a dict.
    #[getter]
    fn vehicle<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = self.inner.config().vehicle;
        let d = PyDict::new(py);
        d.set_item("name", v.name)?;
        d.set_item("mass_kg", v.mass_kg)?;
        d.set_item("gravity_m_s2", v.gravity_m_s2)?;
        d.set_item("thrust_min_n", v.thrust_min_n)?;
        d.set_item("thrust_max_n", v.thrust_max_n)?;
        d.set_item("rate_max_rad_s", v.rate_max_rad_s)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!(
            "Controller(vehicle={:?}, horizon={}, tf={}, period_s={}, reference={:?}, constraints={})",
            c.vehicle.name,
            c.horizon,
            c.tf_s,
            c.period_s(),
            c.reference.name(),
            if c.constraints.is_some() {
                "True"
            } else {
                "None"
            }
        )
    }
}
