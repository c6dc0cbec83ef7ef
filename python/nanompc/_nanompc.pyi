"""Type stubs and documentation of the compiled module ``nanompc._nanompc`` (re-exported by
``nanompc``). Arrays are float64 numpy arrays; every array argument is checked (dtype float64 or a
list of numbers, the documented shape, C-contiguous, finite) and a failed check raises TypeError
(dtype, not an array) or ValueError (shape, contiguity, NaN, infinity), naming the argument."""

from os import PathLike
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = Union[npt.NDArray[np.float64], Sequence[float], Sequence[Sequence[float]]]
Vector = npt.NDArray[np.float64]

__version__: str

class NanompcError(ValueError):
    """Bad input or a failure on the way, with the command line's own message."""

class StepInfo:
    """How a ``Controller.step`` went."""

    status: str
    """``converged``, ``max_iterations``, ``qp_not_converged``, ``softened`` (constraints gave
    way by ``slack_max``), or an error's name (``non_finite_state``, ...)."""
    ok: bool
    """False when the step failed; the command is then the safe one (hover thrust, no rates)."""
    prepare_us: float
    """Preparation phase (linearisation, factorisation), microseconds."""
    feedback_us: float
    """Feedback phase (the QP on the measured state), microseconds."""
    solve_us: float
    """Both phases, microseconds."""
    qp_iterations: int
    slack_max: float
    """Largest soft slack of the path constraints (0 without constraints)."""
    constrained: bool
    """Whether the path constraints shaped the step."""
    constraint_violation: float
    """How far the measured state violates the constraints (m for obstacles; 0 when inside)."""
    qp_fallback: Optional[str]
    """Why the dual active-set method gave up on the step's QP (``degenerate``, ...); None when
    it did not."""

class Controller:
    """The quadrotor NMPC (RTI, the rate model ``x = [p, q, v]``, ``u = [T, wx, wy, wz]``).

    The defaults are the command line's default preset: the reference vehicle (27 g), N = 10
    over tf = 1 s, control at N / tf = 10 Hz, ERK 4 x 3, the flat reference, shift warm start.

    Args:
        vehicle: ``"reference"``, ``"cf21"``, ``"paper"`` or a dict of ``base`` (a name),
            ``mass_kg``, ``gravity_m_s2``, ``thrust_min_n``, ``thrust_max_n`` (the thrust input
            bounds, N) and ``rate_max_rad_s`` (the body-rate bound, rad/s).
        horizon: shooting intervals N (1..=400).
        tf: horizon length, s.
        rate_hz: control rate; default one shooting interval (N / tf).
        w_stage: 14 diagonal stage weights on ``[x, u]`` (default BENCHMARK.md's).
        w_terminal: 10 diagonal terminal weights on ``x``.
        reference: ``"flat"`` (attitude, thrust and rates by differential flatness) or
            ``"plain"`` (hover attitude, m g), for trajectory references.
        rk_stages, rk_steps: the explicit Runge-Kutta integrator of the model.
        warm_start: ``"shift"`` or ``"keep"``.
        qp: ``"auto"``, ``"condensed"`` or ``"riccati"``.
        sens: ``"structured"`` or ``"dual"`` sensitivities.
        qp_tol, qp_max_iter: the QP's tolerance and iteration limit.
        constraints: None (unconstrained), True (floor 0 m, 2 m/s, 45 deg tilt, 0.15 m margin),
            or a dict overriding ``z_min_m``, ``v_max_m_s``, ``tilt_max_deg`` (None: no such
            row), ``margin_m``, ``reach_m``, ``l1``, ``l2``.

    Raises:
        ValueError: a setting out of range, with its name and the allowed values.
    """

    def __init__(
        self,
        vehicle: Union[str, Mapping[str, Any], None] = None,
        *,
        horizon: int = 10,
        tf: float = 1.0,
        rate_hz: Optional[float] = None,
        w_stage: Optional[ArrayLike] = None,
        w_terminal: Optional[ArrayLike] = None,
        reference: str = "flat",
        rk_stages: int = 4,
        rk_steps: int = 3,
        warm_start: str = "shift",
        qp: str = "auto",
        sens: str = "structured",
        qp_tol: float = 1e-8,
        qp_max_iter: int = 50,
        constraints: Union[None, bool, Mapping[str, Optional[float]]] = None,
    ) -> None: ...
    def set_reference(self, x: Union["Trajectory", ArrayLike], u: Optional[ArrayLike] = None) -> None:
        """Track a :class:`Trajectory` (sampled at ``t + j dt`` at every step), or stage
        references as arrays: ``x`` of shape (10,) for every stage or (N + 1, 10) per stage,
        ``u`` of shape (4,) or (N, 4) (default hover thrust, no rates). Restarts the step clock.
        Without any reference the controller holds the first measured position."""
    def step(self, x: ArrayLike, t: Optional[float] = None) -> Vector:
        """The command ``[T (N), wx, wy, wz (rad/s)]`` for the measured state ``x`` (10,) at time
        ``t`` (s, on the trajectory's clock; default: steps since ``set_reference`` times the
        control period). Releases the GIL while it solves. ``info`` tells how it went."""
    @property
    def info(self) -> StepInfo:
        """The last step's status, times, QP iterations and slack."""
    def predicted_states(self) -> Vector:
        """The last solve's predicted states, shape (N + 1, 10)."""
    def predicted_inputs(self) -> Vector:
        """The last solve's predicted inputs, shape (N, 4)."""
    def set_obstacles(
        self,
        obstacles: Sequence[Mapping[str, Any]],
        walls: Optional[Sequence[Tuple[ArrayLike, ArrayLike]]] = None,
        position: Optional[ArrayLike] = None,
    ) -> None:
        """Replace the keep-out obstacles (constraints only): each a dict with ``center`` (3,),
        ``radius`` (m), optional ``shape`` (``"sphere"``, default, or ``"cylinder"``, vertical)
        and ``velocity`` (3,); walls as ``(point, normal)`` pairs. Obstacles farther than
        ``reach_m`` from ``position`` (default: the predicted position) are left out."""
    @property
    def horizon(self) -> int: ...
    @property
    def period_s(self) -> float:
        """The control period, s."""
    @property
    def dt_s(self) -> float:
        """The shooting interval tf / N, s."""
    @property
    def hover_thrust_n(self) -> float: ...
    @property
    def input_bounds(self) -> Tuple[Vector, Vector]:
        """``(u_min, u_max)``."""
    @property
    def vehicle(self) -> Dict[str, Any]: ...

class RatePlant:
    """The reference plant: the 10-state rate model, RK4 with ``substeps`` steps per period,
    quaternion re-normalised (``nanompc sim --plant ideal``)."""

    def __init__(self, x0: ArrayLike, *, vehicle: str = "reference", substeps: int = 10) -> None: ...
    def state(self) -> Vector:
        """``[px, py, pz, qw, qx, qy, qz, vx, vy, vz]``."""
    def advance(self, u: ArrayLike, dt: float) -> None:
        """Apply ``u = [T, wx, wy, wz]`` for ``dt`` seconds (GIL released)."""

class RealisticPlant:
    """The realistic plant (docs/realism.md): 13-state rigid body, motors, drag, ground, the
    model of the firmware's rate loop, estimate noise and 10 ms latency, starting at rest at
    ``x0``'s position. ``advance`` takes a rate setpoint as a Crazyflie does."""

    def __init__(self, x0: ArrayLike, *, seed: int = 1) -> None: ...
    def state(self) -> Vector:
        """The true state ``[p, q, v]``."""
    def measured(self) -> Vector:
        """The estimate the vehicle's controller sees."""
    def advance(self, u: ArrayLike, dt: float) -> None:
        """Apply ``u = [T, wx, wy, wz]`` for ``dt`` seconds (GIL released)."""
    @property
    def crashed(self) -> Optional[Tuple[float, str]]:
        """``(time s, why)`` after a crash, else None."""

class FirmwarePlant:
    """The realistic plant with a crazyflie-firmware checkout's Kalman estimator, PID rate loop
    and power distribution compiled for the host (docs/firmware.md). ``cf_firmware`` defaults to
    $CRAZYFLIE_FIRMWARE; NanompcError when there is none or it does not build. Keeps the GIL."""

    def __init__(self, x0: ArrayLike, *, cf_firmware: Union[str, PathLike[str], None] = None, seed: int = 1) -> None: ...
    def state(self) -> Vector: ...
    def measured(self) -> Vector:
        """The firmware's estimate."""
    def advance(self, u: ArrayLike, dt: float) -> None: ...
    @property
    def crashed(self) -> Optional[Tuple[float, str]]: ...

class Trajectory:
    """A scenario's reference or a trajectory file."""

    name: str
    duration_s: float
    """The scenario's run length, s."""
    settled_from_s: float
    """Errors from here on count as settled, s."""
    @property
    def start(self) -> Vector:
        """The position the scenario starts from at rest, m."""
    def initial_state(self) -> Vector:
        """At rest and level at ``start``: a 10-vector."""
    def sample(self, t: Union[float, ArrayLike]) -> Dict[str, Any]:
        """The reference at ``t`` (a number: arrays of shape (3,); a 1-D array of n times:
        (n, 3)): ``pos``, ``vel``, ``acc``, ``jerk``, ``snap``, ``yaw``, ``yaw_rate``, ``t``."""

def scenario(name: str) -> Trajectory:
    """A named scenario (``nanompc scenarios``); NanompcError for an unknown name."""

def scenario_names() -> list[str]: ...
def load_trajectory(path: Union[str, PathLike[str]], plant: str = "realistic") -> Trajectory:
    """A trajectory file (Crazyswarm uav_trajectories or waypoints ``t,x,y,z[,yaw]``), checked as
    ``nanompc sim FILE`` checks it for ``plant`` (``"realistic"``: above the ground; ``"ideal"``):
    NanompcError naming the file, line and column."""

def run_cli(args: Sequence[str]) -> Tuple[int, str]:
    """``nanompc ARGS...`` in-process (GIL released): ``(exit status, what it printed)``; 3 means
    a vehicle crashed. NanompcError carries the command's error message."""

def bench_rust_loop(controller: Controller, start: Sequence[float], steps: int) -> list[float]:
    """examples/python/bench_step.py's Rust side: ``steps`` closed-loop steps of the same
    configuration, each ``NmpcController::step`` timed in microseconds."""
