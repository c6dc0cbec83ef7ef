"""nanompc: embedded nonlinear MPC for nano quadrotors, from Python.

The controller (:class:`Controller`), the reference plant (:class:`RatePlant`), scenarios and
trajectory files (:func:`scenario`, :func:`load_trajectory`) and the command line's simulations
(:func:`sim`, :func:`compare`, :func:`sweep`), with numpy arrays in and out. The compiled part is
``nanompc._nanompc``; it releases the GIL during every solve and simulation.

Errors of bad input are :class:`NanompcError` (a ``ValueError``) carrying the command line's
message; a wrong array dtype or a non-array is a ``TypeError``; a wrong shape, a non-contiguous
array or a NaN is a ``ValueError`` naming the argument. docs/python.md has the guide.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

import numpy as np

from ._nanompc import (
    Controller,
    NanompcError,
    RatePlant,
    RealisticPlant,
    FirmwarePlant,
    StepInfo,
    Trajectory,
    __version__,
    load_trajectory,
    run_cli,
    scenario,
    scenario_names,
)

__all__ = [
    "Controller",
    "StepInfo",
    "RatePlant",
    "RealisticPlant",
    "FirmwarePlant",
    "Trajectory",
    "NanompcError",
    "SimResult",
    "CompareResult",
    "SweepResult",
    "sweep_shard",
    "merge_shards",
    "scenario",
    "scenario_names",
    "load_trajectory",
    "sim",
    "compare",
    "sweep",
    "read_log",
    "run_cli",
    "STATE_NAMES",
    "INPUT_NAMES",
    "__version__",
]

#: The controller's state vector x, in order (m, unit quaternion body to world, m/s).
STATE_NAMES = ("px", "py", "pz", "qw", "qx", "qy", "qz", "vx", "vy", "vz")
#: The input vector u, in order (collective thrust N, body rates rad/s).
INPUT_NAMES = ("T", "wx", "wy", "wz")

# `nanompc sim` flags, by keyword (None: not given, the configuration's value holds).
_SIM_FLAGS = (
    "config",
    "preset",
    "vehicle",
    "mass",
    "thrust_min",
    "thrust_max",
    "rate_max",
    "horizon",
    "tf",
    "rate",
    "reference",
    "rk_stages",
    "rk_steps",
    "warm_start",
    "qp",
    "sens",
    "qp_tol",
    "qp_max_iter",
    "duration",
    "substeps",
    "plant",
    "cf_firmware",
    "constraints",
    "obstacles",
)


def _flags(values: Dict[str, Any]) -> list:
    args = []
    for key, value in values.items():
        if value is None:
            continue
        args.append("--" + key.replace("_", "-"))
        args.append(repr(value) if isinstance(value, float) else os.fspath(value) if isinstance(value, os.PathLike) else str(value))
    return args


def read_log(path) -> Dict[str, np.ndarray]:
    """A log.csv of ``nanompc sim --out`` as one numpy array per column.

    Numeric columns are float64 (``qp_iters`` int64), ``status`` and ``qp_fallback`` arrays of
    str.
    """
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise NanompcError(f"{path}: empty log")
    header, body = rows[0], rows[1:]
    cols = list(zip(*body)) if body else [()] * len(header)
    out: Dict[str, np.ndarray] = {}
    for name, col in zip(header, cols):
        if name in ("status", "qp_fallback"):
            out[name] = np.array(col, dtype=str)
        elif name == "qp_iters":
            out[name] = np.array(col, dtype=np.int64)
        else:
            out[name] = np.array(col, dtype=np.float64)
    return out


def _dataframe(log: Dict[str, np.ndarray]):
    try:
        import pandas as pd
    except ImportError:
        return None
    return pd.DataFrame(log)


@dataclass
class SimResult:
    """A finished ``sim``: the summary (the CLI's ``--json`` object) and the log.

    ``log`` maps each column of log.csv (README.md, "sim") to a numpy array; ``df`` is the same as
    a pandas DataFrame when pandas is installed, else None. ``pos``, ``quat``, ``vel``, ``u`` and
    ``pos_ref`` stack the columns into (steps, 3/4) arrays.
    """

    summary: Dict[str, Any]
    log: Dict[str, np.ndarray]
    config_toml: str
    exit_status: int

    @property
    def crashed(self) -> bool:
        """Whether the vehicle crashed (the CLI's exit status 3)."""
        return bool(self.summary.get("crashed", self.exit_status == 3))

    @property
    def df(self):
        """The log as a pandas DataFrame, or None without pandas."""
        return _dataframe(self.log)

    def _stack(self, *names: str) -> np.ndarray:
        return np.column_stack([self.log[n] for n in names])

    @property
    def t(self) -> np.ndarray:
        """Control instants, s."""
        return self.log["t"]

    @property
    def pos(self) -> np.ndarray:
        """Positions, (steps, 3), m."""
        return self._stack("px", "py", "pz")

    @property
    def quat(self) -> np.ndarray:
        """Attitudes [qw, qx, qy, qz], (steps, 4)."""
        return self._stack("qw", "qx", "qy", "qz")

    @property
    def vel(self) -> np.ndarray:
        """Velocities, (steps, 3), m/s."""
        return self._stack("vx", "vy", "vz")

    @property
    def u(self) -> np.ndarray:
        """Commands [T (N), wx, wy, wz (rad/s)], (steps, 4)."""
        return self._stack("T", "wx", "wy", "wz")

    @property
    def pos_ref(self) -> np.ndarray:
        """Reference positions, (steps, 3), m."""
        return self._stack("px_ref", "py_ref", "pz_ref")


def sim(scenario: str = "helix", *, out=None, **options) -> SimResult:
    """Fly a scenario (or a trajectory file's path) as ``nanompc sim`` does.

    Keywords are the command line's flags (``plant="realistic"|"ideal"|"firmware"``,
    ``horizon=20``, ``rate=50.0``, ``preset="reference"``, ``config="run.toml"``, ...; see
    ``nanompc sim --help``); None leaves a flag out. ``out`` keeps the run's folder (log.csv,
    summary.json, config.toml) there instead of a temporary one. The same checks and messages
    as the command line: a bad value raises :class:`NanompcError`. The GIL is released while it
    flies.
    """
    unknown = set(options) - set(_SIM_FLAGS)
    if unknown:
        raise TypeError(
            f"sim() got unexpected keyword(s) {', '.join(sorted(unknown))}; allowed: {', '.join(_SIM_FLAGS)}"
        )
    with tempfile.TemporaryDirectory(prefix="nanompc-sim-") as tmp:
        folder = os.fspath(out) if out is not None else tmp
        args = ["sim", os.fspath(scenario), "--json", "--no-plots", "--out", folder]
        code, text = run_cli(args + _flags(options))
        summary = json.loads(text)
        log = read_log(os.path.join(folder, "log.csv"))
        with open(os.path.join(folder, "config.toml")) as f:
            config_toml = f.read()
    return SimResult(summary=summary, log=log, config_toml=config_toml, exit_status=code)


@dataclass
class CompareResult:
    """``nanompc compare``: per controller (``nmpc``, ``pid``, ``geometric``) its summary and,
    with ``logs=True``, its log (numpy arrays; ``dfs`` as DataFrames with pandas)."""

    summaries: Dict[str, Dict[str, Any]]
    logs: Dict[str, Dict[str, np.ndarray]] = field(default_factory=dict)
    exit_status: int = 0

    @property
    def dfs(self):
        """Each controller's log as a pandas DataFrame (None without pandas)."""
        return {k: _dataframe(v) for k, v in self.logs.items()}


def compare(
    scenario: str = "helix",
    *,
    seed: Optional[int] = None,
    plant: Optional[str] = None,
    cf_firmware=None,
    logs: bool = False,
) -> CompareResult:
    """The NMPC, the cascaded PID and the geometric controller on the realistic plant, as
    ``nanompc compare`` (same noise draw). ``logs=True`` also returns each controller's log (it
    writes the comparison's figures in a temporary folder on the way, which takes longer)."""
    flags = _flags({"seed": seed, "plant": plant, "cf_firmware": cf_firmware})
    if not logs:
        code, text = run_cli(["compare", os.fspath(scenario), "--json"] + flags)
        return CompareResult(summaries=json.loads(text), exit_status=code)
    with tempfile.TemporaryDirectory(prefix="nanompc-compare-") as tmp:
        code, text = run_cli(["compare", os.fspath(scenario), "--json", "--out", tmp] + flags)
        summaries = json.loads(text)
        found = {
            name: read_log(os.path.join(tmp, name, "log.csv"))
            for name in summaries
            if os.path.exists(os.path.join(tmp, name, "log.csv"))
        }
    return CompareResult(summaries=summaries, logs=found, exit_status=code)


@dataclass
class SweepResult:
    """``nanompc sweep``: the per-controller summary and one row per run (numpy arrays by
    column; ``df`` with pandas). ``csv`` is the CSV file ``nanompc sweep --out`` writes, byte
    for byte (the sweep's scenario, seed, runs and shard on every row)."""

    summary: Dict[str, Any]
    rows: Dict[str, np.ndarray]
    csv: str = ""

    @property
    def df(self):
        """The rows as a pandas DataFrame (None without pandas)."""
        return _dataframe(self.rows)


def _sweep_flags(runs, seed, plant, cf_firmware) -> list:
    return _flags({"runs": runs, "seed": seed, "plant": plant, "cf_firmware": cf_firmware})


def _sweep_result(csv_text: str, summary_json: str) -> SweepResult:
    table = list(csv.reader(csv_text.splitlines()))
    header, body = table[0], table[1:]
    rows: Dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        col = [r[i] for r in body]
        try:
            rows[name] = np.array(col, dtype=np.float64)
        except ValueError:
            rows[name] = np.array(col, dtype=str)
    return SweepResult(summary=json.loads(summary_json), rows=rows, csv=csv_text)


def _run_sweep(scenario, flags: list) -> "tuple[str, str]":
    with tempfile.TemporaryDirectory(prefix="nanompc-sweep-") as tmp:
        path = os.path.join(tmp, "sweep.csv")
        _, text = run_cli(["sweep", os.fspath(scenario), "--json", "--out", path] + flags)
        with open(path, newline="") as f:
            return f.read(), text


def sweep_shard(
    scenario: str,
    runs: int,
    index: int,
    count: int,
    seed: Optional[int] = None,
    plant: Optional[str] = None,
    cf_firmware=None,
) -> str:
    """One shard of a sweep (``nanompc sweep --shard index/count --out``), returned as its CSV
    text. The task :func:`sweep` submits to an executor; a module-level function, so it pickles
    by name to any worker with the package installed."""
    flags = _sweep_flags(runs, seed, plant, cf_firmware) + ["--shard", f"{index}/{count}"]
    return _run_sweep(scenario, flags)[0]


def merge_shards(csv_texts) -> SweepResult:
    """The shards' CSV texts merged exactly as ``nanompc sweep-merge`` does (it runs it): the
    result, ``csv`` included, equals the unsharded sweep's. A shard missing, given twice or of
    another sweep raises :class:`NanompcError` naming it."""
    with tempfile.TemporaryDirectory(prefix="nanompc-merge-") as tmp:
        files = []
        for i, text in enumerate(csv_texts):
            files.append(os.path.join(tmp, f"shard-{i}.csv"))
            with open(files[-1], "w", newline="") as f:
                f.write(text)
        merged = os.path.join(tmp, "sweep.csv")
        _, summary = run_cli(["sweep-merge"] + files + ["--out", merged, "--json"])
        with open(merged, newline="") as f:
            return _sweep_result(f.read(), summary)


def _stderr_progress(done: int, total: int) -> None:
    import sys

    sys.stderr.write(f"\rsweep: {done}/{total} shards done")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _run_tasks(executor, calls, progress) -> list:
    """Runs ``calls`` (argument tuples of :func:`sweep_shard`) on ``executor``, calling
    ``progress(done, total)`` as shards finish; returns the results in any order."""
    import time

    total = len(calls)
    results = []

    def finished(value):
        results.append(value)
        if progress:
            progress(len(results), total)

    if progress:
        progress(0, total)
    if hasattr(executor, "submit"):
        # concurrent.futures executors, dask.distributed.Client: futures with done()/result().
        pending = [executor.submit(sweep_shard, *c) for c in calls]
        import concurrent.futures as cf

        if all(isinstance(f, cf.Future) for f in pending):
            for f in cf.as_completed(pending):
                finished(f.result())
            return results
        while pending:
            still = []
            for f in pending:
                if f.done():
                    finished(f.result())
                else:
                    still.append(f)
            pending = still
            if pending:
                time.sleep(0.05)
        return results
    if hasattr(executor, "imap_unordered"):
        # multiprocessing-style pools (ray.util.multiprocessing.Pool).
        for value in executor.imap_unordered(_call_star, calls):
            finished(value)
        return results
    if hasattr(executor, "map"):
        for value in executor.map(_call_star, calls):
            finished(value)
        return results
    raise TypeError(
        f"executor: {type(executor).__name__} has neither submit() nor map() "
        "(a concurrent.futures executor, dask.distributed.Client, ray.util.multiprocessing.Pool)"
    )


def _call_star(args: tuple) -> str:
    return sweep_shard(*args)


def sweep(
    scenario: str = "helix",
    *,
    runs: int,
    seed: Optional[int] = None,
    shard: Optional[str] = None,
    plant: Optional[str] = None,
    cf_firmware=None,
    executor=None,
    shards: Optional[int] = None,
    progress=True,
) -> SweepResult:
    """A randomised robustness campaign, as ``nanompc sweep SCENARIO --runs K``.

    With ``executor`` (anything with ``submit`` returning futures, such as
    ``concurrent.futures.ProcessPoolExecutor`` or ``dask.distributed.Client``, or with
    ``imap_unordered``/``map``, such as ``ray.util.multiprocessing.Pool``) the sweep is split
    into ``shards`` tasks (default ``min(runs, 16)``), each a :func:`sweep_shard`, and merged
    by :func:`merge_shards`: the result equals the unsharded sweep's, ``csv`` byte for byte.
    ``progress`` is called as ``progress(done, total)`` when a shard finishes (True: a line on
    stderr; False: nothing). docs/campaigns.md.
    """
    if executor is None:
        if shards is not None:
            raise TypeError("sweep(): shards= goes with executor=")
        flags = _sweep_flags(runs, seed, plant, cf_firmware)
        if shard is not None:
            flags += ["--shard", shard]
        return _sweep_result(*_run_sweep(scenario, flags))
    if shard is not None:
        raise TypeError("sweep(): shard= and executor= exclude each other (the executor runs every shard)")
    count = min(runs, 16) if shards is None else shards
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= runs:
        raise ValueError(f"shards: {count!r} outside 1..={runs} (at most one shard per run)")
    report = _stderr_progress if progress is True else progress or None
    calls = [(os.fspath(scenario), runs, i, count, seed, plant, cf_firmware) for i in range(count)]
    return merge_shards(_run_tasks(executor, calls, report))
