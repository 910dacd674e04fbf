"""A run's configuration, the paper's daily tuning loop around the closed loop (Algorithm 1,
Secs. 2, 4.2, 5), cached runs and sweeps.

One *run* (:class:`RunConfig`) is a method (``"baseline"``, ``"pbo"`` or ``"cpbo"``), an
occupant type, a seed and a protocol, simulated on the building FMU for ``n_days`` calendar
days after a warm-up under the FMU's own controller. :func:`simulate` is the daily loop.
:func:`run` loads a finished run from the run store (:mod:`cpbo_lite.runstore`) or simulates
and stores it; :func:`run_sweep` computes many (:mod:`cpbo_lite.dispatch`) and stores each
as it arrives. DEVELOPING.md's "Results are cached and resumable" and "Running sweeps on a
cluster" say what a user can rely on.
"""

from __future__ import annotations

import contextlib
import functools
import math
import tempfile
import time
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import config, dispatch, engine, files, runstore
from .arx import ARXModel, load_model
from .building import BuildingLike, building_record, open_building, record_label
from .mpc import MPCController, MPCSettings, StepRecord, mpc_theta_bounds
from .occupants import OCCUPANT_KINDS, Occupant, PMVSettings, discomfort, theta2_target_c
from .pbo import PBOSettings, PreferenceTuner
from .runstore import RunResult
from .schedule import baseline_setpoint_c, occupied_day, occupied_mask

METHODS: tuple[str, ...] = ("baseline", "pbo", "cpbo", "fixed", "rule")
#: The tuners: the occupant's answers choose theta.
TUNED_METHODS: tuple[str, ...] = ("pbo", "cpbo")
#: The reference policies: the same MPC with a theta that learns nothing (``"fixed"``: the
#: run's ``theta`` on every occupied day) or that knows the comfort utility (``"rule"``:
#: theta1 = max Theta1 and theta2 = clip(z + 20, Theta2), :func:`rule_theta`).
REFERENCE_METHODS: tuple[str, ...] = ("fixed", "rule")
#: The baseline's setpoints: "protocol" (BOPTEST's schedule, with the weekends heated
#: under the every-day protocol, :func:`cpbo_lite.schedule.baseline_setpoint_c`) or
#: "boptest" (BOPTEST's schedule on every protocol: its weekend setback).
BASELINE_SCHEDULES: tuple[str, ...] = ("protocol", "boptest")
#: When theta is proposed: "morning" (at the start of each occupied day, the paper's
#: Algorithm 1) or "evening" (at the end of the occupied hours of the previous occupied
#: day, so that the MPC's look-ahead into a day, e.g. Sunday night's into Monday, already
#: uses that day's theta).
THETA_TIMINGS: tuple[str, ...] = ("morning", "evening")


# --------------------------------------------------------------------------------------
# configuration and its key
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything that defines one tuning run (and therefore its key in the run store).

    Attributes
    ----------
    method : "baseline" (the FMU's own controller), "pbo" (static) or "cpbo" (contextual)
        PBO, or a reference policy: "fixed" (``theta`` every day) or "rule" (:func:`rule_theta`).
    occupant : "energy" or "comfort"; ignored by the baseline and the reference policies,
        whose trajectories do not depend on it (both are recorded).
    seed : seed of the tuner's random choices (and of noisy answers); ignored by the baseline
        and the reference policies.
    start_day : first tuning day of the year (config: 42).
    n_days : number of tuning days T (config: 60).
    warmup_start_day : start of the warm-up under the baseline controller (config: 28).
    protocol : when the occupant is present, "occupied" (weekdays 07-19 h; default) or
        "everyday" (:data:`cpbo_lite.config.PROTOCOLS`): the days the occupant answers and
        the tuner proposes for, the hours the comfort occupant scores and the MPC applies
        theta in (the run's MPC is given it, :meth:`controller`).
    pbo : settings of the preferential BO tuner; its ``theta_bounds`` are the run's one Theta
        (which the run's MPC is given too, :meth:`controller`) and its ``context_bounds``
        the range the day's context is clipped to.
    mpc : settings of the economic MPC (default: the paper's).
    pmv : PMV inputs of the comfort occupant (recorded for every run).
    noise_scale : Bradley-Terry noise scale of the answers (0 = the paper's noiseless occupant).
    mapping_points : number of contexts over the tuner's ``context_bounds`` at which the
        learned model's theta*(z) is stored at the end of a tuned run (Fig. 6).
    fmu_path : the building FMU (relative to the repository root unless absolute); None is
        the FMU the project's runs use, :func:`cpbo_lite.config.fmu_path` (``$CPBO_FMU`` or
        our emulator), looked up when the run needs it. Only its content enters the key.
    arx_path : the ARX model file (relative to the repository root unless absolute); only its
        content enters the key.
    building : "fmu" (the FMU at ``fmu_path``) or ``"module:callable"`` making a stand-in with
        the same interface (for tests; then ``fmu_path`` is not read).
    theta : the fixed policy's theta (theta1 [EUR/kWh], theta2 [degC]), in the tuner's Theta;
        required by "fixed", None for every other method.
    baseline_schedule : the baseline's setpoints, one of :data:`BASELINE_SCHEDULES`.
    theta_timing : when theta is proposed, one of :data:`THETA_TIMINGS`.
    """

    method: str
    occupant: str = "energy"
    seed: int = 0
    start_day: int = config.TUNING_START_DAY
    n_days: int = config.TUNING_DAYS
    warmup_start_day: int = config.WARMUP_START_DAY
    protocol: str = config.DEFAULT_PROTOCOL
    pbo: PBOSettings = field(default_factory=PBOSettings)
    mpc: MPCSettings = field(default_factory=MPCSettings)
    pmv: PMVSettings = field(default_factory=PMVSettings)
    noise_scale: float = 0.0
    mapping_points: int = 41
    fmu_path: str | None = None
    arx_path: str = config.FULL.arx_model
    building: str = "fmu"
    theta: tuple[float, float] | None = None
    baseline_schedule: str = "protocol"
    theta_timing: str = "morning"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.occupant not in OCCUPANT_KINDS:
            raise ValueError(f"occupant must be one of {OCCUPANT_KINDS}, got {self.occupant!r}")
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.n_days, int | np.integer) or self.n_days < 1:
            raise ValueError(f"n_days must be an integer >= 1, got {self.n_days!r}")
        if not (0 <= self.warmup_start_day <= self.start_day):
            raise ValueError(
                f"need 0 <= warmup_start_day <= start_day, got {self.warmup_start_day} and "
                f"{self.start_day}"
            )
        if self.start_day + self.n_days > 365:
            raise ValueError(
                f"start_day + n_days must stay within the year (<= 365), got "
                f"{self.start_day} + {self.n_days}"
            )
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise ValueError(f"noise_scale must be >= 0, got {self.noise_scale}")
        if not isinstance(self.mapping_points, int | np.integer) or self.mapping_points < 2:
            raise ValueError(f"mapping_points must be an integer >= 2, got {self.mapping_points}")
        config.check_protocol(self.protocol, "RunConfig.protocol")
        if not isinstance(self.mpc, MPCSettings):  # leave it out for the paper's settings
            raise ValueError(f"RunConfig.mpc must be an MPCSettings, got {self.mpc!r}")
        if not self.is_baseline:  # the MPC's check of Theta (e.g. theta2 within its bounds)
            mpc_theta_bounds(self.pbo.theta_bounds, self.mpc)
        if (self.method == "fixed") != (self.theta is not None):
            raise ValueError(f"RunConfig.theta is required by method 'fixed' and only by it, "
                             f"got theta={self.theta!r} for method {self.method!r}")  # fmt: skip
        if self.theta is not None:
            object.__setattr__(self, "theta", config.check_theta(
                self.theta, self.pbo.theta_bounds, name="RunConfig.theta"))  # fmt: skip
        if self.baseline_schedule not in BASELINE_SCHEDULES:
            raise ValueError(f"RunConfig.baseline_schedule must be one of {BASELINE_SCHEDULES}, "
                             f"got {self.baseline_schedule!r}")  # fmt: skip
        if self.theta_timing not in THETA_TIMINGS:
            raise ValueError(f"RunConfig.theta_timing must be one of {THETA_TIMINGS}, got "
                             f"{self.theta_timing!r}")  # fmt: skip

    @property
    def is_baseline(self) -> bool:
        """Whether this is the FMU's own controller (no MPC, no tuner)."""
        return self.method == "baseline"

    @property
    def learns(self) -> bool:
        """Whether a tuner chooses theta from the occupant's answers (PBO or contextual PBO)."""
        return self.method in TUNED_METHODS

    @property
    def setback(self) -> bool:
        """Whether this baseline keeps BOPTEST's weekend setback on days the protocol
        scores (the "boptest" schedule under the every-day protocol)."""
        return (self.is_baseline and self.protocol == "everyday"
                and self.baseline_schedule == "boptest")  # fmt: skip

    def policy(self) -> str:
        """The run's policy as the tables name it: ``baseline`` (``baseline-setback`` for
        :attr:`setback`), ``pbo``, ``cpbo``, ``fixed-<theta1>-<theta2>`` or ``rule``."""
        if self.method == "fixed":
            return f"fixed-{self.theta[0]:g}-{self.theta[1]:g}"
        return "baseline-setback" if self.setback else self.method

    def resolved(self, name: str) -> Path:
        """Absolute path of ``fmu_path`` or ``arx_path`` (the ``name``)."""
        value = getattr(self, name)
        return config.fmu_path() if value is None else config.resolve(value)

    def fmu(self) -> Path | None:
        """The FMU this run simulates (``fmu_path`` resolved), or None for a stand-in."""
        return self.resolved("fmu_path") if self.building == "fmu" else None

    def building_record(self) -> dict[str, Any]:
        """The record of the building this run simulates
        (:func:`cpbo_lite.building.building_record`: the FMU at ``fmu_path``, checked, or
        the stand-in ``building``)."""
        return building_record(self.building, fmu_path=self.fmu())

    def controller(self, model: ARXModel, theta: Sequence[float]) -> MPCController:
        """The run's economic MPC on ``model``, starting with ``theta``: the settings ``mpc``,
        the run's protocol and the tuner's Theta (so that it accepts every theta the tuner
        proposes)."""
        return MPCController(model, tuple(float(v) for v in theta), self.mpc, self.protocol,
                             self.pbo.theta_bounds)  # fmt: skip

    def label(self) -> str:
        """Short human-readable name, e.g. ``cpbo-comfort-s3`` or ``baseline`` (with
        ``-everyday`` appended under a protocol other than the default)."""
        name = f"{self.method}-{self.occupant}-s{self.seed}" if self.learns else self.policy()
        if self.theta_timing != "morning":
            name = f"{name}-{self.theta_timing}"
        return name if self.protocol == config.DEFAULT_PROTOCOL else f"{name}-{self.protocol}"

    def warm_up_key(self) -> runstore.Key:
        """The key of the end state of this run's warm-up (:func:`_warm_up`), with the input
        files hashed now: the store's version, the two days, the building (and the FMU's
        sha256) and the code of the run's modules, which every run on that building and
        those days shares, whatever its method, occupant or seed."""
        payload: dict[str, Any] = {
            "cache_version": runstore.CACHE_VERSION,
            "kind": "warm-up end state",
            "warmup_start_day": self.warmup_start_day,
            "start_day": self.start_day,
            "step_s": config.STEP_S,
            "building": self.building,
            "code_sha256": runstore.code_sha256(),
        }
        if (fmu := self.fmu()) is not None:
            payload["fmu_sha256"] = files.file_sha256(fmu)
        return runstore.Key(payload, f"warmup-d{self.warmup_start_day}-d{self.start_day}")

    def key_payload(self) -> dict[str, Any]:
        """What the run's key hashes (:func:`cpbo_lite.runstore.run_key`): its warm-up's
        (:meth:`warm_up_key`: the inputs and the code), and the settings of the run.

        The baseline's payload leaves out the settings it does not use (occupant, seed,
        tuner, MPC, ARX model), so all occupants and seeds share one baseline run; a
        reference policy's leaves out the occupant, the seed and the tuner (but Theta), which
        it does not use either; the protocol is in every payload (it decides which hours are
        scored, and the baseline's weekend setpoints).
        """
        payload = {**self.warm_up_key().payload, "kind": "closed-loop run",
                   "method": self.method, "n_days": self.n_days, "protocol": self.protocol,
                   "pmv": runstore.canonical(self.pmv)}  # fmt: skip
        if self.is_baseline:
            payload["setback"] = self.setback
            return payload
        payload.update(mpc=runstore.canonical(self.mpc), theta_timing=self.theta_timing,
                       arx_sha256=files.file_sha256(self.resolved("arx_path")))  # fmt: skip
        if self.learns:
            payload.update(occupant=self.occupant, seed=int(self.seed),
                           pbo=runstore.canonical(self.pbo), noise_scale=self.noise_scale,
                           mapping_points=self.mapping_points)  # fmt: skip
        else:
            payload.update(theta=self.theta, theta_bounds=self.pbo.theta_bounds)
        return payload


class InputsChangedError(RuntimeError):
    """An input file (FMU, ARX model) changed while a run was being simulated."""


class TimingDependentWarning(UserWarning):
    """A run's result depended on the wall clock (an MPC solve stopped by its time limit), so
    it was not cached."""


def rule_theta(z_c: float, theta_bounds: config.ThetaBounds) -> tuple[float, float]:
    """The rule that knows the comfort utility: theta1 = max Theta1 (theta2 acts at every
    daytime price) and theta2 = clip(z + 20, Theta2) [degC], the comfort occupant's adaptive
    target T_env + 20 C at the day's context ``z_c`` [degC] (paper, Sec. 4.2)."""
    return float(theta_bounds[0][1]), float(theta2_target_c(z_c, theta_bounds[1]))


# --------------------------------------------------------------------------------------
# the daily loop
# --------------------------------------------------------------------------------------
def simulate(cfg: RunConfig, *, warm_up_store: str | Path | None = None) -> RunResult:
    """Simulate one run (no cache of runs): the paper's Algorithm 1 around the closed loop.

    After the warm-up (:func:`_warm_up`), each calendar day t of the run:

    1. the context z_t = the day's mean outdoor temperature [C] from the forecast of its 96
       steps (the occupant's T_env too, :func:`day_metrics`);
    2. on an occupied day (:func:`cpbo_lite.schedule.occupied_day`) the tuner proposes
       theta_t = (theta1 [EUR/kWh], theta2 [C]) at z_t, clipped to the tuner's
       ``context_bounds``. An unoccupied day gets no proposal and records theta as NaN: its
       MPC keeps the last theta (before the first occupied day, the centre of Theta), which
       only shapes its look-ahead into the next occupied morning;
    3. the economic MPC runs 96 receding-horizon steps of 900 s on the building
       (:func:`cpbo_lite.engine.run_steps`), every day;
    4. the day's cost c_t (every day) and discomfort d_t (over the occupied hours) are taken
       from the realised trajectory; on an occupied day the occupant's J_t = -c_t or -d_t is
       compared with J of the previous occupied day (Monday with Friday) and the answer
       q_t = 1[J_t >= J_prev] is given to the tuner.

    The baseline uses the FMU's own controller throughout (no MPC, no tuner) and records the
    cost and the discomfort, so one baseline serves both occupants. Nothing depends on the
    wall clock but the MPC's guard against a hung solver (``MPCSettings.time_limit_s``): a
    solve it stopped is counted in ``meta["mpc_time_limited"]`` and makes the run
    ``meta["timing_dependent"]``, which the store refuses. ``warm_up_store`` is a results
    folder from which the warm-up's end state is reused (and to which it is saved); the result
    is the same with or without it.
    """
    t_wall = time.perf_counter()
    warm_key = cfg.warm_up_key() if warm_up_store is not None else None
    mpc_run, learns = not cfg.is_baseline, cfg.learns
    occupant = Occupant(kind=cfg.occupant, noise_scale=cfg.noise_scale, seed=cfg.seed,
                        pmv=cfg.pmv)  # fmt: skip
    days = range(cfg.start_day, cfg.start_day + cfg.n_days)
    occupied = {day: occupied_day(day, cfg.protocol) for day in days}
    with contextlib.ExitStack() as opened:
        building = make_building(cfg)
        if hasattr(building, "close"):
            opened.callback(building.close)  # the FMU instance and its extracted files
        tuner = None
        if mpc_run:
            model = load_model(cfg.resolved("arx_path"),
                               fitted_on=building_record(cfg.building, building))  # fmt: skip
            if learns:
                tuner = PreferenceTuner(cfg.pbo, contextual=cfg.method == "cpbo",
                                        seed=int(cfg.seed))  # fmt: skip
            ys, us = _warm_up(building, cfg, model.n, warm_up_store, warm_key)
            ctrl = cfg.controller(model, tuple(float(np.mean(b)) for b in cfg.pbo.theta_bounds))
            ctrl.initialise(ys, us)
            policy = engine.mpc_policy(ctrl)
        else:
            ys, _ = _warm_up(building, cfg, 1, warm_up_store, warm_key)
            ctrl = policy = None
        y_now = float(ys[-1])
        reader = engine.ForecastReader(building)
        meter = engine.EnergyMeter(building)
        setpoint = None if policy is not None else (
            lambda t: float(baseline_setpoint_c(t, "occupied" if cfg.setback else cfg.protocol)))
        run_columns = {"method": cfg.method, "policy": cfg.policy(),
                       "occupant": cfg.occupant if learns else "both",
                       "seed": int(cfg.seed) if learns else -1,
                       "protocol": cfg.protocol}  # fmt: skip
        proposed: dict[int, tuple[tuple[float, float], float]] = {}  # day: (theta, seconds)

        def propose(day: int, z: float) -> None:
            """Choose ``day``'s theta at its context ``z`` and give it to the MPC."""
            t0 = time.perf_counter()
            if learns:
                z_in = float(np.clip(z, *cfg.pbo.context_bounds))
                theta = tuple(float(v) for v in tuner.propose(z_in))
            else:
                theta = cfg.theta if cfg.method == "fixed" else rule_theta(z, cfg.pbo.theta_bounds)
            proposed[day] = (theta, time.perf_counter() - t0)
            ctrl.set_theta(theta)  # checked against the MPC's Theta, which is the tuner's

        def steps(t_s: float, n: int) -> pd.DataFrame:
            nonlocal y_now
            table = engine.run_steps(building, t_s, n, policy, y_now_c=y_now, meter=meter,
                                     controller="mpc" if mpc_run else "baseline",
                                     setpoint_c=setpoint)  # fmt: skip
            y_now = engine.last_y_c(table)
            return table

        evening = mpc_run and cfg.theta_timing == "evening"
        if evening and (first := next((d for d in days if occupied[d]), None)) is not None:
            propose(first, reader.day_context_ahead_c(first, cfg.start_day * config.DAY_S))
        day_rows: list[dict[str, Any]] = []
        step_rows: list[pd.DataFrame] = []
        j_prev = math.nan  # J of the previous occupied day

        def answer(j: float, day: int) -> float:
            """The occupant's answer on ``day`` (NaN without a previous occupied day)."""
            nonlocal j_prev
            q = math.nan
            if learns and math.isfinite(j_prev):
                q = occupant.feedback(j, j_prev, day=day)
                tuner.observe(q)
            j_prev = j
            return q

        for day in days:
            t_day = day * config.DAY_S
            z = reader.day_context_c(day)
            if mpc_run and occupied[day] and not evening:
                propose(day, z)
            theta, propose_s = proposed.get(day, ((math.nan, math.nan), 0.0))
            n_rec0 = len(ctrl.records) if mpc_run else 0
            j = q = math.nan
            if evening and occupied[day]:
                # the answer at the end of the occupied hours, on what is known by then (the
                # occupied hours' discomfort, the cost since midnight), then the next
                # occupied day's theta, which the MPC's look-ahead uses from now on
                n_day = round(config.DAYTIME_END_H * 3600 / config.STEP_S)
                part = steps(t_day, n_day)
                known = day_metrics(part, cfg.pmv, t_env_c=z, protocol=cfg.protocol)
                j = occupant.utility(cost_eur=known["cost_eur"],
                                     discomfort_total=known["discomfort"])  # fmt: skip
                q = answer(j, day)
                t_now = t_day + n_day * config.STEP_S
                later = next((d for d in days if d > day and occupied[d]), None)
                if later is not None:
                    propose(later, reader.day_context_ahead_c(later, t_now))
                table = pd.concat([part, steps(t_now, config.STEPS_PER_DAY - n_day)],
                                  ignore_index=True)  # fmt: skip
            else:
                table = steps(t_day, config.STEPS_PER_DAY)
            metrics = day_metrics(table, cfg.pmv, t_env_c=z, protocol=cfg.protocol)
            if occupied[day] and not evening:
                j = occupant.utility(cost_eur=metrics["cost_eur"],
                                     discomfort_total=metrics["discomfort"])  # fmt: skip
                q = answer(j, day)
            day_rows.append({**run_columns, "day": day, "z_c": z,
                             "theta1": theta[0], "theta2": theta[1],
                             **metrics, "J": j if learns else math.nan, "q": q,
                             **_solve_stats(ctrl.records[n_rec0:] if mpc_run else []),
                             "propose_s": propose_s})  # fmt: skip
            step_rows.append(_stored_steps(table, mpc_run).assign(day=day))

    mapping = pd.DataFrame(columns=["z", "theta1", "theta2"])
    if learns:
        zs = np.linspace(*cfg.pbo.context_bounds, cfg.mapping_points)
        best = [tuner.best(float(zz)) for zz in zs]
        mapping = pd.DataFrame(
            {"z": zs, "theta1": [b[0] for b in best], "theta2": [b[1] for b in best]}
        )
    records = ctrl.records if mpc_run else []
    time_limited = int(sum(r.stopped_by == "time" for r in records))
    meta = {
        "wall_s": time.perf_counter() - t_wall,
        "label": cfg.label(),
        "numpy": np.__version__,
        "pandas": pd.__version__,
        "mpc_stopped_short": int(sum(bool(r.stopped_by) for r in records)),
        "mpc_time_limited": time_limited,
        # a solve stopped by the wall clock makes the result depend on the machine's load
        "timing_dependent": time_limited > 0,
    }
    return RunResult(config=cfg, key=runstore.run_key(cfg), days=pd.DataFrame(day_rows),
                     mapping=mapping,
                     steps=pd.concat(step_rows, ignore_index=True), meta=meta)  # fmt: skip


def _solve_stats(recs: list[StepRecord]) -> dict[str, Any]:
    """A day's statistics of its MPC solves ``recs`` (none for the baseline): their count,
    fallbacks, solves stopped short of optimality and their iterations, solve times [ms]
    and the largest comfort slack [K]."""
    solve_ms = np.array([1e3 * r.solve_time_s for r in recs]) if recs else np.array([np.nan])
    slack = np.array([r.max_slack for r in recs if r.success]) if recs else np.array([])
    return {
        "mpc_solves": len(recs),
        "mpc_fallbacks": int(sum(not r.success for r in recs)),
        "mpc_stopped_short": int(sum(bool(r.stopped_by) for r in recs)),
        "mpc_iterations_max": max((r.iterations for r in recs), default=-1),
        "mpc_solve_ms_median": float(np.median(solve_ms)),
        "mpc_solve_ms_p95": float(np.percentile(solve_ms, 95)),
        "mpc_solve_ms_max": float(np.max(solve_ms)),
        "mpc_max_slack_k": float(slack.max()) if slack.size else math.nan,
    }


def day_metrics(
    steps: pd.DataFrame, pmv: PMVSettings, *, t_env_c: float, protocol: str
) -> dict[str, float]:
    """Cost and discomfort of one day from its 96 rows of a step table (:mod:`.engine`).

    The cost is the integral of the steps' mean power ``q_mean_w`` times the price during
    each step (:func:`cpbo_lite.engine.total_cost_eur`). The discomfort is taken over the
    zone temperatures ``y_next_c`` [C], sampled at the ends of the steps t_{k+1}, in the
    occupied hours of ``protocol`` (:func:`cpbo_lite.schedule.occupied_mask` at those sample
    times); a day without occupied hours has no discomfort (NaN) and ``occupied`` False.
    ``t_env_c`` is the day's mean outdoor temperature T_env [C]: the loop passes the context
    z_t, which the paper defines as that same quantity (Sec. 4.2), so that the occupant's
    T_env and the tuner's z_t are one number.
    """
    occ = occupied_mask(steps["time_s"].to_numpy(float) + config.STEP_S, protocol)
    out = {"cost_eur": engine.total_cost_eur(steps), "occupied": bool(occ.any())}
    if occ.any():
        d = discomfort(steps["y_next_c"].to_numpy(float), np.array([float(t_env_c)]), occ, pmv)
        parts = (d.total, d.ppd_mean_pct, d.adaptive, d.t_ave_c, d.t_env_c)
    else:
        parts = (math.nan,) * 4 + (float(t_env_c),)
    out.update(zip(("discomfort", "ppd_mean_pct", "adaptive", "t_ave_c", "t_env_c"), parts,
                   strict=True))  # fmt: skip
    out["energy_kwh"] = engine.total_energy_kwh(steps)
    return out


def make_building(cfg: RunConfig) -> BuildingLike:
    """The building a run simulates: the FMU wrapper on ``cfg.fmu_path``, or the stand-in
    named by ``cfg.building`` (:func:`cpbo_lite.building.open_building`)."""
    return open_building(cfg.building, cfg.fmu())


#: The columns of the engine's step table that a run stores (plus ``day``).
STORED_STEP_COLUMNS: tuple[str, ...] = (
    "time_s", "y_next_c", "t_out_next_c", "valve", "reaQHea_y", "q_mean_w", "price",
    "lower_c", "solve_ms", "success",
)  # fmt: skip


def _stored_steps(table: pd.DataFrame, tuned: bool) -> pd.DataFrame:
    """The rows of a day's step table that a run stores (:data:`STORED_STEP_COLUMNS`, in the
    engine's convention: ``time_s`` the start of the step, temperatures in degC). The
    baseline has no MPC, so its ``lower_c`` and ``solve_ms`` are NaN and every step counts
    as a success."""
    out = table.reindex(columns=list(STORED_STEP_COLUMNS))
    if not tuned:
        out["success"] = True
    return out.astype({"success": bool})


#: The columns of the warm-up's step table that its saved end state keeps (exact floats).
WARM_UP_COLUMNS: tuple[str, ...] = ("time_s", "y_c", "y_next_c", *engine.ARX_COLUMNS)


def _warm_up(
    building: BuildingLike,
    cfg: RunConfig,
    n_hist: int,
    store: str | Path | None = None,
    key: runstore.Key | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Baseline control from ``warmup_start_day`` to ``start_day``; returns the last zone
    temperatures [C] (``n_hist + 1`` of them, the last = now) and the ARX input rows (valve,
    outdoor temperature [C], GHI [W/m2]) of the last ``n_hist`` steps.

    With a results folder ``store`` and a building that serialises its state, the warm-up's
    end state (the building's state and the step table's :data:`WARM_UP_COLUMNS`) is read
    from the store under ``key`` (default :meth:`RunConfig.warm_up_key`, taken before the
    building was opened) when it is there, and the building continues from exactly that
    state; else it is computed and stored (unless an input file changed meanwhile). The store
    treats it as a run (:func:`cpbo_lite.runstore.load_state`): verified when read (a damaged
    one is reported and recomputed), written atomically, under its lock.
    """
    t_start = cfg.warmup_start_day * config.DAY_S
    n_steps = (cfg.start_day - cfg.warmup_start_day) * config.STEPS_PER_DAY
    reuse = store is not None and bool(getattr(building, "can_serialize_state", False))
    key = (key or cfg.warm_up_key()) if reuse else None
    # under the state's lock: runs that start together compute their warm-up once (the
    # others wait, then read it); a run holds its own lock first, never the other way
    with runstore.run_lock(key, store) if reuse else contextlib.nullcontext():
        saved = runstore.load_state(key, store) if reuse else None
        if saved is not None:
            t_end = cfg.start_day * config.DAY_S
            building.deserialize_state(saved[0], t_end)  # type: ignore[attr-defined]
            table = pd.DataFrame({c: saved[1][c] for c in WARM_UP_COLUMNS})
        else:
            building.reset(t_start)
            table = engine.run_steps(building, t_start, n_steps)
            if reuse and cfg.warm_up_key().payload == key.payload:  # no input changed meanwhile
                state = building.serialize_state()  # type: ignore[attr-defined]
                arrays = {c: table[c].to_numpy(float) for c in WARM_UP_COLUMNS}
                runstore.write_state(key, state, arrays, store)
    if n_steps >= n_hist + 1:
        ys, us = engine.arx_history(table, n_hist)
        if np.all(np.isfinite(ys)):
            return ys, us
    raise ValueError(
        f"the warm-up ({n_steps} steps) must cover the ARX history of {n_hist + 1} steps; "
        "start the warm-up earlier (warmup_start_day)"
    )


# --------------------------------------------------------------------------------------
# cached runs and sweeps
# --------------------------------------------------------------------------------------
def run(
    cfg: RunConfig,
    *,
    cache_dir: str | Path | None = None,
    force: bool = False,
    warn: bool = True,
) -> RunResult:
    """The result of ``cfg``: loaded from the run store, or simulated and stored.

    A stored run that fails verification is reported (when ``warn``) and recomputed. The run
    is computed under its lock (:func:`cpbo_lite.runstore.run_lock`): a process that finds
    it locked waits and then loads what the lock's holder stored, so a run is computed once
    however many sweeps want it. A result that depended on the wall clock
    (``meta["timing_dependent"]``) is returned with a :class:`TimingDependentWarning` and
    not stored. A computed run is returned as stored (read back), so that it gives the same
    numbers as when it is loaded later.
    """
    return _run(cfg, cache_dir, force, warn)[0]


def _run(cfg: RunConfig, cache_dir: str | Path | None, force: bool, warn: bool
         ) -> tuple[RunResult, bool]:  # fmt: skip
    """:func:`run`, and whether this process computed the run (False: it was loaded, also
    when another process computed it while this one waited for its lock)."""
    if not force:
        hit = runstore.load_run(cfg, cache_dir, warn=warn)
        if hit is not None:
            return hit, False
    with runstore.run_lock(cfg, cache_dir):
        if not force:  # another process may have stored it while this one waited
            hit = runstore.load_run(cfg, cache_dir, warn=False)
            if hit is not None:
                return hit, False
        cache = runstore.results_dir(cache_dir)
        asked = cfg.key_payload()
        res = simulate(cfg, warm_up_store=cache)
        if not _store_returned(cfg, asked, res, cfg.key_payload(), cache):
            return res, True
        # what is stored (e.g. steps at 6 significant digits), so that a run gives the same
        # numbers whether it was computed now or loaded later
        stored = runstore.load_run(cfg, cache_dir)
    if stored is None:
        raise RuntimeError(f"run {cfg.label()} was stored but cannot be read back")
    return stored, True


#: A warm-up's end state as a task carries it: the FMU's state and the arrays of its step
#: table (:data:`WARM_UP_COLUMNS`), as :func:`cpbo_lite.runstore.load_state` returns them.
WarmUpState = tuple[bytes, dict[str, np.ndarray]]


@dataclass(frozen=True, eq=False)
class RunTask:
    """A run as a worker computes it, with the end state of its warm-up when the sweep's
    results folder holds it (else the worker computes the warm-up itself)."""

    config: RunConfig
    warm_up: WarmUpState | None = None

    def label(self) -> str:
        """The run's label."""
        return self.config.label()


def _worker(task: RunTask) -> tuple[RunResult, dict[str, Any], WarmUpState | None]:
    """Simulate one run in a worker process, on any backend; the worker need not see the
    sweep's results folder (a Dask worker may be on another machine).

    Returns the result, the run's key payload as computed here (so that the sweep can check
    that this worker's FMU, ARX model and code are the ones it asked for) and the warm-up's
    end state when this worker computed it (for the sweep to store). A warm-up that comes
    with the task is put in a temporary store of this worker's own (:func:`_warm_up`), so the
    run continues from exactly the state it would read from the results folder.
    """
    cfg, key = task.config, task.config.warm_up_key()
    with tempfile.TemporaryDirectory(prefix="cpbo-warm-up-") as tmp:
        if task.warm_up is not None:
            runstore.write_state(key, *task.warm_up, tmp)
        res = simulate(cfg, warm_up_store=tmp)
        # the warm-up this worker computed (when the building serialises its state)
        computed = None if task.warm_up is not None else runstore.load_state(key, tmp, warn=False)
    return res, cfg.key_payload(), computed


def _store_returned(
    cfg: RunConfig, asked: dict[str, Any], res: RunResult, payload: dict[str, Any], cache: Path
) -> bool:
    """Store a computed run, after checking that it was computed from the inputs asked for
    (``asked``: the key payload when the run was handed out; ``payload``: the one of the
    process that computed it, after the run). Returns False for a result that depended on
    the wall clock, which is not stored (with a :class:`TimingDependentWarning`)."""
    if payload != asked:
        differ = sorted(k for k in asked.keys() | payload.keys() if asked.get(k) != payload.get(k))
        raise InputsChangedError(
            f"run {cfg.label()}: it was computed from other inputs than this process asked "
            f"for ({', '.join(differ)} differ): an input file changed while it ran, or the "
            "worker has another version of the package or other FMU and ARX model files; it "
            "was not stored"
        )
    if res.meta.get("timing_dependent"):
        warnings.warn(
            f"run {cfg.label()}: {res.meta['mpc_time_limited']} MPC solves stopped at their "
            "wall-clock time limit (MPCSettings.time_limit_s), so the result depends on the "
            "machine's load; it is not cached",
            TimingDependentWarning,
            stacklevel=3,
        )
        return False
    runstore.write_run(res, cache)
    return True


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep; the runs it finished are stored, and running it again resumes.
    ``n_stored`` is how many runs it stored; the message says so in one line."""

    def __init__(self, n_stored: int):
        super().__init__(f"interrupted after {n_stored} runs; rerun to resume")
        self.n_stored = n_stored


def stored_runs(cache_dir: str | Path | None = None) -> set[str]:
    """The folders of the runs stored in the results folder (not the warm-up states), e.g. to
    count the runs an interrupted command stored."""
    root = runstore.results_dir(cache_dir)
    if not root.is_dir():
        return set()
    return {p.name for p in root.iterdir() if (p / runstore.RUN_FILES[0]).is_file()}


def _sweep(
    todo: list[RunConfig], cache: Path, backend: str | None, n_workers: int, progress: bool,
    done: list[RunConfig],
) -> dict[str, RunResult]:  # fmt: skip
    """Compute the runs ``todo`` where ``backend`` says; this process, which owns the results
    folder, stores each as it arrives (and the warm-up states the workers computed), and
    appends each run it computed to ``done``. Returns the results that depended on the
    wall clock (not stored), by key.

    A run is handed out under its lock, held until it is stored, so that two sweeps on one
    results folder compute it once: a run whose lock another process holds is skipped here
    (:func:`run_sweep` loads it once that process has stored it). A warm-up already stored is
    sent with each run that needs it; the runs handed out before it is stored compute it too
    (at the same time, so it costs no wall time).
    """
    warm: dict[str, WarmUpState | None] = {}  # by the warm-up's key, None = not stored
    sent: list[tuple[RunConfig, dict[str, Any], runstore.Key, contextlib.ExitStack]] = []
    uncached: dict[str, RunResult] = {}

    def tasks() -> Iterator[RunTask]:  # made when a worker is free, so with the latest state
        for c in todo:
            held = contextlib.ExitStack()
            try:
                held.enter_context(runstore.run_lock(c, cache, wait=False))
            except files.LockBusyError:
                continue  # another sweep computes it
            if runstore.is_cached(c, cache, warn=False):  # stored meanwhile by another sweep
                held.close()
                continue
            key = c.warm_up_key()
            wkey = runstore.run_key(key)
            if warm.get(wkey) is None:
                warm[wkey] = runstore.load_state(key, cache)
            sent.append((c, c.key_payload(), key, held))
            yield RunTask(c, warm[wkey])

    try:
        for i, (res, payload, computed) in dispatch.map_as_completed(
            _worker, tasks(), backend=backend, n_workers=n_workers, desc="tuning runs",
            progress=progress, total=len(todo),
        ):  # fmt: skip
            c, asked, key, held = sent[i]
            if not _store_returned(c, asked, res, payload, cache):  # raises for other inputs
                uncached[res.key] = res
            done.append(c)
            # computed from the inputs asked for, so its warm-up is the one of ``key``
            if computed is not None and warm.get(wkey := runstore.run_key(key)) is None:
                runstore.write_state(key, *computed, cache)
                warm[wkey] = computed
            held.close()
    finally:
        for *_, held in sent:
            held.close()
    return uncached


def unique_configs(configs: Iterable[RunConfig]) -> list[RunConfig]:
    """Drop configurations with the same key (e.g. one baseline per occupant), keep order."""
    first: dict[str, RunConfig] = {}
    for c in configs:
        first.setdefault(runstore.run_key(c), c)
    return list(first.values())


def pending(configs: Iterable[RunConfig], cache_dir: str | Path | None = None) -> list[RunConfig]:
    """The distinct configurations of ``configs`` that are not in the cache yet (a stored run
    that fails verification is reported and counts as pending)."""
    return [c for c in unique_configs(configs) if not runstore.is_cached(c, cache_dir)]


def run_sweep(
    configs: Iterable[RunConfig],
    *,
    n_workers: int = 2,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    backend: str | None = None,
) -> list[RunResult]:
    """Run many configurations, in parallel, caching each.

    Finished runs are loaded from the cache; the others are computed where ``backend`` says
    (:func:`cpbo_lite.dispatch.map_as_completed`, with one worker function on every backend)
    and stored by this process as they arrive (:func:`_sweep`), so an interrupted sweep keeps
    its finished runs and resumes. A run whose worker computed it from other inputs (FMU, ARX
    model, code) is refused, naming what differs. Temporary folders of killed writers are
    deleted first (:func:`cpbo_lite.runstore.clean_stale`). Returns the results in the order
    of ``configs``; they are the same, to the last bit, whatever computed them.

    Parameters
    ----------
    configs : the runs.
    n_workers : worker processes (>= 1) of the process pool (1 runs in this process) or of
        the local Dask cluster; a running scheduler's cluster keeps its own size.
    cache_dir : results folder (default ``data/results``).
    progress : show a tqdm progress bar (on stderr, as text also in a notebook: the
        pipeline sends a notebook's stderr to its terminal and keeps it out of the notebook).
    backend : ``"process"``, ``"local"`` or a Dask scheduler's address; None =
        ``$CPBO_DASK`` (:func:`cpbo_lite.config.dask_backend`: unset = the process pool).

    Raises
    ------
    :class:`cpbo_lite.dispatch.TaskLostError` naming the runs lost when a worker died (a
    Dask cluster first retries them on other workers);
    :class:`cpbo_lite.dispatch.SchedulerError` when the scheduler cannot be reached;
    ValueError for a bad ``backend`` or ``n_workers``; :class:`SweepInterrupted` (a
    ``KeyboardInterrupt`` saying how many runs were stored) on Ctrl-C. The finished runs
    stay stored.
    """
    return _run_sweep(list(configs), n_workers, cache_dir, progress, backend)[0]


def _run_sweep(configs: list[RunConfig], n_workers: int, cache_dir: str | Path | None,
               progress: bool, backend: str | None) -> tuple[list[RunResult], int]:  # fmt: skip
    """:func:`run_sweep`, and how many runs this process computed (not those it loaded,
    also when another sweep computed them while this one waited for their locks)."""
    cache = runstore.results_dir(cache_dir)
    runstore.clean_stale(cache)
    keys = [runstore.run_key(c) for c in configs]
    computed: list[RunConfig] = []
    try:
        uncached = _sweep(pending(configs, cache), cache, backend, n_workers, progress, computed)
        out = []
        for c, key in zip(configs, keys, strict=True):
            if runstore.run_key(c) != key:
                raise InputsChangedError(
                    f"run {c.label()}: the FMU or the ARX model file changed during the sweep "
                    f"(cache {cache}); run the sweep again"
                )
            res = uncached.get(key) or runstore.load_run(c, cache)
            if res is None:
                # computed by another sweep (waits for its lock, then loads it), stored but
                # changed since (reported by load_run), or never stored: compute it here
                res, here = _run(c, cache, False, False)
                if here:
                    computed.append(c)
            out.append(res)
    except KeyboardInterrupt:
        raise SweepInterrupted(len(computed)) from None
    return out, len(computed)


def sweep_configs(
    *,
    seeds: Sequence[int],
    occupants: Sequence[str] = OCCUPANT_KINDS,
    include_baseline: bool = True,
    **common: Any,
) -> list[RunConfig]:
    """The paper's sweep: one baseline plus every tuned method x occupant x seed.

    ``common`` goes to every :class:`RunConfig` (e.g. ``n_days``, ``pbo``, ``arx_path``).
    """
    cfgs = [RunConfig(method="baseline", **common)] if include_baseline else []
    for occ in occupants:
        for m in TUNED_METHODS:
            for s in seeds:
                cfgs.append(RunConfig(method=m, occupant=occ, seed=int(s), **common))
    return cfgs


def reference_configs(
    *, protocol: str, theta2_c: Sequence[float] = config.REFERENCE_THETA2_C, **common: Any
) -> list[RunConfig]:
    """The runs beside the tuners, on the same schedule: a fixed theta = (max Theta1,
    theta2) for each of ``theta2_c`` [degC] (their best is the best constant theta in
    hindsight), the rule (:func:`rule_theta`) and, under the every-day protocol, the baseline
    with BOPTEST's weekend setback (what a study scoring weekends against BOPTEST's own
    schedule compares with). ``common`` goes to every :class:`RunConfig`; the tuner's Theta
    (``common["pbo"].theta_bounds``) is the references' Theta."""
    theta_bounds = common.get("pbo", PBOSettings()).theta_bounds
    hi1 = theta_bounds[0][1]
    cfgs = [RunConfig(method="fixed", theta=(hi1, float(t2)), protocol=protocol, **common)
            for t2 in theta2_c]  # fmt: skip
    cfgs.append(RunConfig(method="rule", protocol=protocol, **common))
    if protocol == "everyday":
        cfgs.append(RunConfig(method="baseline", baseline_schedule="boptest", protocol=protocol,
                              **common))  # fmt: skip
    return cfgs


@dataclass(frozen=True)
class Sweep:
    """A sweep's configurations and runs, as a notebook reads and records them
    (:func:`sweep`, :func:`notebook_sweeps`).

    Attributes
    ----------
    configs : the configurations, in the order given (e.g. :func:`sweep_configs`').
    runs : their results, in the same order.
    computed : distinct runs the sweep computed itself; the others were loaded from the
        cache (also those another sweep computed while this one waited for them).
    wall_s : the sweep's wall time [s].
    """

    configs: list[RunConfig]
    runs: list[RunResult]
    computed: int
    wall_s: float

    @property
    def protocol(self) -> str:
        """The protocol of the first run (a notebook's sweep has one)."""
        return self.configs[0].protocol

    @property
    def pbo(self) -> PBOSettings:
        """The tuner's settings of the first tuned run."""
        return next(c.pbo for c in self.configs if c.learns)

    @property
    def n_seeds(self) -> int:
        """Distinct seeds of the tuned runs."""
        return len({c.seed for c in self.configs if c.learns})

    @property
    def n_days(self) -> int:
        """Tuning days T of the first run."""
        return self.configs[0].n_days

    @functools.cached_property
    def days(self) -> pd.DataFrame:
        """The days of the paper's comparison: the baseline (on the protocol's schedule) and
        the tuners (:func:`days_table`)."""
        return days_table(r for r in self.runs if r.config.learns
                          or (r.config.is_baseline and not r.config.setback))  # fmt: skip

    @functools.cached_property
    def reference_days(self) -> pd.DataFrame:
        """The days of the reference policies (:func:`reference_configs`): ``method``
        "fixed" or "rule", ``policy`` naming each; empty without them."""
        return days_table(r for r in self.runs if r.config.method in REFERENCE_METHODS)

    @functools.cached_property
    def setback_days(self) -> pd.DataFrame:
        """The days of the baseline with BOPTEST's weekend setback under the every-day
        protocol (``policy`` "baseline-setback"); empty without it."""
        return days_table(r for r in self.runs if r.config.setback)

    @functools.cached_property
    def mapping(self) -> pd.DataFrame:
        """All tuned runs' learned theta*(z) (:func:`mapping_table`)."""
        return mapping_table(self.runs)

    def run(self, method: str, seed: int) -> RunResult:
        """The first tuned run of ``method`` with ``seed``."""
        return next(r for r in self.runs if r.config.method == method and r.config.learns
                    and r.config.seed == seed)  # fmt: skip

    def record(self) -> dict[str, Any]:
        """What a notebook records of its sweep: ``runs_computed`` and ``fmu`` (the
        building every run simulated, :meth:`RunConfig.building_record`)."""
        return {"runs_computed": self.computed, "fmu": self.configs[0].building_record()}


def sweep(configs: Sequence[RunConfig], *, n_workers: int = 2) -> Sweep:
    """:func:`run_sweep` over ``configs``, counting the runs it computes and timing it."""
    configs = list(configs)
    t0 = time.perf_counter()
    runs, computed = _run_sweep(configs, n_workers, None, True, None)
    return Sweep(configs, runs, computed, time.perf_counter() - t0)


def notebook_sweeps(
    occupants: Sequence[str],
    *,
    quick: bool,
    n_seeds: int | None = None,
    n_days: int | None = None,
    grid_size: int | None = None,
    arx_path: str | None = None,
    building: str = "fmu",
    protocols: Sequence[str] | None = None,
    pbo: PBOSettings | None = None,
    references: bool = True,
    n_workers: int = 2,
) -> dict[str, Sweep]:
    """The sweep of notebooks 03-06: one baseline and every tuner x ``occupants`` x seed
    (:func:`sweep_configs`) and, with ``references``, the reference policies
    (:func:`reference_configs`), one :func:`sweep` per protocol, each printed as it finishes.

    Parameters
    ----------
    occupants : the occupant types of the tuned runs.
    quick : the run's size (:func:`cpbo_lite.config.run_sizes`) gives what is None below.
    n_seeds, n_days, grid_size, arx_path : seeds per tuner and occupant, tuning days T,
        grid points per theta axis (unless ``pbo`` is given), notebook 01's ARX model file.
    building : "fmu" or ``"module:callable"`` of a stand-in (:class:`RunConfig`).
    protocols : the protocols, one sweep each; None: :data:`cpbo_lite.config.PROTOCOLS`.
    pbo : the tuner's settings; None: the defaults on a ``grid_size`` grid.
    references : whether the reference policies run too (the run size's
        ``reference_theta2_c``); they do not depend on the tuner's settings but Theta.
    n_workers : worker processes (:func:`run_sweep`).

    Returns
    -------
    The sweep of each protocol, in the order of ``protocols``.
    """
    size = config.run_sizes(quick)
    n_seeds = size.n_seeds if n_seeds is None else n_seeds
    n_days = size.n_days if n_days is None else n_days
    if pbo is None:
        pbo = PBOSettings(grid_size=size.grid_size if grid_size is None else grid_size)
    arx_path = size.arx_model if arx_path is None else arx_path
    protocols = tuple(config.PROTOCOLS if protocols is None else protocols)
    print(f"{'quick' if quick else 'full'} run: {n_seeds} seeds, {n_days} days from day "
          f"{size.tuning_start_day}, {pbo.grid_size}x{pbo.grid_size} grid, ARX model {arx_path}, "
          f"protocols {protocols}")  # fmt: skip
    out = {}
    for p in protocols:
        common = dict(n_days=n_days, arx_path=arx_path, building=building, protocol=p, pbo=pbo)
        cfgs = sweep_configs(seeds=range(n_seeds), occupants=occupants, **common)
        if references:
            cfgs += reference_configs(theta2_c=size.reference_theta2_c, **common)
        out[p] = s = sweep(cfgs, n_workers=n_workers)
        print(f"{p}: {len(unique_configs(s.configs))} runs: {s.computed} computed, the rest "
              f"loaded from the cache, in {s.wall_s:.1f} s")
    print("building:", record_label(s.configs[0].building_record()))
    return out


def days_table(results: Iterable[RunResult]) -> pd.DataFrame:
    """All runs' per-day rows stacked (tidy: one row per run and day)."""
    frames = [r.days for r in results]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def mapping_table(results: Iterable[RunResult]) -> pd.DataFrame:
    """All tuned runs' theta*(z) rows stacked, with ``method``, ``occupant``, ``seed``."""
    frames = []
    for r in results:
        if r.config.is_baseline or r.mapping.empty:
            continue
        m = r.mapping.copy()
        m["method"], m["occupant"], m["seed"] = r.config.method, r.config.occupant, r.config.seed
        frames.append(m)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
