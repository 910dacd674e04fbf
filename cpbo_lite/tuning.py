"""The daily tuning loop of the paper (Secs. 2, 4.2, 5), cached runs and parallel sweeps.

One *run* is a method (``"baseline"``, ``"pbo"`` or ``"cpbo"``), an occupant type, a seed and
a protocol, simulated on the building FMU for ``n_days`` calendar days from ``start_day`` after
a warm-up under the FMU's own (baseline) controller from ``warmup_start_day``. The protocol
(:data:`cpbo_lite.config.PROTOCOLS`) says when the occupant is present: on weekdays 07-19 h
(``"occupied"``, the default: BOPTEST's comfort bounds) or 07-19 h every day (``"everyday"``).
Each calendar day t:

1. the context z_t = the day's mean outdoor temperature [C] from the forecast of its 96 steps;
2. on an occupied day (:func:`cpbo_lite.inputs.occupied_day`) the tuner proposes
   theta_t = (theta1 [EUR/kWh], theta2 [C]) at z_t (Algorithm 1; the first occupied day uses
   the tuner's first theta). An unoccupied day gets no proposal and records theta as NaN:
   its MPC has no theta-dependent bound that day (15 C throughout) and keeps the last
   proposed theta, which only shapes its look-ahead into the next occupied morning;
3. the economic MPC runs 96 receding-horizon steps of 900 s on the FMU (the closed-loop
   engine, :func:`cpbo_lite.engine.run_steps`), the building running every day;
4. the day's cost c_t (every day) and discomfort d_t (over the occupied hours; NaN on an
   unoccupied day) are computed from the realised trajectory; on an occupied day the
   occupant's J_t = -c_t or -d_t is compared with J of the previous occupied day (Monday
   with Friday) and the answer q_t = 1[J_t >= J_prev] is given to the tuner.

The baseline run uses the FMU's controller throughout (no MPC, no tuner); it records both the
cost and the discomfort, so one baseline trajectory serves both occupants.

Every run is a pure function of its :class:`RunConfig` plus the FMU and ARX model files and the
package's code, and is stored by :mod:`cpbo_lite.runstore` under a key that hashes all of them
(:meth:`RunConfig.key_payload`). :func:`run` loads a finished run or simulates and stores it;
:func:`run_sweep` skips finished runs and computes the rest in worker processes, so an
interrupted sweep resumes where it stopped (a run is written atomically when it finishes).
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from . import config, engine, runstore
from .arx import load_model
from .building import BuildingLike, open_building
from .inputs import occupied_day, occupied_mask
from .mpc import MPCController, MPCSettings
from .occupants import OCCUPANT_KINDS, Occupant, PMVSettings, discomfort
from .pbo import PBOSettings, PreferenceTuner
from .runstore import RunResult

METHODS: tuple[str, ...] = ("baseline", "pbo", "cpbo")
TUNED_METHODS: tuple[str, ...] = ("pbo", "cpbo")


# --------------------------------------------------------------------------------------
# configuration and its key
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything that defines one tuning run (and therefore its key in the run store).

    Attributes
    ----------
    method : "baseline" (the FMU's own controller), "pbo" (static) or "cpbo" (contextual).
    occupant : "energy" or "comfort"; ignored by the baseline (both are recorded).
    seed : seed of the tuner's random choices (and of noisy answers); ignored by the baseline.
    start_day : first tuning day of the year (config: 42).
    n_days : number of tuning days T (config: 60).
    warmup_start_day : start of the warm-up under the baseline controller (config: 28).
    protocol : when the occupant is present, "occupied" (weekdays 07-19 h; default) or
        "everyday" (:data:`cpbo_lite.config.PROTOCOLS`): the days the occupant answers and
        the tuner proposes for, the hours the comfort occupant scores and the MPC applies
        theta in. Handed to the MPC (:meth:`mpc_settings`), so ``mpc.protocol`` must be left
        at the default or equal this.
    pbo : settings of the preferential BO tuner; its ``theta_bounds`` are the run's Theta and
        its ``context_bounds`` the range the day's context is clipped to.
    mpc : settings of the economic MPC (None = defaults); the run gives the MPC the tuner's
        Theta (:meth:`mpc_settings`), so its own ``theta_bounds`` must be left at the paper's
        or equal the tuner's.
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
    """

    method: str
    occupant: str = "energy"
    seed: int = 0
    start_day: int = config.TUNING_START_DAY
    n_days: int = config.TUNING_DAYS
    warmup_start_day: int = config.WARMUP_START_DAY
    protocol: str = config.DEFAULT_PROTOCOL
    pbo: PBOSettings = field(default_factory=PBOSettings)
    mpc: MPCSettings | None = None
    pmv: PMVSettings = field(default_factory=PMVSettings)
    noise_scale: float = 0.0
    mapping_points: int = 41
    fmu_path: str | None = None
    arx_path: str = config.FULL.arx_model
    building: str = "fmu"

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
        if self.mpc is not None and self.mpc.protocol not in (
            config.DEFAULT_PROTOCOL, self.protocol
        ):
            raise ValueError(
                f"mpc.protocol {self.mpc.protocol!r} differs from the run's protocol "
                f"{self.protocol!r}: a run's protocol is set once, in RunConfig.protocol, and "
                "handed to the MPC"
            )
        if self.mpc is not None and self.mpc.theta_bounds not in (
            config.THETA_BOUNDS, self.pbo.theta_bounds
        ):
            raise ValueError(
                f"mpc.theta_bounds {self.mpc.theta_bounds} differ from the tuner's "
                f"pbo.theta_bounds {self.pbo.theta_bounds}: a run's Theta is set once, in "
                "pbo.theta_bounds, and handed to the MPC"
            )

    @property
    def is_baseline(self) -> bool:
        """Whether this is the FMU's own controller (no MPC, no tuner)."""
        return self.method == "baseline"

    def resolved(self, name: str) -> Path:
        """Absolute path of ``fmu_path`` or ``arx_path``."""
        if name not in ("fmu_path", "arx_path"):
            raise ValueError(f"name must be 'fmu_path' or 'arx_path', got {name!r}")
        value = getattr(self, name)
        return config.fmu_path() if value is None else config.resolve(value)

    def mpc_settings(self) -> MPCSettings:
        """The economic MPC's settings of this run: ``mpc`` (or the defaults) with the tuner's
        Theta, so that the MPC accepts every theta the tuner proposes, and the run's
        protocol."""
        return dataclasses.replace(self.mpc or MPCSettings(), theta_bounds=self.pbo.theta_bounds,
                                   protocol=self.protocol)  # fmt: skip

    def label(self) -> str:
        """Short human-readable name, e.g. ``cpbo-comfort-s3`` or ``baseline`` (with
        ``-everyday`` appended under a protocol other than the default)."""
        name = "baseline" if self.is_baseline else f"{self.method}-{self.occupant}-s{self.seed}"
        return name if self.protocol == config.DEFAULT_PROTOCOL else f"{name}-{self.protocol}"

    def key_payload(self) -> dict[str, Any]:
        """What the run's key hashes (:func:`cpbo_lite.runstore.run_key`): the relevant
        settings, the input files' sha256 and the sha256 of the code a run executes.

        The baseline's payload leaves out the settings it does not use (occupant, seed,
        tuner, MPC, ARX model), so all occupants and seeds share one baseline run; the
        protocol is in every payload (it decides which hours the baseline is scored on). The code
        is that of every package module the tuning loop imports
        (:func:`cpbo_lite.runstore.run_modules`), so a code fix invalidates the runs.
        """
        payload: dict[str, Any] = {
            "cache_version": runstore.CACHE_VERSION,
            "method": self.method,
            "start_day": self.start_day,
            "n_days": self.n_days,
            "warmup_start_day": self.warmup_start_day,
            "protocol": self.protocol,
            "pmv": runstore.canonical(self.pmv),
            "building": self.building,
            "code_sha256": runstore.code_sha256(),
        }
        if self.building == "fmu":
            payload["fmu_sha256"] = runstore.file_sha256(self.resolved("fmu_path"))
        if not self.is_baseline:
            payload.update(
                occupant=self.occupant,
                seed=int(self.seed),
                pbo=runstore.canonical(self.pbo),
                mpc=runstore.canonical(self.mpc),
                noise_scale=self.noise_scale,
                mapping_points=self.mapping_points,
                arx_sha256=runstore.file_sha256(self.resolved("arx_path")),
            )
        return payload


class InputsChangedError(RuntimeError):
    """An input file (FMU, ARX model) changed while a run was being simulated."""


# --------------------------------------------------------------------------------------
# the closed loop
# --------------------------------------------------------------------------------------
def day_metrics(
    steps: pd.DataFrame,
    pmv: PMVSettings | None = None,
    *,
    t_env_c: float | None = None,
    protocol: str = config.DEFAULT_PROTOCOL,
) -> dict[str, float]:
    """Cost and discomfort of one day from its 96 rows of a step table (:mod:`.engine`).

    The cost is the integral of the steps' mean power ``q_mean_w`` times the price during
    each step (:func:`cpbo_lite.engine.total_cost_eur`). The discomfort is taken over the
    zone temperatures ``y_next_c`` [C], sampled at the ends of the steps t_{k+1}, in the
    occupied hours of ``protocol`` (:func:`cpbo_lite.inputs.occupied_mask` at those sample
    times); a day without occupied hours has no discomfort (NaN) and ``occupied`` False. ``t_env_c`` is the day's mean outdoor
    temperature T_env [C]; the loop passes the context z_t, which the paper defines as that
    same quantity (Sec. 4.2), so that the occupant's T_env and the tuner's z_t are one
    number. Without it, the mean of the measured ``t_out_next_c`` samples is used.
    """
    t_sample = steps["time_s"].to_numpy(float) + config.STEP_S
    t_out = (
        steps["t_out_next_c"].to_numpy(float) if t_env_c is None else np.array([float(t_env_c)])
    )
    occ = occupied_mask(t_sample, protocol)
    out = {"cost_eur": engine.total_cost_eur(steps), "occupied": bool(occ.any())}
    if occ.any():
        d = discomfort(steps["y_next_c"].to_numpy(float), t_out, occ, pmv)
        parts = (d.total, d.ppd_mean_pct, d.adaptive, d.t_ave_c, d.t_env_c)
    else:
        parts = (math.nan,) * 4 + (float(np.mean(t_out)),)
    out.update(zip(("discomfort", "ppd_mean_pct", "adaptive", "t_ave_c", "t_env_c"), parts,
                   strict=True))  # fmt: skip
    out["energy_kwh"] = engine.total_energy_kwh(steps)
    return out


def make_building(cfg: RunConfig) -> BuildingLike:
    """The building a run simulates: the FMU wrapper, or a stand-in named by ``cfg.building``.

    ``cfg.building == "fmu"`` opens :class:`cpbo_lite.building.Building` on ``cfg.fmu_path``;
    otherwise ``cfg.building`` is ``"module:callable"`` returning an object with the same
    interface (tests use a small linear stand-in); see
    :func:`cpbo_lite.building.open_building`.
    """
    fmu = cfg.resolved("fmu_path") if cfg.building == "fmu" else None
    return open_building(cfg.building, fmu)


def make_tuner(cfg: RunConfig) -> PreferenceTuner:
    """The preference tuner of a tuned run: contextual for "cpbo", static for "pbo"."""
    return PreferenceTuner(cfg.pbo, contextual=cfg.method == "cpbo", seed=int(cfg.seed))


#: The columns of the engine's step table that a run stores (plus ``day``).
STORED_STEP_COLUMNS: tuple[str, ...] = (
    "time_s", "y_next_c", "t_out_next_c", "valve", "reaQHea_y", "q_mean_w", "price",
    "lower_c", "solve_ms", "success",
)  # fmt: skip


def _warm_up(building: BuildingLike, cfg: RunConfig, n_hist: int) -> tuple[np.ndarray, np.ndarray]:
    """Baseline control from ``warmup_start_day`` to ``start_day``; returns the last zone
    temperatures [C] (``n_hist + 1`` of them, the last = now) and the ARX input rows (valve,
    outdoor temperature [C], GHI [W/m2]) of the last ``n_hist`` steps."""
    t_start = cfg.warmup_start_day * config.DAY_S
    building.reset(t_start)
    n_steps = (cfg.start_day - cfg.warmup_start_day) * config.STEPS_PER_DAY
    warm = engine.run_steps(building, t_start, n_steps)
    ok = n_steps >= n_hist + 1
    if ok:
        ys, us = engine.arx_history(warm, n_hist)
        ok = bool(np.all(np.isfinite(ys)))
    if not ok:
        raise ValueError(
            f"the warm-up ({n_steps} steps) must cover the ARX history of {n_hist + 1} steps; "
            "start the warm-up earlier (warmup_start_day)"
        )
    return ys, us


def _stored_steps(table: pd.DataFrame, tuned: bool) -> pd.DataFrame:
    """The rows of a day's step table that a run stores (:data:`STORED_STEP_COLUMNS`, in the
    engine's convention: ``time_s`` the start of the step, temperatures in degC). The
    baseline has no MPC, so its ``lower_c`` and ``solve_ms`` are NaN and every step counts
    as a success."""
    out = table.reindex(columns=list(STORED_STEP_COLUMNS))
    if not tuned:
        out["success"] = True
    return out.astype({"success": bool})


def simulate(cfg: RunConfig) -> RunResult:
    """Simulate one run (no cache); see the module docstring for the daily loop.

    The steps are :func:`cpbo_lite.engine.run_steps`, one call per day, under
    :func:`cpbo_lite.engine.mpc_policy` (tuned runs) or the FMU's own control.
    """
    t_wall = time.perf_counter()
    building = make_building(cfg)
    occupant = Occupant(kind=cfg.occupant, noise_scale=cfg.noise_scale, seed=cfg.seed,
                        pmv=cfg.pmv)
    tuned = not cfg.is_baseline
    ctrl = tuner = policy = None
    if tuned:
        model = load_model(cfg.resolved("arx_path"))
        tuner = make_tuner(cfg)
        ys, us = _warm_up(building, cfg, model.n)
        settings = cfg.mpc_settings()
        # the first day's theta replaces this centre of Theta before the first solve
        centre = tuple(float(np.mean(b)) for b in settings.theta_bounds)
        ctrl = MPCController(model, centre, settings)
        ctrl.initialise(ys, us)
        policy = engine.mpc_policy(ctrl)
    else:
        ys, _ = _warm_up(building, cfg, 1)
    y_now = float(ys[-1])
    reader = engine.ForecastReader(building)
    meter = engine.EnergyMeter(building)

    day_rows: list[dict[str, Any]] = []
    step_rows: list[pd.DataFrame] = []
    j_prev = math.nan  # J of the previous occupied day
    for d in range(cfg.n_days):
        day = cfg.start_day + d
        t_day = day * config.DAY_S
        fc_day = reader(config.STEPS_PER_DAY, t_day)
        z = float(fc_day["TDryBul"].to_numpy(float).mean() - config.T0_K)
        occupied = occupied_day(day, cfg.protocol)
        theta = (math.nan, math.nan)
        propose_s = 0.0
        if tuned and occupied:
            z_in = float(np.clip(z, *cfg.pbo.context_bounds))
            t0 = time.perf_counter()
            theta = tuple(float(v) for v in tuner.propose(z_in))
            propose_s = time.perf_counter() - t0
            ctrl.set_theta(theta)  # checked against the MPC's Theta, which is the tuner's
        n_rec0 = len(ctrl.records) if tuned else 0
        table = engine.run_steps(
            building,
            t_day,
            config.STEPS_PER_DAY,
            policy,
            y_now_c=y_now,
            controller="mpc" if tuned else "baseline",
            meter=meter,
        )
        y_now = engine.last_y_c(table)
        metrics = day_metrics(table, cfg.pmv, t_env_c=z, protocol=cfg.protocol)
        if metrics["occupied"] != occupied:  # one rule, occupied_mask, decides both
            raise RuntimeError(f"day {day}: occupied_day and the day's occupied hours disagree")
        steps = _stored_steps(table, tuned)
        j = q = math.nan
        if occupied:
            j = occupant.utility(cost_eur=metrics["cost_eur"],
                                 discomfort_total=metrics["discomfort"])  # fmt: skip
            if tuned and math.isfinite(j_prev):
                q = occupant.feedback(j, j_prev, day=day)
                tuner.observe(q)
            j_prev = j
        recs = ctrl.records[n_rec0:] if tuned else []
        solve_ms = np.array([1e3 * r.solve_time_s for r in recs]) if recs else np.array([np.nan])
        slack = np.array([r.max_slack for r in recs if r.success]) if recs else np.array([])
        day_rows.append(
            {
                "day": day,
                "z_c": z,
                "theta1": theta[0],
                "theta2": theta[1],
                **metrics,
                "J": j if tuned else math.nan,
                "q": q,
                "mpc_solves": len(recs),
                "mpc_fallbacks": int(sum(not r.success for r in recs)),
                "mpc_solve_ms_median": float(np.median(solve_ms)),
                "mpc_solve_ms_p95": float(np.percentile(solve_ms, 95)),
                "mpc_solve_ms_max": float(np.max(solve_ms)),
                "mpc_max_slack_k": float(slack.max()) if slack.size else math.nan,
                "propose_s": propose_s,
            }
        )
        steps["day"] = day
        step_rows.append(steps)

    days = pd.DataFrame(day_rows)
    days.insert(0, "protocol", cfg.protocol)
    days.insert(0, "seed", -1 if cfg.is_baseline else int(cfg.seed))
    days.insert(0, "occupant", "both" if cfg.is_baseline else cfg.occupant)
    days.insert(0, "method", cfg.method)
    mapping = pd.DataFrame(columns=["z", "theta1", "theta2"])
    if tuned:
        zs = np.linspace(*cfg.pbo.context_bounds, cfg.mapping_points)
        best = [tuner.best(float(zz)) for zz in zs]
        mapping = pd.DataFrame(
            {"z": zs, "theta1": [b[0] for b in best], "theta2": [b[1] for b in best]}
        )
    meta = {
        "wall_s": time.perf_counter() - t_wall,
        "label": cfg.label(),
        "numpy": np.__version__,
        "pandas": pd.__version__,
    }
    return RunResult(
        config=cfg,
        key=runstore.run_key(cfg),
        days=days,
        mapping=mapping,
        steps=pd.concat(step_rows, ignore_index=True),
        meta=meta,
    )


# --------------------------------------------------------------------------------------
# cached runs and sweeps
# --------------------------------------------------------------------------------------
def run(cfg: RunConfig, *, cache_dir: str | Path | None = None, force: bool = False) -> RunResult:
    """The result of ``cfg``: loaded from the run store, or simulated and stored."""
    if not force:
        hit = runstore.load_run(cfg, cache_dir)
        if hit is not None:
            return hit
    key = runstore.run_key(cfg)
    res = simulate(cfg)
    if runstore.run_key(cfg) != key:  # e.g. the FMU was rebuilt while this run simulated
        raise InputsChangedError(
            f"run {cfg.label()}: the FMU or the ARX model file changed during the simulation; "
            "its result was not cached (rerun once the inputs are stable)"
        )
    runstore.write_run(res, cache_dir)
    return res


def _worker(cfg: RunConfig, cache_dir: str) -> tuple[str, float]:
    """Process-pool entry point: simulate and cache one run; returns (label, seconds)."""
    t0 = time.perf_counter()
    run(cfg, cache_dir=cache_dir)
    return cfg.label(), time.perf_counter() - t0


def unique_configs(configs: Iterable[RunConfig]) -> list[RunConfig]:
    """Drop configurations with the same key (e.g. one baseline per occupant), keep order."""
    seen: set[str] = set()
    out = []
    for c in configs:
        k = runstore.run_key(c)
        if k not in seen:
            seen.add(k)
            out.append(c)
    return out


def pending(configs: Iterable[RunConfig], cache_dir: str | Path | None = None) -> list[RunConfig]:
    """The distinct configurations of ``configs`` that are not in the cache yet."""
    return [c for c in unique_configs(configs) if not runstore.is_cached(c, cache_dir)]


def run_sweep(
    configs: Iterable[RunConfig],
    *,
    n_workers: int = 2,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> list[RunResult]:
    """Run many configurations, in parallel worker processes, caching each.

    Finished runs are loaded from the cache; the others are simulated by ``n_workers``
    spawned processes (each run is written to the cache as soon as it finishes, so an
    interrupted sweep resumes). Returns the results in the order of ``configs``.

    Parameters
    ----------
    configs : the runs.
    n_workers : worker processes (>= 1); 1 runs in this process.
    cache_dir : results folder (default ``data/results``).
    progress : show a tqdm progress bar.
    """
    if not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    configs = list(configs)
    cache = runstore.results_dir(cache_dir)
    todo = pending(configs, cache)
    if todo:
        bar = tqdm(total=len(todo), desc="tuning runs", disable=not progress)
        if n_workers == 1 or len(todo) == 1:
            for c in todo:
                _worker(c, str(cache))
                bar.set_postfix_str(c.label())
                bar.update()
        else:
            # one BLAS thread per worker: the matrices are small and the cores are shared
            saved = {k: os.environ.get(k) for k in _THREAD_VARS}
            os.environ.update({k: "1" for k in _THREAD_VARS})
            try:
                ctx = multiprocessing.get_context("spawn")
                with ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
                    futures = {pool.submit(_worker, c, str(cache)): c for c in todo}
                    for fut in as_completed(futures):
                        label, _ = fut.result()
                        bar.set_postfix_str(label)
                        bar.update()
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        bar.close()
    out = []
    for c in configs:
        res = runstore.load_run(c, cache)
        if res is None:
            raise InputsChangedError(
                f"run {c.label()} is not in the cache {cache} under its current key: the FMU "
                "or the ARX model file changed during the sweep; run the sweep again"
            )
        out.append(res)
    return out


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def sweep_configs(
    *,
    seeds: Sequence[int],
    methods: Sequence[str] = TUNED_METHODS,
    occupants: Sequence[str] = OCCUPANT_KINDS,
    include_baseline: bool = True,
    **common: Any,
) -> list[RunConfig]:
    """The paper's sweep: one baseline plus every tuned method x occupant x seed.

    ``common`` goes to every :class:`RunConfig` (e.g. ``n_days``, ``pbo``, ``arx_path``).
    """
    cfgs = [RunConfig(method="baseline", **common)] if include_baseline else []
    for occ in occupants:
        for m in methods:
            if m == "baseline":
                continue
            for s in seeds:
                cfgs.append(RunConfig(method=m, occupant=occ, seed=int(s), **common))
    return cfgs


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
