"""The daily tuning loop of the paper (Secs. 2, 4.2, 5), cached runs and parallel sweeps.

One *run* is a method (``"baseline"``, ``"pbo"`` or ``"cpbo"``), an occupant type and a seed,
simulated on the building FMU for ``n_days`` days from ``start_day`` after a warm-up under the
FMU's own (baseline) controller from ``warmup_start_day``. Each day t:

1. the context z_t = the day's mean outdoor temperature [C] from the forecast of its 96 steps;
2. the tuner proposes theta_t = (theta1 [EUR/kWh], theta2 [C]) at z_t (Algorithm 1; the first
   day uses the tuner's first theta);
3. the economic MPC runs 96 receding-horizon steps of 900 s on the FMU with theta_t;
4. the day's cost c_t and discomfort d_t are computed from the realised trajectory, the
   occupant's J_t = -c_t or -d_t, and (from the second day on) the answer
   q_t = 1[J_t >= J_{t-1}] is given to the tuner.

The baseline run uses the FMU's controller throughout (no MPC, no tuner); it records both the
cost and the discomfort, so one baseline trajectory serves both occupants.

Every run is a pure function of its :class:`RunConfig` plus the FMU and ARX model files, and
is cached in ``data/results/`` under a key that hashes all of them (the files by sha256). A
rerun loads the finished run; a sweep skips finished runs and only computes the rest, so an
interrupted sweep resumes where it stopped (a run is written atomically when it finishes).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import config, experiments
from .inputs import sha256_of
from .occupants import OCCUPANT_KINDS, Occupant, PMVSettings, discomfort, energy_cost_eur
from .plotting import repo_root

#: Bump when the loop's logic or the stored columns change: old cache entries then miss.
CACHE_VERSION: int = 1
METHODS: tuple[str, ...] = ("baseline", "pbo", "cpbo")
TUNED_METHODS: tuple[str, ...] = ("pbo", "cpbo")


# --------------------------------------------------------------------------------------
# configuration and its key
# --------------------------------------------------------------------------------------
def _default_pbo_settings() -> Any:
    from .pbo import PBOSettings

    return PBOSettings()


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything that defines one tuning run (and therefore its cache key).

    Attributes
    ----------
    method : "baseline" (the FMU's own controller), "pbo" (static) or "cpbo" (contextual).
    occupant : "energy" or "comfort"; ignored by the baseline (both are recorded).
    seed : seed of the tuner's random choices (and of noisy answers); ignored by the baseline.
    start_day : first tuning day of the year (config: 42).
    n_days : number of tuning days T (config: 60).
    warmup_start_day : start of the warm-up under the baseline controller (config: 28).
    pbo : settings of the preferential BO tuner (``cpbo_lite.pbo.PBOSettings``).
    mpc : settings of the economic MPC (``cpbo_lite.mpc.MPCSettings``; None = defaults).
    pmv : PMV inputs of the comfort occupant (recorded for every run).
    noise_scale : Bradley-Terry noise scale of the answers (0 = the paper's noiseless occupant).
    mapping_points : number of contexts over ``config.CONTEXT_BOUNDS_C`` at which the learned
        model's theta*(z) is stored at the end of a tuned run (Fig. 6).
    fmu_path, arx_path : the building FMU and the ARX model file (relative to the repository
        root unless absolute); only their contents (sha256) enter the key.
    building : "fmu" (the FMU at ``fmu_path``) or ``"module:callable"`` making a stand-in with
        the same interface (for tests; then ``fmu_path`` is not read).
    """

    method: str
    occupant: str = "energy"
    seed: int = 0
    start_day: int = config.TUNING_START_DAY
    n_days: int = config.TUNING_DAYS
    warmup_start_day: int = config.WARMUP_START_DAY
    pbo: Any = field(default_factory=_default_pbo_settings)
    mpc: Any = None
    pmv: PMVSettings = field(default_factory=PMVSettings)
    noise_scale: float = 0.0
    mapping_points: int = 41
    fmu_path: str = config.Paths().fmu
    arx_path: str = config.Paths().arx_model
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

    # the parts of the configuration the baseline does not depend on
    @property
    def is_baseline(self) -> bool:
        """Whether this is the FMU's own controller (no MPC, no tuner)."""
        return self.method == "baseline"

    def resolved(self, name: str) -> Path:
        """Absolute path of ``fmu_path`` or ``arx_path``."""
        p = Path(getattr(self, name))
        return p if p.is_absolute() else repo_root() / p

    def label(self) -> str:
        """Short human-readable name, e.g. ``cpbo-comfort-s3`` or ``baseline``."""
        return "baseline" if self.is_baseline else f"{self.method}-{self.occupant}-s{self.seed}"


def _jsonable(value: Any) -> Any:
    """A canonical JSON-able form of (nested) dataclasses, tuples and numpy values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "__type__": type(value).__name__,
            **{f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)},
        }
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"cannot put {type(value).__name__} into a run key")


_HASH_CACHE: dict[tuple[str, float, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """sha256 of a file (memoised on path, mtime and size)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p} does not exist")
    st = p.stat()
    memo = (str(p.resolve()), st.st_mtime, st.st_size)
    if memo not in _HASH_CACHE:
        _HASH_CACHE[memo] = sha256_of(p)
    return _HASH_CACHE[memo]


#: Package modules whose code a run's result depends on (their source enters the key, so a
#: fixed bug in any of them invalidates the cached runs that used the old code).
BASELINE_MODULES: tuple[str, ...] = (
    "tuning",
    "experiments",
    "occupants",
    "inputs",
    "building",
    "config",
)
TUNED_MODULES: tuple[str, ...] = (*BASELINE_MODULES, "mpc", "arx", "pbo", "kernels")


def code_sha256(modules: Sequence[str]) -> str:
    """sha256 over the source files of ``cpbo_lite.<module>`` for each module (in order)."""
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    for m in modules:
        h.update(m.encode())
        h.update(file_sha256(pkg / f"{m}.py").encode())
    return h.hexdigest()


def key_payload(cfg: RunConfig) -> dict[str, Any]:
    """What a run's key hashes: the relevant settings and the input files' sha256.

    The baseline's payload leaves out what it does not use (occupant, seed, tuner, MPC, ARX
    model), so all occupants and seeds share one baseline run. The source code of the
    modules a run uses is hashed too (:data:`TUNED_MODULES`), so a code fix invalidates it.
    """
    payload: dict[str, Any] = {
        "cache_version": CACHE_VERSION,
        "method": cfg.method,
        "start_day": cfg.start_day,
        "n_days": cfg.n_days,
        "warmup_start_day": cfg.warmup_start_day,
        "pmv": _jsonable(cfg.pmv),
        "building": cfg.building,
        "code_sha256": code_sha256(BASELINE_MODULES if cfg.is_baseline else TUNED_MODULES),
    }
    if cfg.building == "fmu":
        payload["fmu_sha256"] = file_sha256(cfg.resolved("fmu_path"))
    if not cfg.is_baseline:
        payload.update(
            occupant=cfg.occupant,
            seed=int(cfg.seed),
            pbo=_jsonable(cfg.pbo),
            mpc=_jsonable(cfg.mpc),
            noise_scale=cfg.noise_scale,
            mapping_points=cfg.mapping_points,
            arx_sha256=file_sha256(cfg.resolved("arx_path")),
        )
    return payload


def run_key(cfg: RunConfig) -> str:
    """Hex key of a run: sha256 of its canonical JSON payload (:func:`key_payload`)."""
    blob = json.dumps(key_payload(cfg), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def results_dir(cache_dir: str | Path | None = None) -> Path:
    """The results cache: ``cache_dir``, else ``$CPBO_RESULTS_DIR``, else ``data/results``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("CPBO_RESULTS_DIR")
    return Path(env) if env else repo_root() / config.Paths().results


def run_path(cfg: RunConfig, cache_dir: str | Path | None = None) -> Path:
    """Folder of a run in the cache: ``<label>-<key[:16]>``."""
    return results_dir(cache_dir) / f"{cfg.label()}-{run_key(cfg)[:16]}"


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run.

    Attributes
    ----------
    config : its configuration.
    key : its cache key.
    days : one row per day (``day``, ``z_c``, ``theta1``, ``theta2``, ``cost_eur``,
        ``discomfort``, ``ppd_mean_pct``, ``adaptive``, ``t_ave_c``, ``t_env_c``, ``J``,
        ``q``, MPC solve statistics, ...), plus ``method``, ``occupant``, ``seed``.
    mapping : theta*(z) of the final learned model on a context grid (tuned runs; empty for
        the baseline): ``z``, ``theta1``, ``theta2``.
    steps : per 900 s step: ``time``, zone temperature, valve, heating power, price, lower
        bound, solve time (a compact trajectory for diagnostics).
    meta : wall time, versions, hashes.
    """

    config: RunConfig
    key: str
    days: pd.DataFrame
    mapping: pd.DataFrame
    steps: pd.DataFrame
    meta: dict[str, Any]


def _write_run(path: Path, res: RunResult) -> None:
    """Write a run atomically: to a temporary folder, then rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        res.days.to_csv(tmp / "days.csv", index=False)
        res.mapping.to_csv(tmp / "mapping.csv", index=False)
        res.steps.to_csv(tmp / "steps.csv.gz", index=False, float_format="%.6g")
        sidecar = {"key": res.key, "config": _jsonable(res.config), "payload": key_payload(
            res.config), "meta": _jsonable(res.meta)}
        (tmp / "config.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
        if path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def is_cached(cfg: RunConfig, cache_dir: str | Path | None = None) -> bool:
    """Whether the finished run of ``cfg`` is in the cache (its sidecar names its key)."""
    side = run_path(cfg, cache_dir) / "config.json"
    return side.is_file() and json.loads(side.read_text()).get("key") == run_key(cfg)


def load_run(cfg: RunConfig, cache_dir: str | Path | None = None) -> RunResult | None:
    """The cached result of ``cfg``, or None when it has not been computed."""
    path = run_path(cfg, cache_dir)
    side = path / "config.json"
    if not side.is_file():
        return None
    sidecar = json.loads(side.read_text())
    key = run_key(cfg)
    if sidecar.get("key") != key:  # a truncated-key collision: treat as missing
        return None
    mapping_file = path / "mapping.csv"
    try:
        mapping = pd.read_csv(mapping_file)
    except pd.errors.EmptyDataError:
        mapping = pd.DataFrame(columns=["z", "theta1", "theta2"])
    return RunResult(
        config=cfg,
        key=key,
        days=pd.read_csv(path / "days.csv"),
        mapping=mapping,
        steps=pd.read_csv(path / "steps.csv.gz"),
        meta=sidecar.get("meta", {}),
    )


# --------------------------------------------------------------------------------------
# the closed loop
# --------------------------------------------------------------------------------------
def check_theta(theta: Sequence[float]) -> tuple[float, float]:
    """theta inside Theta, else a ValueError naming the bounds."""
    from . import mpc

    return mpc.check_theta(theta)


def day_metrics(
    steps: pd.DataFrame, pmv: PMVSettings | None = None, *, t_env_c: float | None = None
) -> dict[str, float]:
    """Cost and discomfort of one day from its 96 step rows.

    ``t_env_c`` is the day's mean outdoor temperature T_env [C]; the loop passes the context
    z_t, which the paper defines as that same quantity (Sec. 4.2), so that the occupant's
    T_env and the tuner's z_t are one number. Without it, the mean of the measured
    ``weaSta_reaWeaTDryBul_y`` samples is used.

    ``steps`` has ``time`` (end of each step [s]), ``q_mean_w`` (the step's mean
    district-heating power [W], from the FMU's energy meter ``reaEHea_y`` where it has one,
    else the end-of-step ``reaQHea_y``), ``price`` [EUR/kWh]
    (during the step), ``reaTZon_y`` [K] and ``weaSta_reaWeaTDryBul_y`` [K] at the end of each
    step. The daytime mask uses the sample times (end of step).
    """
    from .inputs import daytime_mask

    t = steps["time"].to_numpy(float)
    q = steps["q_mean_w"].to_numpy(float)
    cost = energy_cost_eur(q, steps["price"].to_numpy(float))
    t_out = (
        steps["weaSta_reaWeaTDryBul_y"].to_numpy(float) - config.T0_K
        if t_env_c is None
        else np.array([float(t_env_c)])
    )
    d = discomfort(
        steps["reaTZon_y"].to_numpy(float) - config.T0_K,
        t_out,
        daytime_mask(t),
        pmv,
    )
    return {
        "cost_eur": cost,
        "discomfort": d.total,
        "ppd_mean_pct": d.ppd_mean_pct,
        "adaptive": d.adaptive,
        "t_ave_c": d.t_ave_c,
        "t_env_c": d.t_env_c,
        "energy_kwh": float(q.sum() * config.STEP_S / 3.6e6),
    }


def make_building(cfg: RunConfig) -> Any:
    """The building a run simulates: the FMU wrapper, or a stand-in named by ``cfg.building``.

    ``cfg.building == "fmu"`` opens :class:`cpbo_lite.building.Building` on ``cfg.fmu_path``;
    otherwise ``cfg.building`` is ``"module:callable"`` returning an object with the same
    interface (tests use a small linear stand-in); see
    :func:`cpbo_lite.experiments.open_building`.
    """
    return experiments.open_building(cfg.building, str(cfg.resolved("fmu_path")))


def make_tuner(cfg: RunConfig) -> Any:
    """The preference tuner of a tuned run: contextual for "cpbo", static for "pbo"."""
    from .pbo import PreferenceTuner

    return PreferenceTuner(cfg.pbo, contextual=cfg.method == "cpbo", seed=int(cfg.seed))


#: Building outputs the step table of a run keeps besides experiments' columns.
_STEP_OUTPUTS: tuple[str, ...] = ("reaTZon_y", "weaSta_reaWeaTDryBul_y")


def _warm_up(building: Any, cfg: RunConfig, n_hist: int) -> tuple[np.ndarray, np.ndarray]:
    """Baseline control from ``warmup_start_day`` to ``start_day``; returns the last zone
    temperatures [C] (``n_hist + 1`` of them, the last = now) and the ARX input rows (valve,
    outdoor temperature [C], GHI [W/m2]) of the last ``n_hist`` steps."""
    t_start = cfg.warmup_start_day * config.DAY_S
    building.reset(t_start)
    n_steps = (cfg.start_day - cfg.warmup_start_day) * config.STEPS_PER_DAY
    warm = experiments.run_steps(building, t_start, n_steps)
    ok = n_steps >= n_hist + 1
    if ok:
        ys, us = experiments.arx_history(warm, n_hist)
        ok = bool(np.all(np.isfinite(ys)))
    if not ok:
        raise ValueError(
            f"the warm-up ({n_steps} steps) must cover the ARX history of {n_hist + 1} steps; "
            "start the warm-up earlier (warmup_start_day)"
        )
    return ys, us


def _day_steps(table: pd.DataFrame, tuned: bool) -> pd.DataFrame:
    """A run's stored rows of one day from its :func:`experiments.run_steps` table.

    ``time`` is the end of each step [s] (the sample time of the outputs); the baseline has
    no MPC, so its ``lower_c`` and ``solve_ms`` are NaN and every step counts as a success.
    """
    n = len(table)
    return pd.DataFrame(
        {
            "time": np.rint(table["time_s"].to_numpy(float) + config.STEP_S).astype(np.int64),
            "reaTZon_y": table["reaTZon_y"].to_numpy(float),
            "reaQHea_y": table["reaQHea_y"].to_numpy(float),
            "q_mean_w": table["q_mean_w"].to_numpy(float),
            "weaSta_reaWeaTDryBul_y": table["weaSta_reaWeaTDryBul_y"].to_numpy(float),
            # the price of the step as the MPC and notebook 02 see it: the forecast's first
            # row (from cpbo_lite.experiments' step loop)
            "price": table["price"].to_numpy(float),
            "valve": table["valve"].to_numpy(float),
            "lower_c": table["lower_c"].to_numpy(float) if tuned else np.full(n, math.nan),
            "solve_ms": table["solve_ms"].to_numpy(float) if tuned else np.full(n, math.nan),
            "success": table["success"].to_numpy(bool) if tuned else np.ones(n, bool),
        }
    )


def simulate(cfg: RunConfig) -> RunResult:
    """Simulate one run (no cache); see the module docstring for the daily loop.

    The steps are :func:`cpbo_lite.experiments.run_steps`, one call per day, under
    :func:`cpbo_lite.experiments.mpc_policy` (tuned runs) or the FMU's own control.
    """
    t_wall = time.perf_counter()
    building = make_building(cfg)
    occupant = Occupant(kind=cfg.occupant, noise_scale=cfg.noise_scale, seed=cfg.seed,
                        pmv=cfg.pmv)
    tuned = not cfg.is_baseline
    ctrl = tuner = policy = None
    if tuned:
        from .arx import load_model
        from .mpc import MPCController, MPCSettings

        model = load_model(cfg.resolved("arx_path"))
        tuner = make_tuner(cfg)
        ys, us = _warm_up(building, cfg, model.n)
        mid = tuple(float(np.mean(b)) for b in config.THETA_BOUNDS)
        ctrl = MPCController(model, mid, cfg.mpc or MPCSettings())
        ctrl.initialise(ys, us)
        policy = experiments.mpc_policy(ctrl)
    else:
        ys, _ = _warm_up(building, cfg, 1)
    y_now = float(ys[-1])
    reader = experiments.forecast_reader(building)
    meter = experiments.EnergyMeter(building)

    day_rows: list[dict[str, Any]] = []
    step_rows: list[pd.DataFrame] = []
    j_prev = math.nan
    for d in range(cfg.n_days):
        day = cfg.start_day + d
        t_day = day * config.DAY_S
        fc_day = reader(config.STEPS_PER_DAY, t_day)
        z = float(fc_day["TDryBul"].to_numpy(float).mean() - config.T0_K)
        theta = (math.nan, math.nan)
        propose_s = 0.0
        if tuned:
            z_in = float(np.clip(z, *config.CONTEXT_BOUNDS_C))
            t0 = time.perf_counter()
            theta = check_theta(tuner.propose(z_in))
            propose_s = time.perf_counter() - t0
            ctrl.set_theta(theta)
        n_rec0 = len(ctrl.records) if tuned else 0
        table = experiments.run_steps(
            building,
            t_day,
            config.STEPS_PER_DAY,
            policy,
            y_now_c=y_now,
            controller="mpc" if tuned else "baseline",
            outputs=_STEP_OUTPUTS,
            meter=meter,
        )
        y_now = experiments.last_y_c(table)
        steps = _day_steps(table, tuned)
        metrics = day_metrics(steps, cfg.pmv, t_env_c=z)
        j = occupant.utility(cost_eur=metrics["cost_eur"], discomfort_total=metrics["discomfort"])
        q = math.nan
        if tuned and d > 0:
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
    days.insert(0, "seed", -1 if cfg.is_baseline else int(cfg.seed))
    days.insert(0, "occupant", "both" if cfg.is_baseline else cfg.occupant)
    days.insert(0, "method", cfg.method)
    mapping = pd.DataFrame(columns=["z", "theta1", "theta2"])
    if tuned:
        zs = np.linspace(*config.CONTEXT_BOUNDS_C, cfg.mapping_points)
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
        key=run_key(cfg),
        days=days,
        mapping=mapping,
        steps=pd.concat(step_rows, ignore_index=True),
        meta=meta,
    )


# --------------------------------------------------------------------------------------
# cached runs and sweeps
# --------------------------------------------------------------------------------------
def run(cfg: RunConfig, *, cache_dir: str | Path | None = None, force: bool = False) -> RunResult:
    """The result of ``cfg``: loaded from the cache, or simulated and cached."""
    if not force:
        hit = load_run(cfg, cache_dir)
        if hit is not None:
            return hit
    key = run_key(cfg)
    res = simulate(cfg)
    if run_key(cfg) != key:  # e.g. the FMU was rebuilt while this run simulated
        raise InputsChangedError(
            f"run {cfg.label()}: the FMU or the ARX model file changed during the simulation; "
            "its result was not cached (rerun once the inputs are stable)"
        )
    _write_run(run_path(cfg, cache_dir), res)
    return res


class InputsChangedError(RuntimeError):
    """An input file (FMU, ARX model) changed while a run was being simulated."""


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
        k = run_key(c)
        if k not in seen:
            seen.add(k)
            out.append(c)
    return out


def pending(configs: Iterable[RunConfig], cache_dir: str | Path | None = None) -> list[RunConfig]:
    """The distinct configurations of ``configs`` that are not in the cache yet."""
    return [c for c in unique_configs(configs) if not is_cached(c, cache_dir)]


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
    progress : show a tqdm progress bar (on stderr, as text also in a notebook: the
        pipeline sends a notebook's stderr to its terminal and keeps it out of the notebook).
    """
    from tqdm import tqdm

    if not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    configs = list(configs)
    cache = results_dir(cache_dir)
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
        res = load_run(c, cache)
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
