"""The reports written from the table of targets (:mod:`cpbo_lite.report`) and the claims'
verdicts (:func:`cpbo_lite.claims.evaluate`): ``figures/REPRODUCTION.md``
(:func:`write_markdown`), the README's results block (:func:`readme_block`), each
notebook's closing text on the paper's claims (:func:`notebook_markdown`) and the study's
verdicts on the paper's findings (:func:`findings_lines`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import config, mechanism
from .building import record_key, record_label
from .claims import FAILS, HOLDS, NOT_EVALUATED, SAME, UNDECIDED, Verdict, counts, evaluate
from .numbers import section_name
from .report import (
    BANDS,
    CLAIMS,
    HEADLINE,
    KINDS,
    NO_FMU_SECTIONS,
    SQRT_BETA_SECTION,
    cell,
    literal,
    lookup,
    section,
)

_HOURS = f"{config.DAYTIME_START_H:02.0f}-{config.DAYTIME_END_H:02.0f}"
#: What each protocol means, for the reports.
PROTOCOL_TEXT: dict[str, str] = {
    "occupied": f"occupied = weekdays {_HOURS} (BOPTEST's occupied hours); the occupant "
    "answers on occupied days only",
    "everyday": f"daytime {_HOURS} on every day, weekends included; the occupant answers daily",
}
#: Short names of the protocols, for table heads and sentences.
PROTOCOL_LABEL: dict[str, str] = {"occupied": "default (occupied hours)", "everyday": "every-day"}


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "–"
    return f"{v:.3g} {unit}".strip()


# --- the claims -----------------------------------------------------------------------------
def _verdict_text(v: Verdict) -> str:
    return {HOLDS: "holds", FAILS: "**does not hold**", UNDECIDED: "*undecided*",
            NOT_EVALUATED: "not evaluated", SAME: "same"}[v.verdict]  # fmt: skip


def claims_table(numbers: dict[str, Any], *, full: bool = True,
                 keys: tuple[str, ...] | None = None) -> str:  # fmt: skip
    """The claims (those of ``keys``, default all) as a Markdown table: the paper's claim,
    the verdict (second, so that a reader sees it first), what we measured, the criterion
    (with the tolerance when ``full``) and the verdict under the every-day protocol."""
    every = {v.claim.key: v for v in evaluate(numbers, "everyday")}
    if full:
        head = ["| claim | verdict | paper | criterion | tolerance and why | measured (default "
                "protocol) | every-day protocol |", "|---|---|---|---|---|---|---|"]
    else:
        head = ["| paper | verdict | measured (default protocol) | every-day protocol |",
                "|---|---|---|---|"]
    rows = []
    for v in evaluate(numbers, "occupied"):
        c = v.claim
        if keys is not None and c.key not in keys:
            continue
        e = every[c.key]
        e_text = _verdict_text(e) + (f": {cell(e.measured)}" if e.verdict in (FAILS, UNDECIDED)
                                     else "")  # fmt: skip
        if full:
            rows.append(f"| `{c.key}` ({c.where}; {c.kind}) | {_verdict_text(v)} | "
                        f"{cell(c.statement)} | {cell(c.criterion)} | {cell(c.tolerance)} | "
                        f"{cell(v.measured)} | {e_text} |")  # fmt: skip
        else:
            rows.append(f"| {cell(c.statement)} ({c.where}) | {_verdict_text(v)} | "
                        f"{cell(v.measured)} | {e_text} |")
    return "\n".join(head + rows)


def _verb(n: int, one: str, many: str) -> str:
    return one if n == 1 else many


def kind_counts(verdicts: list[Verdict]) -> str:
    """How many claims of each kind (:data:`cpbo_lite.report.KINDS`) hold, each kind apart,
    e.g. "findings: 9 of 16 hold; setup checks: 2 of 2; illustrations: 1 of 1"."""
    parts = []
    for kind in KINDS:
        mine = [v for v in verdicts if v.claim.kind == kind]
        if mine:
            held = sum(v.verdict == HOLDS for v in mine)
            parts.append(f"{kind}s: {held} of {len(mine)} {_verb(held, 'holds', 'hold')}")
    return "; ".join(parts)


def summary_sentence(numbers: dict[str, Any], protocol: str = config.DEFAULT_PROTOCOL) -> str:
    """One sentence: how many claims hold, which do not and why (measured)."""
    vs = evaluate(numbers, protocol)
    n = counts(vs)
    text = (f"Of the paper's {len(vs)} claims ({kind_counts(vs)}), {n[HOLDS]} "
            f"{_verb(n[HOLDS], 'holds', 'hold')} "
            f"on our building under the {PROTOCOL_LABEL[protocol]} protocol, {n[FAILS]} "
            f"{_verb(n[FAILS], 'does', 'do')} not, {n[UNDECIDED]} "
            f"{_verb(n[UNDECIDED], 'is', 'are')} undecided (the seeds spread more than the "
            f"claimed number) and {n[NOT_EVALUATED]} "
            f"{_verb(n[NOT_EVALUATED], 'is', 'are')} not evaluated (a number it needs is not "
            "recorded)")
    for verdict, title in ((FAILS, "Not holding"), (UNDECIDED, "Undecided")):
        these = [v for v in vs if v.verdict == verdict]
        if these:
            text += f". {title}: " + "; ".join(f"`{v.claim.key}` ({literal(v.measured)})"
                                               for v in these)  # fmt: skip
    return text + "."


# --- the summary: the answer first -----------------------------------------------------------
def _statement(v: Verdict) -> str:
    return cell(v.claim.statement).rstrip(".")


def _items(title: str, items: list[str]) -> str:
    """One bullet: a bold title and its items as a nested list."""
    return f"**{title}**:\n" + "\n".join(f"  - {i}" for i in items)


def _bullet_counts(numbers: dict[str, Any]) -> str:
    occ = counts(evaluate(numbers, "occupied"))
    return (f"**{occ[HOLDS]} of the paper's {len(CLAIMS)} claims hold** on our building under "
            f"the default protocol (occupied hours), {occ[FAILS]} "
            f"{_verb(occ[FAILS], 'does', 'do')} not, {occ[UNDECIDED]} "
            f"{_verb(occ[UNDECIDED], 'is', 'are')} undecided and {occ[NOT_EVALUATED]} not "
            f"evaluated; under the every-day protocol {_holds_every(numbers)} hold.")


def _holds_every(numbers: dict[str, Any]) -> int:
    """Claims that hold under the every-day protocol (a claim with no every-day reading, SAME,
    counts with its default verdict)."""
    occ = {v.claim.key: v.verdict for v in evaluate(numbers, "occupied")}
    return sum((occ[v.claim.key] if v.verdict == SAME else v.verdict) == HOLDS
               for v in evaluate(numbers, "everyday"))  # fmt: skip


#: The claims the summary names as what reproduces, when they hold: the model, the MPC, the
#: energy occupant's costs and the comfort occupant's learned mapping.
SUMMARY_REPRODUCES: tuple[str, ...] = ("arx_train_mae", "mpc_cheaper", "tuners_below_baseline",
                                       "theta2_rises_comfort")  # fmt: skip


def _bullet_reproduces(numbers: dict[str, Any]) -> str | None:
    holds = [v for v in evaluate(numbers, "occupied")
             if v.claim.key in SUMMARY_REPRODUCES and v.verdict == HOLDS]  # fmt: skip
    if not holds:
        return None
    return _items("What reproduces", [f"{_statement(v)}: {cell(v.measured)}." for v in holds])


def _bullet_verdict(numbers: dict[str, Any], verdict: str, title: str) -> str | None:
    these = [v for v in evaluate(numbers, "occupied") if v.verdict == verdict]
    if not these:
        return None
    return _items(title, [f"{_statement(v)}: measured {cell(v.measured)}." for v in these])


def _bullet_protocol(numbers: dict[str, Any]) -> str:
    occ = {v.claim.key: v for v in evaluate(numbers, "occupied")}
    changed = [(occ[e.claim.key], e) for e in evaluate(numbers, "everyday")
               if e.verdict != SAME and e.verdict != occ[e.claim.key].verdict]  # fmt: skip
    title = ("Why some verdicts depend on the protocol: the paper does not say on which days the "
             "occupant is present, and reading it as every day changes "
             f"{len(changed) or 'no'} {_verb(len(changed), 'verdict', 'verdicts')}")
    if not changed:
        return f"**{title}**."
    return _items(title, [f"{_statement(o)}: {_verdict_text(o)} on occupied days, "
                          f"{_verdict_text(e)} every day." for o, e in changed])  # fmt: skip


def _bullet_why(numbers: dict[str, Any]) -> str | None:
    """Why the comfort result is what it is (:func:`_why_intro`'s numbers), when recorded."""
    n = numbers.get(section_name("comfort_occupant", config.DEFAULT_PROTOCOL))
    if not isinstance(n, dict) or n.get("best_constant_improvement_pct") is None:
        return None
    f, share = mechanism._f, mechanism._share
    return ("**Why the comfort result is what it is**: contextual PBO's median improvement "
            f"({f(n.get('improvement_cpbo_median_pct'))}) lies between the best constant θ in "
            f"hindsight ({f(n['best_constant_improvement_pct'])}) and the rule θ2 = clip(z + "
            f"20 °C) that knows the utility ({f(n.get('rule_improvement_pct'))}): a learning "
            f"share of {f(n.get('learning_share_cpbo_median'), '.2f', '')}; θ1 switched θ2 off "
            f"on {share(n.get('theta1_masked_days_share_cpbo'))} of its occupied days "
            "(`REPRODUCTION.md`, \"Why the verdicts are what they are\").")


#: The summary's bullets, in order: each a function of the recorded numbers that gives one
#: Markdown bullet (without its ``- ``), or None when it has nothing to say. A new finding is
#: one more function here.
SUMMARY_BULLETS: tuple[Callable[[dict[str, Any]], str | None], ...] = (
    _bullet_counts,
    _bullet_reproduces,
    lambda numbers: _bullet_verdict(numbers, FAILS, "What does not reproduce"),
    lambda numbers: _bullet_verdict(numbers, UNDECIDED,
                                    "Undecided (the seeds spread more than the claimed number)"),
    _bullet_why,
    _bullet_protocol,
)  # fmt: skip


def summary_bullets(numbers: dict[str, Any]) -> list[str]:
    """The summary of the run, one Markdown bullet each (without its ``- ``): what
    reproduces, what does not and why, every number from ``numbers`` and the claims'
    verdicts (:data:`SUMMARY_BULLETS`)."""
    return [b for f in SUMMARY_BULLETS if (b := f(numbers))]


def notebook_markdown(numbers: dict[str, Any], notebook: str) -> str:
    """The claims whose numbers ``notebook`` records, judged on ``numbers`` (the table of
    :func:`claims_table`): the generated text a notebook displays at its end."""
    mine = tuple(c.key for c in CLAIMS if notebook in c.notebook)
    if not mine:
        raise ValueError(f"no claim reads numbers of notebook {notebook!r}")
    return ("**The paper's claims, judged on this run** (criteria and tolerances: "
            "`cpbo_lite.report`, and `figures/REPRODUCTION.md`):\n\n"
            + claims_table(numbers, keys=mine))  # fmt: skip


#: The README's generated results block lies between these two lines.
README_BEGIN = "<!-- results table: generated from figures/numbers.json by cpbo_lite.reproduction -->"
README_END = "<!-- end of the generated results table -->"


def readme_block(numbers: dict[str, Any]) -> str:
    """The README's results: the claims (short form) and the summary sentence."""
    return "\n".join([README_BEGIN, "", claims_table(numbers, full=False), "",
                      summary_sentence(numbers), "", README_END])  # fmt: skip


# --- REPRODUCTION.md --------------------------------------------------------------------------
def _weather_line(weather: dict[str, Any] | None, what: str = "weather file") -> str:
    if not weather:
        return f"- {what}: not recorded (an FMU not ours has its own)"
    pinned = "the pinned file" if weather.get("pinned") else "**not the pinned file**"
    return f"- {what} sha256 `{str(weather.get('sha256'))[:16]}…` ({pinned})"


def section_commit(sec: dict[str, Any]) -> str:
    """The commit that recorded a section (its ``git_commit``, first 12 hex digits, "+dirty"
    kept), or "–" for a section recorded before sections named their commit."""
    commit = sec.get("git_commit")
    if not commit:
        return "–"
    return f"`{commit[:12]}{'+dirty' if str(commit).endswith('+dirty') else ''}`"


def _hash(value: Any, missing: str = "–") -> str:
    """A sha256 in a table: its first 12 hex digits, or ``missing``."""
    return f"`{str(value)[:12]}…`" if value else missing


def _sections_table(numbers: dict[str, Any]) -> list[str]:
    """For each recorded section: its notebook, its protocol, the FMU it ran on (its
    ``fmu`` record, :func:`cpbo_lite.building.building_record`) and the sha256 of the ARX
    model, weather and occupancy files that produced it (its ``provenance``,
    :func:`cpbo_lite.numbers.provenance`) and the commit that recorded it, flagging sections
    that ran on different FMUs or did not record theirs, and saying why a skipped section was
    skipped."""
    lines = ["| section | notebook | protocol | ran on | ARX model | weather | occupancy | "
             "commit |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    keys: dict[str, list[str]] = {}
    unrecorded = []
    for name, sec in numbers.items():
        if name == "run" or not isinstance(sec, dict):
            continue
        rec = sec.get("fmu")
        key = record_key(rec) if isinstance(rec, dict) else None
        if key is None and name in NO_FMU_SECTIONS:
            ran_on = "no FMU (a toy problem, no building)"
        elif key is None:
            unrecorded.append(name)
            ran_on = "not recorded"
        else:
            keys.setdefault(key, []).append(name)
            ran_on = record_label(rec)
        try:
            s = section(name)
            notebook, twinned = s.notebook, s.twinned
        except KeyError:
            notebook, twinned = "–", False
        protocol = sec.get("protocol") or ("not recorded" if twinned else "–")
        prov = sec.get("provenance") or {}
        own = "the FMU's own" if prov.get("fmu_sha256") else "–"
        hashes = " | ".join((_hash(prov.get("arx_model_sha256")),
                             _hash(prov.get("weather_sha256"), own),
                             _hash(prov.get("occupancy_sha256"), own)))  # fmt: skip
        lines.append(f"| `{name}` | {notebook} | {protocol} | {ran_on} | {hashes} | "
                     f"{section_commit(sec)} |")  # fmt: skip
        if sec.get("skipped"):
            lines.append(f"| | | | skipped: {sec['skipped']} | | | | |")
    if len(keys) > 1:
        groups = "; ".join(", ".join(v) for v in keys.values())
        lines += ["", f"**Mixed FMUs: these sections ran on different FMUs ({groups}), so their "
                  "numbers do not come from one run; rerun the pipeline on one FMU.**"]  # fmt: skip
    if unrecorded and keys:
        lines += ["", f"**FMU not recorded for {', '.join(unrecorded)}**: they may come from "
                  "another FMU."]  # fmt: skip
    return lines


#: The paper's Fig. 3 reads two ways; ``REPRODUCTION.md`` says so.
FIG3_NOTE = (
    "The paper's Fig. 3 reads two ways. Its caption describes a closed-loop week from day 43 "
    "with the lower setpoint set to 20 °C; Sec. 5.1 describes the same figure as a week of "
    "online tuning for the energy-focused occupant, with θ chosen daily by contextual PBO "
    "and the day-45 example (q45 = 1 because day 44 explored a higher bound). The artifact "
    "draws both: Fig. 3a is the caption's reading (notebook 02, section `mpc_validation`), "
    "Fig. 3b the text's (section `online_week`, one cached contextual-PBO run of the energy "
    "occupant, its seed stated)."
)


def _headline_table(numbers: dict[str, Any]) -> list[str]:
    """The headline numbers of both protocols side by side."""
    head = "| number | " + " | ".join(f"{PROTOCOL_LABEL[p]} protocol"
                                     for p in config.PROTOCOLS) + " |"  # fmt: skip
    lines = [head, "|---|" + "---|" * len(config.PROTOCOLS)]
    for t in HEADLINE:
        cells = [_fmt(lookup(numbers, section_name(t.section, p), t.key), t.unit)
                 for p in config.PROTOCOLS]  # fmt: skip
        lines.append(f"| {t.headline} (`{t.key}`) | " + " | ".join(cells) + " |")
    return lines


def _variant_table(numbers: dict[str, Any]) -> list[str]:
    """The paper's constant beta (ours, the default) against the sqrt(t) variant (comfort
    occupant), when the variant was run."""
    var = numbers.get(SQRT_BETA_SECTION)
    if not isinstance(var, dict):
        return ["Not run (notebook 04 records it)."]
    beta = _fmt(lookup(numbers, SQRT_BETA_SECTION, "beta_default"), "")
    beta0 = _fmt(lookup(numbers, SQRT_BETA_SECTION, "beta0"), "")
    lines = ["Comfort occupant, improvement over the baseline [%]; the default is the paper's "
             f"one constant β = {beta}, the variant's width grows as β(t) = {beta0} √(t + 1) "
             "after t comparisons.", "",
             f"| | default, constant β = {beta} | variant, β(t) = {beta0} √(t + 1) |",
             "|---|---|---|"]
    for m, name in (("pbo", "static PBO"), ("cpbo", "contextual PBO")):
        for k in ("median", "min", "max"):
            key = f"improvement_{m}_{k}_pct"
            ours = _fmt(lookup(numbers, "comfort_occupant", key), "%")
            lines.append(f"| {name}, {k} over seeds | {ours} | "
                         f"{_fmt(lookup(numbers, SQRT_BETA_SECTION, key), '%')} |")
    return lines


def _num(numbers: dict[str, Any], base: str, protocol: str, key: str) -> Any:
    """A recorded number of ``base``'s section under ``protocol`` (None when missing)."""
    sec = numbers.get(section_name(base, protocol))
    return sec.get(key) if isinstance(sec, dict) else None


def _why_intro(numbers: dict[str, Any]) -> list[str]:
    """The reasons behind the comfort verdicts, in a few sentences built from the numbers
    notebook 04 records (:func:`cpbo_lite.mechanism.mechanism_numbers`); a sentence whose
    numbers are missing is left out."""
    f, share = mechanism._f, mechanism._share  # the mechanism's own formats
    c = {p: (lambda k, p=p: _num(numbers, "comfort_occupant", p, k)) for p in config.PROTOCOLS}
    occ, every = c["occupied"], c["everyday"]
    out = []
    if occ("best_constant_improvement_pct") is not None:
        out.append(
            "- **How much of the achievable is learned.** Under the default protocol the "
            f"comfort occupant's contextual PBO improves on the baseline by a median of "
            f"{f(occ('improvement_cpbo_median_pct'))}; the best constant θ in hindsight gets "
            f"{f(occ('best_constant_improvement_pct'))} and the rule θ2 = clip(z + 20 °C), "
            f"which knows the utility, {f(occ('rule_improvement_pct'))}: a learning share of "
            f"{f(occ('learning_share_cpbo_median'), '.2f', '')} (1 = the rule, 0 = the best "
            "constant). The verdicts on the comfort claims follow from where the tuner lands "
            "between these two.")
    if every("setback_improvement_cpbo_median_pct") is not None:
        out.append(
            "- **Why the protocols differ.** Under the every-day protocol the occupant is "
            "scored on weekends too and the baseline heats them (BOPTEST's weekday setpoint "
            f"on Saturdays and Sundays): contextual PBO's median is "
            f"{f(every('improvement_cpbo_median_pct'))}, on weekdays alone "
            f"{f(every('weekday_improvement_cpbo_median_pct'))} (default protocol: "
            f"{f(occ('weekday_improvement_cpbo_median_pct'))}). Against BOPTEST's baseline "
            f"with its weekend setback, whose weekends carry "
            f"{share(every('setback_weekend_share'))} of its discomfort, it would be "
            f"{f(every('setback_improvement_cpbo_median_pct'))}: what a study scoring "
            "weekends against BOPTEST's own schedule would report.")
    if occ("theta1_masked_days_share_cpbo") is not None:
        out.append(
            "- **θ1 masks θ2.** θ2 acts only in daytime hours priced at or below θ1, and every "
            "daytime price is above the lower "
            f"{share(occ('theta1_masked_range_share'))} of Θ1: contextual PBO proposed such "
            f"a θ1 on {share(occ('theta1_masked_days_share_cpbo'))} of its occupied days, "
            "days on which its θ2 changed nothing.")
    if occ("monday_offset_k") is not None:
        out.append(
            "- **Mondays.** After a weekend at the 15 °C night bound, Monday's daytime mean "
            f"sits {f(occ('monday_offset_k'), '+.2f', ' K')} from the Tuesday-Friday trend "
            "(same bound, same z); with weekends heated (every-day protocol) "
            f"{f(every('monday_offset_k'), '+.2f', ' K')}. A comparison of Monday with Friday "
            "therefore mixes the weekend into the answer." + _timing_text(numbers))
    beta = _beta_text(numbers)
    if beta:
        out.append(beta)
    return out


def _beta_text(numbers: dict[str, Any]) -> str:
    """The study's ablation (a), the paper's constant beta against beta0 sqrt(t + 1), for the
    comfort occupant under both protocols, when the study ran; else nothing."""
    med = {(r["ablation"], r["protocol"]): r.get("improvement_median")
           for r in _comfort_ablations(numbers) if r["ablation"] in ("default", "a")}
    keys = [(a, p) for a in ("default", "a") for p in config.PROTOCOLS]
    if any(med.get(k) is None for k in keys):
        return ""
    f = mechanism._f
    return ("- **β.** The paper's constant β against β0 √(t + 1) (the study's ablation a, "
            "comfort occupant, contextual PBO's median improvement): "
            + "; ".join(f"{PROTOCOL_LABEL[p]} protocol {f(med[('default', p)])} against "
                        f"{f(med[('a', p)])}" for p in config.PROTOCOLS)
            + ". " + _which_better([med[("default", p)] - med[("a", p)]
                                   for p in config.PROTOCOLS]))


def _which_better(diffs: list[float]) -> str:
    """Which beta does better under every protocol, from the differences default - variant."""
    if all(d > 0 for d in diffs):
        return "The constant β does better under both readings."
    if all(d < 0 for d in diffs):
        return "β0 √(t + 1) does better under both readings."
    return "Neither width does better under both readings."


def _comfort_ablations(numbers: dict[str, Any]) -> list[dict[str, Any]]:
    """The comfort occupant's rows of the study's ablation table (none before the study)."""
    rows = ((numbers.get("study") or {}).get("ablations") or {}).get("rows") or []
    return [r for r in rows if r.get("occupant") == "comfort"]


def _timing_text(numbers: dict[str, Any]) -> str:
    """What the study's ablation (b), theta proposed the evening before, did to the Monday
    effect (comfort occupant), when the study ran; else nothing."""
    pick = {r["ablation"]: r for r in _comfort_ablations(numbers)
            if r.get("protocol") == "occupied" and r["ablation"] in ("default", "b")}
    if set(pick) != {"default", "b"} or pick["b"].get("offset_k") is None:
        return ""
    f = mechanism._f
    d, b = pick["default"], pick["b"]
    return (" Proposing θ the evening before (the study's ablation b, contextual PBO only) "
            f"moves the offset from {f(d['offset_k'], '+.2f', ' K')} to "
            f"{f(b['offset_k'], '+.2f', ' K')} and the previous occupied day's weight on "
            f"Monday from {f(d['previous_k_per_k'], '.2f', ' K/K')} to "
            f"{f(b['previous_k_per_k'], '.2f', ' K/K')}: the offset is mostly the weekend "
            "setback itself, not the carried-over θ.")


def _why_lines(numbers: dict[str, Any]) -> list[str]:
    """Why the verdicts are what they are: :func:`_why_intro`, then notebooks 03-04's
    accounts by occupant and protocol (:func:`cpbo_lite.mechanism.comfort_markdown`,
    :func:`~cpbo_lite.mechanism.energy_markdown`) from their recorded sections."""
    out = _why_intro(numbers)
    for base, who, writer in (("comfort_occupant", "comfort", mechanism.comfort_markdown),
                              ("energy_occupant", "energy", mechanism.energy_markdown)):
        by = {p: numbers[section_name(base, p)] for p in config.PROTOCOLS
              if _num(numbers, base, p, "best_constant_improvement_pct") is not None}
        if by:
            out += ["", f"### The {who} occupant, by protocol", "", writer(by)]
    return out or ["Not recorded: notebooks 03-04 record the reference policies."]


def _bands_table(numbers: dict[str, Any], quick: bool) -> list[str]:
    lines = ["| figure / notebook | number | paper | ours | band | holds | why this band |",
             "|---|---|---|---|---|---|---|"]
    for b in BANDS:
        bounds = b.bounds(quick)
        v = lookup(numbers, b.section, b.key)
        if bounds is None:
            band_text, ok = "not checked", ""
        else:
            band_text = f"[{bounds[0]:g}, {bounds[1]:g}]"
            if b.relative_to is not None:
                ref = lookup(numbers, b.section, b.relative_to)
                band_text = (f"{100 * bounds[0]:+g} to {100 * bounds[1]:+g} % of "
                             f"`{b.relative_to}` ({_fmt(ref, b.unit)})")  # fmt: skip
            ok = {None: "–", True: "yes", False: "**no**"}[b.holds(numbers, quick)]
        lines.append(
            f"| {b.figure or '–'} / {b.notebook} | `{b.section}.{b.key}` | {_fmt(b.paper, b.unit)} | "
            f"{_fmt(v, b.unit)} | {band_text} | {ok} | {b.why} |"
        )
    return lines


def _ci(d: dict[str, Any], unit: str = "") -> str:
    """``mean [lo, hi]`` of a :func:`cpbo_lite.study.summary`."""
    return f"{d['mean']:.3g}{unit} [{d['ci_lo']:.3g}, {d['ci_hi']:.3g}]"


def findings_lines(verdicts: list[dict[str, Any]]) -> list[str]:
    """The study's verdicts on the paper's findings (:func:`cpbo_lite.study.findings`), one
    Markdown list item each: the statement, whether it survives, the evidence."""
    word = {True: "survives", False: "does not survive", None: "not evaluated"}
    return [f"- {v['statement']}: **{word[v['holds']]}** ({v['evidence']})" for v in verdicts]


def _ablation_lines(abl: dict[str, Any] | None) -> list[str]:
    """The study's ablations (:func:`cpbo_lite.ablations.run_ablations`): what each row is,
    the table, the learner alone on the stand-in, and the findings they judge."""
    if not abl or not abl.get("rows"):
        return []
    from .ablations import STANDIN_COLUMNS, legend_lines, table_frame  # the study's own

    def table(frame: Any) -> list[str]:
        cols = [str(c) for c in frame.columns]
        out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for row in frame.itertuples(index=False):
            out.append("| " + " | ".join(cell(_cell_text(v)) for v in row) + " |")
        return out

    import pandas as pd  # only the study's tables need it

    lines = ["", "### Ablations: what drives the comfort result", "",
             f"Contextual PBO with one thing changed ({abl['runs']} runs); improvement over "
             "the baseline of the same protocol [%] and the learning share between the best "
             "constant θ (0) and the rule (1):", "", *legend_lines(abl["rows"]), "",
             *table(table_frame(abl["rows"]))]  # fmt: skip
    if abl.get("standin"):
        frame = pd.DataFrame(abl["standin"])[list(STANDIN_COLUMNS)]
        lines += ["", "(d) The learner alone on a stand-in utility without the building "
                  "(the daytime mean is the day's bound; exact answers; the real contexts):",
                  "", *table(frame)]  # fmt: skip
    if abl.get("findings"):
        lines += ["", "What the ablations judge:", "", *findings_lines(abl["findings"])]
    return lines


def _cell_text(v: Any) -> str:
    """A table cell's value as text: floats to 3 significant digits, missing as "–"."""
    if v is None or (isinstance(v, float) and v != v):
        return "–"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _study_lines(numbers: dict[str, Any]) -> list[str]:
    """The ``study`` section (notebook 06, ``make study``) as the artifact's own findings:
    none of these numbers is the paper's, and no band holds them."""
    st = numbers.get("study")
    if not st:
        return ["Not run: `make study` runs it (notebook 06; not part of `make reproduce`)."]
    lines = [
        "Numbers of the study that goes with the artifact (notebook 06): the paper reports "
        "none of them and no band holds them. Intervals: percentile bootstrap of the mean "
        f"over seeds. {st.get('n_days')} days, {st.get('grid_size')}² grid, "
        f"{st.get('n_seeds')} seeds.",
        "",
        "| number | ours |",
        "|---|---|",
    ]
    names = {"pbo": "static PBO", "cpbo": "contextual PBO"}
    for occ, c in (st.get("captured") or {}).items():
        lines.append(f"| {occ} occupant: clairvoyant's improvement over the baseline | "
                     f"{c['clairvoyant_improvement_pct']:.1f} % |")  # fmt: skip
        for m in ("pbo", "cpbo"):
            lines.append(f"| {occ} occupant: share of it captured by {names[m]} | "
                         f"{_ci(c[m])} |")  # fmt: skip
    if st.get("clairvoyant_skipped"):
        lines.append(f"| clairvoyant | skipped: {st['clairvoyant_skipped']} |")
    for key, n in (("seeds_paper", st.get("paper_seeds")), ("seeds_all", st.get("n_seeds"))):
        for occ, h in (st.get(key) or {}).items():
            for m in ("pbo", "cpbo"):
                lines.append(f"| {occ} occupant, {n} seeds: {names[m]}'s improvement over the "
                             f"baseline | {_ci(h[m], ' %')}; worse in "
                             f"{h[m]['worse_than_baseline']} |")  # fmt: skip
            lines.append(f"| {occ} occupant, {n} seeds: contextual - static | "
                         f"{_ci(h['cpbo_minus_pbo'], ' pp')} |")  # fmt: skip
    for r in st.get("noise") or []:
        noise = f"noise {r['noise_factor']:g} x spread of J" if r["noise_factor"] else "noiseless"
        lines.append(f"| {r['occupant']} occupant, {noise}, {r['n_seeds']} seeds: "
                     f"contextual - static | {r['cpbo_minus_pbo_mean']:.3g} pp "
                     f"[{r['cpbo_minus_pbo_ci_lo']:.3g}, {r['cpbo_minus_pbo_ci_hi']:.3g}] |")
    for r in st.get("settings") or []:
        lines.append(f"| comfort occupant, {r['setting']}, {r['n_seeds']} seeds: contextual - "
                     "static | "
                     f"{r['cpbo_minus_pbo_mean']:.3g} pp [{r['cpbo_minus_pbo_ci_lo']:.3g}, "
                     f"{r['cpbo_minus_pbo_ci_hi']:.3g}] |")  # fmt: skip
    if st.get("findings"):
        lines += ["", "Which of the paper's findings survive (`cpbo_lite.study.findings`):", ""]
        lines += findings_lines(st["findings"])
    lines += _ablation_lines(st.get("ablations"))
    wall = (st.get("wall_s") or {}).get("total")
    if wall is not None:
        lines += ["", f"Study wall time: {wall:.0f} s."]
    return lines


def write_markdown(numbers: dict[str, Any], path: str | Path, *, quick: bool = False) -> Path:
    """Write ``REPRODUCTION.md``: the paper's claims and their verdicts, both protocols'
    headline numbers side by side, the FMU and protocol of each section, the note on the
    paper's Fig. 3, the study's numbers, every band CI holds a number to, and the other
    recorded numbers."""
    run = numbers.get("run", {})
    lines = [
        "# Reproduction report",
        "",
        "Generated by `python -m cpbo_lite.pipeline` from `numbers.json`; do not edit by hand.",
        "",
        f"- run: {'quick (CI-sized)' if quick else 'full'}; git commit `{run.get('git_commit', '?')}`",
        f"- FMU sha256 `{str(run.get('fmu_sha256', '?'))[:16]}…`; seeds {run.get('seeds', '?')}",
        _weather_line(run.get("weather")),
        _weather_line(run.get("occupancy"), "BOPTEST's occupancy series (the FMU's occupants)"),
        f"- ARX model sha256 "
        f"{_hash((run.get('provenance') or {}).get('arx_model_sha256'), 'not recorded')}",
        "",
        "## The paper's claims",
        "",
        "Each claim of the paper's Sections 4-5 with the criterion that decides it from the "
        "numbers below, the tolerance of a number and why, what this run measured and the "
        "verdict (the claims are in `cpbo_lite/report.py`, judged by `cpbo_lite/claims.py`), "
        "and whether the claim is a finding of the paper, a setup check or an illustration. "
        "Verdicts are reported, not asserted: CI holds the "
        "numbers to the bands further down. A claim is *undecided* when the tolerance its "
        "reason gives is as wide as the claimed number itself: a run showing no effect at all "
        "would then hold it too. The default protocol is "
        f"{PROTOCOL_TEXT['occupied']}; the every-day protocol is "
        f"{PROTOCOL_TEXT['everyday']}.",
        "",
        claims_table(numbers, full=True),
        "",
        summary_sentence(numbers),
        "",
        "## Both protocols side by side",
        "",
        "The paper does not say on which days the occupant is present; the artifact runs both "
        "readings and reports their headline numbers (– : not recorded).",
        "",
        *_headline_table(numbers),
        "",
        "## Why the verdicts are what they are",
        "",
        "The same MPC run with a θ that learns nothing (the best constant θ2 at θ1 = max Θ1 "
        "of a scan) and with the rule that knows the comfort utility, on the tuners' "
        "schedule, bound what a tuner can get; the scores on weekdays alone, against "
        "BOPTEST's setback baseline, and the masking of θ2 by θ1 say where the rest goes "
        "(`cpbo_lite/mechanism.py`, notebooks 03-04).",
        "",
        *_why_lines(numbers),
        "",
        "## The FMU, protocol, inputs and commit of each section",
        "",
        "The sha256 of the files that produced each section, read from those used: the FMU, "
        "the ARX model and the weather and occupancy files our FMU was built from (which it "
        "records in itself; another FMU's are its own), and the commit of the code that "
        "recorded the section (sections can come from different commits: the study, for "
        "one, is run apart).",
        "",
        *_sections_table(numbers),
        "",
        "## The paper's constant β and the √t variant",
        "",
        *_variant_table(numbers),
        "",
        "## The paper's Fig. 3",
        "",
        FIG3_NOTE,
        "",
        "## The artifact's own study (not the paper's)",
        "",
        *_study_lines(numbers),
        "",
        "## The bands CI holds the numbers to",
        "",
        *_bands_table(numbers, quick),
    ]
    extra = [(s, k, v) for s, d in numbers.items() if isinstance(d, dict) for k, v in d.items()
             if isinstance(v, int | float) and not isinstance(v, bool)
             and not any(b.section == s and b.key == k for b in BANDS)
             and s not in ("run", "study")]  # fmt: skip
    if extra:
        lines += ["", "Other recorded numbers:", "", "| number | ours |", "|---|---|"]
        lines += [f"| `{s}.{k}` | {v:.4g} |" for s, k, v in extra]
    timing = run.get("notebook_seconds", {})
    if timing:
        lines += ["", "Wall time per notebook: " + ", ".join(f"{k} {v:.0f} s" for k, v in
                                                             timing.items())]  # fmt: skip
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(lines) + "\n")
    return p
