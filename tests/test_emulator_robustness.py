"""The FMU against bad files: resource CSVs and serialized states read from disk.

Every probe runs the FMU in a child process (``fmu_probe.py``), so that a crash in C is a
failed test with its exit status rather than a dead pytest. A resource CSV is either read
exactly as the original (any line ending, a byte-order mark, blank lines, no final newline:
bit-identical results) or refused by ``fmi2Instantiate`` with a logged message naming the
file, the line and the column. A corrupted serialized state is refused with ``fmi2Error``.
The sanitizer harness (``tests/emulator_harness.c``) fuzzes both under AddressSanitizer and UBSan.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from emulator_harness import build_harness
from fmpy import extract

from cpbo_lite.inputs import WEATHER_COLUMNS

PROBE = Path(__file__).with_name("fmu_probe.py")
Mutation = Callable[[bytes], bytes]


@pytest.fixture(scope="module")
def unzipped(emulator_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMU, extracted once."""
    d = tmp_path_factory.mktemp("fmu") / "base"
    extract(str(emulator_fmu), str(d))
    return d


def variant(base: Path, dest: Path, file: str, change: Mutation | None) -> Path:
    """A copy of the unzipped FMU ``base`` at ``dest`` whose ``resources/<file>`` is
    ``change(original bytes)`` (``change=None``: the file is removed and ``dest`` gets a
    directory of that name instead). Everything else is symlinked."""
    dest.mkdir(parents=True)
    for p in base.iterdir():
        if p.name != "resources":
            (dest / p.name).symlink_to(p)
    (dest / "resources").mkdir()
    for p in (base / "resources").iterdir():
        if p.name != file:
            (dest / "resources" / p.name).symlink_to(p)
    target = dest / "resources" / file
    if change is None:
        target.mkdir()
    else:
        target.write_bytes(change((base / "resources" / file).read_bytes()))
    return dest


def probe(*args: str, timeout: float = 300) -> tuple[list[dict], dict[str, list[str]], str]:
    """Run fmu_probe.py; (results, log lines per folder, stdout). Fails the test if the
    child crashed or exited with an error, naming the folder it was working on."""
    r = subprocess.run([sys.executable, str(PROBE), *args], capture_output=True, text=True,
                       timeout=timeout)  # fmt: skip
    results, logs, current = [], {}, None
    for line in r.stdout.splitlines():
        if line.startswith("BEGIN "):
            current = line[6:]
            logs[current] = []
        elif line.startswith("RESULT "):
            results.append(json.loads(line[7:]))
        elif current is not None:
            logs[current].append(line)
    assert r.returncode == 0, (
        f"the FMU probe died with exit status {r.returncode} (negative: killed by that "
        f"signal) while working on {current}:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    )
    return results, logs, r.stdout


# ---------------------------------------------------------------------------------------
# resource CSVs that mean the same as the original
# ---------------------------------------------------------------------------------------
def _lines(b: bytes) -> list[bytes]:
    return b.rstrip(b"\n").split(b"\n")


def _mixed(b: bytes) -> bytes:
    ends = (b"\r\n", b"\r", b"\n")
    return b"".join(ln + ends[i % 3] for i, ln in enumerate(_lines(b)))


def _blank(b: bytes) -> bytes:
    ls = _lines(b)
    out = [b"", ls[0], b"", b"  \t"]
    for i, ln in enumerate(ls[1:]):
        out.append(ln)
        if i % 1000 == 0:
            out += [b"", b" "]
    return b"\n".join(out + [b"", b"", b""])


def _spaces(b: bytes) -> bytes:
    ls = _lines(b)
    return b"\n".join([ls[0], *(b" " + ln.replace(b",", b" ,\t") + b" " for ln in ls[1:])]) + b"\n"


SAME: dict[str, Mutation] = {
    "lf": lambda b: b,
    "crlf": lambda b: b.replace(b"\n", b"\r\n"),
    "cr": lambda b: b.replace(b"\n", b"\r"),
    "lf_header_cr_rows": lambda b: b.replace(b"\n", b"\r").replace(b"\r", b"\n", 1),
    "mixed_endings": _mixed,
    "bom": lambda b: b"\xef\xbb\xbf" + b,
    "no_final_newline": lambda b: b.rstrip(b"\n"),
    "cr_no_final_newline": lambda b: b.rstrip(b"\n").replace(b"\n", b"\r"),
    "blank_and_whitespace_lines": _blank,
    "spaces_around_fields": _spaces,
    "bom_crlf_blank": lambda b: b"\xef\xbb\xbf" + _blank(b).replace(b"\n", b"\r\n"),
}
SAME_FILES = ("weather.csv", "occupancy.csv")


@pytest.fixture(scope="module")
def same_runs(unzipped: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    root = tmp_path_factory.mktemp("same")
    dirs = {f"{f}:{k}": variant(unzipped, root / f"{f}_{k}", f, m)
            for f in SAME_FILES for k, m in SAME.items()}  # fmt: skip
    results, _, _ = probe("run", str(unzipped), *map(str, dirs.values()))
    by_dir = {r["dir"]: r for r in results}
    out = {k: by_dir[str(d)] for k, d in dirs.items()}
    out["original"] = by_dir[str(unzipped)]
    return out


@pytest.mark.parametrize("file", SAME_FILES)
@pytest.mark.parametrize("kind", list(SAME))
def test_line_endings_bom_and_blank_lines_give_bit_identical_results(
    same_runs: dict[str, dict], file: str, kind: str
) -> None:
    ref, got = same_runs["original"], same_runs[f"{file}:{kind}"]
    assert ref["ok"], ref
    assert got["ok"], f"{file} with {kind} was refused: {got}"
    assert got["digest"] == ref["digest"], f"{file} with {kind}: results differ"


# ---------------------------------------------------------------------------------------
# resource CSVs that must be refused, with a message naming the line and column
# ---------------------------------------------------------------------------------------
def _index(header: bytes, col: int | str) -> int:
    """The field index of column ``col``: an index (0 = time) or a name of the header line."""
    return col if isinstance(col, int) else header.split(b",").index(col.encode())


def _set_field(line_no: int, col: int | str, text: bytes) -> Mutation:
    """Replace field ``col`` (an index, 0 = time, or a column name) of 1-based line ``line_no``."""

    def f(b: bytes) -> bytes:
        ls = _lines(b)
        fields = ls[line_no - 1].split(b",")
        fields[_index(ls[0], col)] = text
        ls[line_no - 1] = b",".join(fields)
        return b"\n".join(ls) + b"\n"

    return f


def _edit_line(line_no: int, edit: Callable[[bytes], bytes]) -> Mutation:
    def f(b: bytes) -> bytes:
        ls = _lines(b)
        ls[line_no - 1] = edit(ls[line_no - 1])
        return b"\n".join(ls) + b"\n"

    return f


def _swap(a: int, c: int) -> Mutation:
    def f(b: bytes) -> bytes:
        ls = _lines(b)
        ls[a - 1], ls[c - 1] = ls[c - 1], ls[a - 1]
        return b"\n".join(ls) + b"\n"

    return f


def _scale_column(col: int | str, fn: Callable[[float], float]) -> Mutation:
    def f(b: bytes) -> bytes:
        ls = _lines(b)
        col_i = _index(ls[0], col)
        out = [ls[0]]
        for ln in ls[1:]:
            fields = ln.split(b",")
            fields[col_i] = f"{fn(float(fields[col_i])):.6f}".encode()
            out.append(b",".join(fields))
        return b"\n".join(out) + b"\n"

    return f


# weather.csv: "time" then the weather columns, by name; _N_WEA fields per row
_N_WEA = 1 + len(WEATHER_COLUMNS)
BAD: dict[str, tuple[str, Mutation | None, tuple[str, ...]]] = {
    "not_a_number": ("weather.csv", _set_field(10, "TDryBul", b"abc"),
                     ("weather.csv", "line 10", "TDryBul", "abc")),
    "trailing_garbage": ("weather.csv", _set_field(10, "TDryBul", b"280.15x"),
                         ("line 10", "TDryBul", "280.15x")),
    "empty_field": ("weather.csv", _set_field(11, "relHum", b""), ("line 11", "relHum", "empty")),
    "nan": ("weather.csv", _set_field(12, "HGloHor", b"nan"), ("line 12", "HGloHor", "finite")),
    "inf": ("occupancy.csv", _set_field(12, 1, b"-inf"),
            ("occupancy.csv", "line 12", "Occupancy[1]", "finite")),
    "extra_field": ("weather.csv", _edit_line(13, lambda ln: ln + b",1.0"),
                    ("line 13", f"{_N_WEA + 1} fields", f"{_N_WEA}")),
    "missing_field": ("weather.csv", _edit_line(14, lambda ln: ln.rsplit(b",", 1)[0]),
                      ("line 14", f"{_N_WEA - 1} fields", f"{_N_WEA}")),
    "truncated_last_line": ("weather.csv", lambda b: b.rstrip(b"\n")[:-30],
                            ("line 8761", "fields")),
    "time_not_increasing": ("weather.csv", _swap(100, 101), ("line 101", "time", "increasing")),
    "duplicate_time": ("occupancy.csv", _set_field(20, 0, b"15300.000000"),
                       ("line 20", "time", "increasing")),
    "bad_time": ("weather.csv", _set_field(30, 0, b"1e400"), ("line 30", "time")),
    "empty_file": ("weather.csv", lambda b: b"", ("weather.csv", "empty")),
    "only_blank_lines": ("weather.csv", lambda b: b"\r\n\n  \r", ("weather.csv", "empty")),
    "header_only": ("weather.csv", lambda b: b.split(b"\n", 1)[0] + b"\n",
                    ("weather.csv", "two data rows")),
    "one_row": ("occupancy.csv", lambda b: b"\n".join(_lines(b)[:2]), ("two data rows",)),
    "wrong_first_column": ("weather.csv", _edit_line(1, lambda ln: b"t" + ln[4:]),
                           ("weather.csv", "line 1", "time")),
    "no_data_column": ("weather.csv", lambda b: b"time\n0\n1\n", ("line 1", "time")),
    "empty_column_name": ("weather.csv", _edit_line(1, lambda ln: ln.replace(b"relHum", b"")),
                          ("line 1", "empty", "4")),
    "duplicate_column": ("weather.csv", _edit_line(1, lambda ln: ln.replace(b"pAtm", b"relHum")),
                         ("line 1", "relHum", "twice")),
    "missing_column": ("weather.csv", _edit_line(1, lambda ln: ln.replace(b"TDryBul", b"TAir")),
                       ("weather.csv", "TDryBul")),
    "nul_byte": ("weather.csv", lambda b: b[:5000] + b"\0" + b[5000:], ("weather.csv", "NUL")),
    "utf16": ("weather.csv", lambda b: b"\xff\xfe" + b[:2000].decode().encode("utf-16-le"),
              ("weather.csv", "line 1", "NUL")),
    "celsius_not_kelvin": ("weather.csv", _scale_column("TDryBul", lambda v: v - 273.15),
                           ("weather.csv", "TDryBul", "line 2", "[")),
    "percent_not_fraction": ("weather.csv", _scale_column("relHum", lambda v: 100 * v),
                             ("relHum", "[0, 1]")),
    "missing_value_marker": ("weather.csv", _set_field(4000, "HDirNor", b"9999"),
                             ("line 4000", "HDirNor", "9999")),
    "negative_occupancy": ("occupancy.csv", _set_field(50, 1, b"-3"),
                           ("occupancy.csv", "line 50", "Occupancy[1]")),
    "a_directory": ("weather.csv", None, ("weather.csv", "not a regular file")),
}  # fmt: skip


@pytest.fixture(scope="module")
def bad_runs(unzipped: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple]:
    root = tmp_path_factory.mktemp("bad")
    dirs = {k: variant(unzipped, root / k, f, m) for k, (f, m, _) in BAD.items()}
    missing = root / "missing"
    variant(unzipped, missing, "occupancy.csv", lambda b: b)
    (missing / "resources" / "occupancy.csv").unlink()
    dirs["missing_file"] = missing
    results, logs, _ = probe("run", *map(str, dirs.values()))
    by_dir = {r["dir"]: r for r in results}
    return {k: (by_dir[str(d)], logs[str(d)]) for k, d in dirs.items()}


@pytest.mark.parametrize("case", [*BAD, "missing_file"])
def test_bad_resource_csv_is_refused_with_a_clear_message(
    bad_runs: dict[str, tuple], case: str
) -> None:
    result, log = bad_runs[case]
    assert not result["ok"] and result["stage"] == "instantiate", result
    errors = [ln for ln in log if ln.startswith("[ERROR]")]
    assert errors, f"{case}: refused without a logged fmi2Error message: {log}"
    expected = ("occupancy.csv", "No such file") if case == "missing_file" else BAD[case][2]
    for frag in expected:
        assert any(frag in e for e in errors), f"{case}: {frag!r} not in {errors}"


# ---------------------------------------------------------------------------------------
# serialized FMU states
# ---------------------------------------------------------------------------------------
def test_corrupted_serialized_states_are_refused(unzipped: Path) -> None:
    """Every 8-byte word of a serialized state overwritten with three patterns (all ones,
    NaN, 2^31 - 1): each copy is refused with fmi2Error, and the instance still restores the
    intact bytes to a state that reproduces the reference run to the bit."""
    results, _, out = probe("state", str(unzipped))
    (r,) = results
    assert r["accepted"] == [], f"corrupted states accepted (byte offsets): {r['accepted']}"
    assert r["refused"] >= 3 * (r["size"] // 8) - 10
    assert r["same_after"], "the intact state no longer reproduces the reference run"


# ---------------------------------------------------------------------------------------
# the same paths under AddressSanitizer and UBSan
# ---------------------------------------------------------------------------------------
ASAN_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=23",
            "UBSAN_OPTIONS": "print_stacktrace=1"}  # fmt: skip
SANITIZER_REPORT = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:")


@pytest.fixture(scope="module")
def harness(tmp_path_factory: pytest.TempPathFactory) -> Path:
    try:
        return build_harness(tmp_path_factory.mktemp("asan"))
    except RuntimeError as e:
        pytest.skip(f"cannot build with -fsanitize=address here: {e}")


def run_harness(exe: Path, *args: str, timeout: float = 300) -> str:
    """Run the sanitizer harness; its stdout. Fails on any sanitizer report or exit status."""
    r = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout,
                       env={**os.environ, **ASAN_ENV})  # fmt: skip
    report = [s for s in SANITIZER_REPORT if s in r.stderr]
    assert r.returncode == 0 and not report, (
        f"harness {' '.join(args)}: exit status {r.returncode}, sanitizer reports {report}\n"
        f"{r.stdout[-2000:]}\n{r.stderr[-6000:]}"
    )
    return r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["lf_header_cr_rows", "cr", "mixed_endings", "bom_crlf_blank"])
def test_line_ending_variants_run_clean_under_sanitizers(
    harness: Path, unzipped: Path, tmp_path: Path, kind: str
) -> None:
    """Both resource CSVs rewritten with other line endings, a byte-order mark and blank
    lines: a day of the harness (state save/restore, reset) without a sanitizer report."""
    d = variant(unzipped, tmp_path / kind, "weather.csv", SAME[kind])
    occ = d / "resources" / "occupancy.csv"
    data = occ.read_bytes()
    occ.unlink()
    occ.write_bytes(SAME[kind](data))
    assert "1 days OK" in run_harness(harness, str(d / "resources"), "1")


@pytest.mark.slow
def test_fuzzed_resource_csvs_and_states_under_sanitizers(harness: Path, unzipped: Path) -> None:
    """Random mutations of the resource CSVs and of a serialized state (seeded; at least 300
    of each, more for up to 4 s), and 24 targeted corruptions of a state's fields behind a
    valid checksum: each is accepted and runs, or is refused with fmi2Error and a message;
    no sanitizer report, no leak."""
    out = run_harness(harness, "fuzz", str(unzipped / "resources"), "20240", "300", "4")
    line = out.strip().splitlines()[-1]
    n = {k: int(v) for k, v in (w.split("=") for w in line.split()[2:])}
    assert n["seed"] == 20240 and n["state_targets_refused"] == 24, line
    # both outcomes occur for both kinds of input, so neither check is vacuous
    assert n["csv_tried"] >= 300 and n["csv_accepted"] >= 20 and n["csv_refused"] >= 100, line
    assert n["state_tried"] >= 300 and n["state_accepted"] >= 10 and n["state_refused"] >= 100
    assert n["csv_accepted"] + n["csv_refused"] == n["csv_tried"], line
    assert n["state_accepted"] + n["state_refused"] == n["state_tried"], line
