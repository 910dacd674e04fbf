"""The clairvoyant tuner: on each occupied day, the best controller of the theta grid for the
occupant's utility, found by simulating that day from the building's actual state.

A reference the paper does not have: how much of what was achievable do the tuners capture?
On every occupied day t the clairvoyant saves the building's state at the day's start (the
FMU's serialised state, ``canGetAndSetFMUstate`` and ``canSerializeFMUstate``, and the MPC's
memory, :meth:`cpbo_lite.mpc.MPCController.memory`), simulates the day under every *distinct*
controller of the tuner's theta grid (``PBOSettings.grid_size`` points per axis), each from
that same state, and applies the one with the highest J_t of its occupant. Unoccupied days
keep the last theta, as the tuners do. The day's search is spread over workers by
:func:`cpbo_lite.dispatch.map_as_completed` (a task per candidate controller).

Distinct controllers: the MPC depends on theta only through its lower bounds
(:func:`cpbo_lite.schedule.lower_bound_c`) at the sample times its solves look at over the
day and its horizon. Two theta with the same bounds at all of those times are one controller
and give the same trajectory (:func:`distinct_controllers` groups the grid by them; e.g.
every theta1 below the cheapest daytime price, where theta2 never applies, and every theta
with theta2 = 20 C, are one controller). Each group is simulated once, from its first theta in
grid order.

The clairvoyant is greedy (the best day given today's state, not the best sequence of days),
so a tuner can in principle beat it over a period. The same search from a tuner's own state
each day (``replay=True``: the tuned run's thetas applied) gives the tuner's instantaneous
regret, J of the day's best controller minus J of the tuner's, both from the same search.

A clairvoyant run is stored like a tuning run (:mod:`cpbo_lite.runstore`), keyed by its
:class:`ClairvoyantConfig` (never by the wall clock): ``days`` (one row per day), ``mapping``
(the search: one row per occupied day and candidate controller) and ``steps``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from . import config, dispatch, engine, runstore, tuning
from .arx import ARXModel, load_model
from .building import building_record, open_building
from .mpc import PRICE_COLUMN, ControllerMemory, MPCSettings
from .occupants import OCCUPANT_KINDS, utility
from .pbo import PreferenceTuner
from .runstore import RunResult
from .schedule import day_sample_times_s, lower_bound_c, occupied_day, occupied_mask


class ClairvoyantUnavailable(RuntimeError):
    """The building cannot save and restore its state as bytes, which the search needs."""


@dataclass(frozen=True, kw_only=True)
class ClairvoyantConfig:
    """One clairvoyant run (a key of the run store).

    Attributes
    ----------
    run : a tuned :class:`cpbo_lite.tuning.RunConfig` giving the days, building, FMU, ARX
        model, MPC and PMV settings, the protocol and the grid (``run.pbo.grid_size`` and
        ``theta_bounds``); its tuner settings and seed are not used unless ``replay``.
    occupant : whose utility J the best controller maximises ("energy" or "comfort").
    replay : False: apply the day's best controller (the clairvoyant). True: apply the
        thetas of the stored tuned run ``run`` (computed when missing) and record the same
        search each day, for the tuner's instantaneous regret; ``occupant`` must be
        ``run.occupant``.
    """

    run: tuning.RunConfig
    occupant: str
    replay: bool = False

    def __post_init__(self) -> None:
        if self.occupant not in OCCUPANT_KINDS:
            raise ValueError(f"occupant must be one of {OCCUPANT_KINDS}, got {self.occupant!r}")
        if self.run.is_baseline:
            raise ValueError("ClairvoyantConfig.run must be a tuned run (method 'pbo' or 'cpbo')")
        if self.replay and self.run.occupant != self.occupant:
            raise ValueError(
                f"a replay scores the run's own occupant {self.run.occupant!r}, got "
                f"occupant={self.occupant!r}"
            )

    def label(self) -> str:
        """``clairvoyant-comfort`` or ``regret-cpbo-comfort-s0``."""
        return f"regret-{self.run.label()}" if self.replay else f"clairvoyant-{self.occupant}"

    def key_payload(self) -> dict[str, Any]:
        """The tuned run's payload without what the search does not use (the tuner's
        settings and seed, unless replayed), plus the grid, the occupant and the code of
        this module's imports."""
        p = simulation_payload(self.run)
        p.update(
            kind="replay" if self.replay else "clairvoyant",
            occupant=self.occupant,
            grid_size=self.run.pbo.grid_size,
        )
        if self.replay:
            p["replayed_run"] = runstore.run_key(self.run)
        return p


def simulation_payload(run: tuning.RunConfig) -> dict[str, Any]:
    """What a day simulated from a saved state depends on besides the state and theta: the
    tuned run's key payload without its tuner, seed, occupant and answers, with Theta and
    the code of this module's imports."""
    p = run.key_payload()
    for k in ("method", "seed", "noise_scale", "mapping_points", "pbo", "occupant"):
        p.pop(k)
    p["theta_bounds"] = runstore.canonical(run.pbo.theta_bounds)
    p["code_sha256"] = runstore.code_sha256(runstore.run_modules(__name__))
    return p


# --------------------------------------------------------------------------------------
# the steps that decide a day's answer (the occupied rule lives in cpbo_lite.schedule)
# --------------------------------------------------------------------------------------
def scored_steps(occupant: str, day: int, run: tuning.RunConfig) -> int:
    """The first steps of ``day`` that decide J_t: all 96 for the energy occupant (the day's
    cost); for the comfort occupant up to the last step whose end sample falls in the
    occupied hours (:func:`cpbo_lite.schedule.occupied_mask`; the discomfort is taken there
    only)."""
    if occupant == "energy":
        return config.STEPS_PER_DAY
    occ = np.flatnonzero(occupied_mask(day_sample_times_s(day), run.protocol))
    return int(occ[-1]) + 1 if occ.size else config.STEPS_PER_DAY


def day_scores(table: pd.DataFrame, run: tuning.RunConfig, z_c: float) -> dict[str, float]:
    """The day's metrics (:func:`cpbo_lite.tuning.day_metrics`) and both occupants' J_t; a
    table shorter than the day has no cost (NaN)."""
    m = tuning.day_metrics(table, run.pmv, t_env_c=z_c, protocol=run.protocol)
    if len(table) < config.STEPS_PER_DAY:
        m["cost_eur"] = m["energy_kwh"] = math.nan
    for kind in OCCUPANT_KINDS:
        m[f"J_{kind}"] = utility(kind, cost_eur=m["cost_eur"], discomfort_total=m["discomfort"])
    return m


# --------------------------------------------------------------------------------------
# distinct controllers
# --------------------------------------------------------------------------------------
def distinct_controllers(
    thetas: np.ndarray,
    times_s: np.ndarray,
    price: np.ndarray,
    protocol: str,
    settings: MPCSettings,
) -> list[np.ndarray]:
    """Group ``thetas`` (k, 2) by the lower bounds they give at ``times_s`` under
    ``protocol`` (prices ``price`` [EUR/kWh] there, the settings' bounds,
    :func:`cpbo_lite.schedule.lower_bound_c`): theta with equal bounds are one controller.
    Returns the groups as index arrays into ``thetas``, each in grid order, ordered by their
    first member."""
    groups: dict[bytes, list[int]] = {}
    for i, th in enumerate(np.asarray(thetas, float)):
        sig = lower_bound_c(times_s, price, th, protocol, high_c=settings.high_price_lower_c,
                            night_c=settings.night_lower_c).tobytes()  # fmt: skip
        groups.setdefault(sig, []).append(i)
    return [np.array(g) for g in groups.values()]


# --------------------------------------------------------------------------------------
# one day from a saved state
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DayStart:
    """What a worker needs to simulate a day from a saved state (picklable).

    Attributes
    ----------
    run : the run's settings (building, FMU, ARX model, MPC, PMV).
    day : day of the year.
    z_c : the day's context, its mean forecast outdoor temperature [degC].
    state : the building's serialised state at the day's start (00:00).
    memory : the MPC's memory there (the last step already observed).
    """

    run: tuning.RunConfig
    day: int
    z_c: float
    state: bytes
    memory: ControllerMemory

    def digest(self) -> str:
        """sha256 of the day, the settings' key and the state: equal digests, equal days."""
        sim = json.dumps(simulation_payload(self.run), sort_keys=True)
        h = hashlib.sha256(f"{self.day}:{sim}".encode())
        h.update(self.state)
        m = self.memory
        for a in (m.y, m.u, np.array([]) if m.plan is None else m.plan):
            h.update(np.ascontiguousarray(a, float).tobytes())
        h.update(f"{m.plan is None}:{m.plan_age}".encode())
        return h.hexdigest()


def _context(run: tuning.RunConfig) -> tuple[Any, ARXModel]:
    """A worker's building and ARX model for ``run`` (opened once per process and building)."""
    fmu = str(run.resolved("fmu_path")) if run.building == "fmu" else None
    return _opened(run.building, fmu, str(run.resolved("arx_path")))


@functools.cache
def _opened(spec: str, fmu: str | None, arx: str) -> tuple[Any, ARXModel]:
    building = open_building(spec, fmu)
    return building, load_model(arx, fitted_on=building_record(spec, building))


def simulate_day(
    building: Any, model: ARXModel, start: DayStart, theta: Sequence[float], n_steps: int
) -> tuple[pd.DataFrame, ControllerMemory]:
    """``n_steps`` steps of the MPC with ``theta`` from ``start`` (the building set to its
    state, a new controller continuing its memory). Returns the step table and the
    controller's memory after observing the last step (the next day's start)."""
    t_day = start.day * config.DAY_S
    building.deserialize_state(start.state, t_day)
    ctrl = start.run.controller(model, theta)
    ctrl.restore(start.memory)
    table = engine.run_steps(building, t_day, n_steps, engine.mpc_policy(ctrl),
                             y_now_c=float(start.memory.y[-1]), controller="mpc")  # fmt: skip
    last = table.iloc[-1]
    ctrl.observe(float(last["y_next_c"]), last[list(engine.ARX_COLUMNS)].to_numpy(float))
    return table, ctrl.memory()


def candidate_day(task: tuple[DayStart, tuple[float, float], int]) -> pd.DataFrame:
    """Worker entry point: the day of ``task = (start, theta, n_steps)`` simulated in this
    process; its step table (:data:`cpbo_lite.tuning.STORED_STEP_COLUMNS`) with ``attrs``
    ``sim_s``, the seconds it took here (reported, never part of a key). The caller scores
    it (:func:`day_scores`), so that a worker never loads the PMV model."""
    start, theta, n_steps = task
    t0 = time.perf_counter()
    building, model = _context(start.run)
    table, _ = simulate_day(building, model, start, theta, n_steps)
    out = tuning._stored_steps(table, True)
    out.attrs["sim_s"] = time.perf_counter() - t0
    return out


def candidate_scores(table: pd.DataFrame, start: DayStart) -> dict[str, float]:
    """The scores of a candidate's day (:func:`candidate_day`): :func:`day_scores`, the
    MPC's fallbacks and the worker's ``sim_s``."""
    out = day_scores(table, start.run, start.z_c)
    out["mpc_fallbacks"] = int((~table["success"].astype(bool)).sum())
    out["sim_s"] = float(table.attrs.get("sim_s", math.nan))
    return out


# --------------------------------------------------------------------------------------
# the day-by-day loop of several runs at once
# --------------------------------------------------------------------------------------
class _Chain:
    """One clairvoyant (or replay) run in progress in this process."""

    def __init__(self, cfg: ClairvoyantConfig, cache_dir: Any) -> None:
        self.cfg = cfg
        run = cfg.run
        self.building = tuning.make_building(run)
        if not getattr(self.building, "can_serialize_state", False):
            name = getattr(getattr(self.building, "path", None), "name", run.building)
            self.close()
            raise ClairvoyantUnavailable(
                f"{name} cannot save and restore its state as bytes (FMI canGetAndSetFMUstate "
                "and canSerializeFMUstate): the clairvoyant tuner simulates each day from the "
                "building's state and is skipped on this FMU"
            )
        self.model = load_model(run.resolved("arx_path"),
                                fitted_on=building_record(run.building, self.building))  # fmt: skip
        ys, us = tuning._warm_up(self.building, run, self.model.n,
                                 runstore.results_dir(cache_dir))  # fmt: skip
        centre = tuple(float(np.mean(b)) for b in run.pbo.theta_bounds)
        ctrl = run.controller(self.model, centre)
        ctrl.initialise(ys, us)
        self.memory = ctrl.memory()
        self.theta: tuple[float, float] = centre  # until the first occupied day
        # the tuners' grid of Theta, (grid_size**2, 2) [EUR/kWh, degC] in grid order
        self.grid = PreferenceTuner(run.pbo, contextual=False, seed=0).theta_grid()
        self.reader = engine.ForecastReader(self.building)
        self.schedule: dict[int, tuple[float, float]] = {}
        self.stored_j: dict[int, float] = {}
        if cfg.replay:
            days = tuning.run(run, cache_dir=cache_dir).days
            for r in days.itertuples():
                if math.isfinite(r.theta1):
                    self.schedule[int(r.day)] = (float(r.theta1), float(r.theta2))
                self.stored_j[int(r.day)] = float(r.J)
        self.rows: list[dict[str, Any]] = []
        self.search: list[pd.DataFrame] = []
        self.steps: list[pd.DataFrame] = []

    def close(self) -> None:
        close = getattr(self.building, "close", None)
        if close is not None:
            close()

    def start(self, day: int) -> DayStart:
        return DayStart(run=self.cfg.run, day=day, z_c=self.reader.day_context_c(day),
                        state=self.building.serialize_state(), memory=self.memory)  # fmt: skip

    def candidates(self, start: DayStart) -> tuple[np.ndarray, list[np.ndarray]]:
        """The day's candidate thetas (one per distinct controller, plus a replayed theta
        off the grid) and the grid's groups."""
        settings = self.cfg.run.mpc
        # every sample time t_{k+1} whose lower bound one of the day's solves reads: the
        # steps start at 00:00 + i step (i < 96), each looks settings.horizon steps on
        n_fc = config.STEPS_PER_DAY + settings.horizon
        t_day = start.day * config.DAY_S
        times = t_day + config.STEP_S * np.arange(1, n_fc)
        price = np.asarray(self.reader(n_fc, t_day)[PRICE_COLUMN], float)[1:]
        thetas = self.grid
        applied = self.schedule.get(start.day)
        if applied is not None:
            thetas = np.vstack([thetas, applied])
        groups = distinct_controllers(thetas, times, price, self.cfg.run.protocol, settings)
        return thetas, groups

    def advance(self, start: DayStart, theta: tuple[float, float], occupied: bool,
                search: pd.DataFrame | None, search_s: float) -> None:  # fmt: skip
        """Simulate the day with ``theta`` from ``start`` and record it."""
        table, self.memory = simulate_day(self.building, self.model, start, theta,
                                          config.STEPS_PER_DAY)  # fmt: skip
        m = day_scores(table, self.cfg.run, start.z_c)
        occ = self.cfg.occupant
        # an unoccupied day records no theta, as a tuning run does (the MPC keeps the last)
        shown = theta if occupied else (math.nan, math.nan)
        row: dict[str, Any] = {"day": start.day, "z_c": start.z_c, **m, "occupied": occupied,
                               "theta1": shown[0], "theta2": shown[1]}  # fmt: skip
        row["J"] = m[f"J_{occ}"] if occupied else math.nan
        row.update(J_best=math.nan, J_search=math.nan, regret=math.nan, n_candidates=0,
                   search_core_s=0.0, search_wall_s=search_s,
                   J_stored=self.stored_j.get(start.day, math.nan))  # fmt: skip
        if search is not None:
            mine = search.loc[search["applied"]]
            row.update(
                J_best=float(search[f"J_{occ}"].max()),
                J_search=float(mine[f"J_{occ}"].iloc[0]),
                n_candidates=len(search),
                search_core_s=float(search["sim_s"].sum()),
            )
            row["regret"] = row["J_best"] - row["J_search"]
            self.search.append(search)
        self.rows.append(row)
        steps = tuning._stored_steps(table, True)
        steps["day"] = start.day
        self.steps.append(steps)
        self.theta = theta

    def result(self, wall_s: float) -> RunResult:
        days = pd.DataFrame(self.rows)
        days.insert(0, "protocol", self.cfg.run.protocol)
        days.insert(0, "occupant", self.cfg.occupant)
        days.insert(0, "method", "replay" if self.cfg.replay else "clairvoyant")
        search = pd.concat(self.search, ignore_index=True) if self.search else pd.DataFrame()
        return RunResult(
            config=self.cfg,
            key=runstore.run_key(self.cfg),
            days=days,
            mapping=search.drop(columns=["sim_s"], errors="ignore"),
            steps=pd.concat(self.steps, ignore_index=True),
            meta={
                "wall_s": wall_s,
                "label": self.cfg.label(),
                "candidate_days": int(days["n_candidates"].sum()),
                "search_core_s": float(days["search_core_s"].sum()),
            },
        )


def _choose(chain: _Chain, day: int, search: pd.DataFrame | None) -> tuple[float, float]:
    """The theta a run applies on ``day``: the replayed tuner's, the best candidate's (the
    first in grid order among equals), or (unoccupied day) the last one."""
    if search is None:
        return chain.theta
    if chain.cfg.replay:
        return chain.schedule[day]
    best = search.iloc[int(np.argmax(search[f"J_{chain.cfg.occupant}"].to_numpy()))]
    return float(best["theta1"]), float(best["theta2"])


def run_clairvoyant(
    configs: Sequence[ClairvoyantConfig],
    *,
    cache_dir: Any = None,
    n_workers: int | None = None,
    progress: bool = True,
) -> list[RunResult]:
    """The results of ``configs``: loaded from the run store, or computed and stored.

    The runs not in the store advance together, day by day: each occupied day, every run's
    candidate controllers are simulated from its own state in one call of
    :func:`cpbo_lite.dispatch.map_as_completed` (its default backend; ``n_workers`` workers,
    ``n_workers=1`` runs them in this process), then each run
    applies its choice in this process. Raises :class:`ClairvoyantUnavailable` when the
    building cannot save its state as bytes.
    """
    configs = list(configs)
    todo = [c for c in configs if not runstore.is_cached(c, cache_dir)]
    if todo:
        _compute(todo, cache_dir, n_workers, progress)
    out = []
    for c in configs:
        res = runstore.load_run(c, cache_dir)
        if res is None:
            raise RuntimeError(f"clairvoyant run {c.label()} was stored but cannot be read back")
        out.append(res)
    return out


def _compute(
    todo: list[ClairvoyantConfig], cache_dir: Any, n_workers: int | None, progress: bool
) -> None:
    from tqdm import tqdm

    t_wall = time.perf_counter()
    chains: list[_Chain] = []
    try:
        for c in todo:
            chains.append(_Chain(c, cache_dir))
        days = sorted({c.run.start_day + d for c in todo for d in range(c.run.n_days)})
        for day in tqdm(days, desc="clairvoyant days", disable=not progress):
            live = [
                ch
                for ch in chains
                if ch.cfg.run.start_day <= day < ch.cfg.run.start_day + ch.cfg.run.n_days
            ]
            starts = {id(ch): ch.start(day) for ch in live}
            occupied = {id(ch): occupied_day(day, ch.cfg.run.protocol) for ch in live}
            # runs in the same state (e.g. both clairvoyants while they choose alike) share
            # their candidates' simulations, over the longer of their scored spans
            plans: list[tuple[_Chain, np.ndarray, list[np.ndarray], str]] = []
            span: dict[str, int] = {}
            for ch in live:
                if not occupied[id(ch)]:
                    continue
                thetas, groups = ch.candidates(starts[id(ch)])
                digest = starts[id(ch)].digest()
                n = scored_steps(ch.cfg.occupant, day, ch.cfg.run)
                span[digest] = max(span.get(digest, 0), n)
                plans.append((ch, thetas, groups, digest))
            tasks: list[tuple[DayStart, tuple[float, float], int]] = []
            index: dict[tuple[str, tuple[float, float]], int] = {}
            owners: list[tuple[_Chain, np.ndarray, list[np.ndarray], list[int]]] = []
            for ch, thetas, groups, digest in plans:
                idx = []
                for g in groups:
                    theta = (float(thetas[g[0]][0]), float(thetas[g[0]][1]))
                    k = index.setdefault((digest, theta), len(tasks))
                    if k == len(tasks):
                        tasks.append((starts[id(ch)], theta, span[digest]))
                    idx.append(k)
                owners.append((ch, thetas, groups, idx))
            t0 = time.perf_counter()
            results: list[dict[str, float] | None] = [None] * len(tasks)
            for i, table in dispatch.map_as_completed(
                candidate_day, tasks, n_workers=n_workers,
                desc=f"day {day} candidates", progress=False,
            ):  # fmt: skip
                results[i] = candidate_scores(table, tasks[i][0])
            search_s = time.perf_counter() - t0
            searches: dict[int, pd.DataFrame] = {}
            for ch, thetas, groups, idx in owners:
                applied = ch.schedule.get(day)
                rows = []
                for g, i in zip(groups, idx, strict=True):
                    res = results[i]
                    assert res is not None
                    rep = thetas[g[0]]
                    rows.append({"day": day, "theta1": float(rep[0]), "theta2": float(rep[1]),
                                 "n_members": int(np.sum(g < len(ch.grid))),
                                 "applied": bool(applied is not None and
                                                 (len(thetas) - 1) in g),
                                 **res})  # fmt: skip
                search = pd.DataFrame(rows)
                if applied is None:  # the clairvoyant applies its best
                    best = int(np.argmax(search[f"J_{ch.cfg.occupant}"].to_numpy()))
                    search["applied"] = np.arange(len(search)) == best
                searches[id(ch)] = search
            for ch in live:
                search = searches.get(id(ch))
                theta = _choose(ch, day, search)
                ch.advance(starts[id(ch)], theta, occupied[id(ch)], search, search_s)
        wall = time.perf_counter() - t_wall
        for ch in chains:
            res = ch.result(wall)
            with runstore.run_lock(ch.cfg, cache_dir):
                runstore.write_run(res, cache_dir)
    finally:
        for ch in chains:
            ch.close()
