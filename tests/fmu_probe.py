"""Child process of tests/test_emulator_robustness.py: drives the emulator FMU through fmpy.

It runs in its own process so that a crash of the FMU (a segfault in C) shows up as a
failed exit status of this script instead of killing pytest. Each result is one line
``RESULT <json>`` on stdout, printed (and flushed) as soon as it is known; the FMU's own log
messages are printed by fmpy's default logger as ``[ERROR] ...`` lines in between.

Usage::

    python fmu_probe.py run UNZIPPED_FMU_DIR...   # instantiate and run a day in each
    python fmu_probe.py state UNZIPPED_FMU_DIR    # corrupt serialized states word by word
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import sys

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

DAY = 86400.0
STEP = 900.0
START = 35 * DAY


def report(**kw: object) -> None:
    """One result line for the parent test."""
    print("RESULT " + json.dumps(kw), flush=True)


def open_fmu(d: str) -> tuple[FMU2Slave, dict[str, int], list[int]]:
    """An instantiated FMU unzipped in ``d``; its value references; the outputs' references."""
    md = read_model_description(d)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="probe")  # fmt: skip
    s.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]  # fmt: skip
    return s, vr, outs


def run_steps(s: FMU2Slave, vr: dict[str, int], outs: list[int], t: float, n: int) -> str:
    """``n`` steps from ``t`` with the valve override on every other step; sha256 of every
    output of every step (so equal digests mean bit-identical results)."""
    h = hashlib.sha256()
    for k in range(n):
        s.setReal([vr["oveValRad_u"]], [(k % 7) / 6.0])
        s.setBoolean([vr["oveValRad_activate"]], [k % 2 == 0])
        s.doStep(t, STEP)
        t += STEP
        y = s.getReal(outs)
        if not all(math.isfinite(v) for v in y):
            raise RuntimeError(f"non-finite output at t = {t}")
        h.update(struct.pack(f"<{len(y)}d", *y))
    return h.hexdigest()


def cmd_run(dirs: list[str]) -> None:
    """Instantiate the FMU of each folder and run a day from day 35."""
    for d in dirs:
        print(f"BEGIN {d}", flush=True)
        try:
            s, vr, outs = open_fmu(d)
        except Exception as e:  # fmpy raises a bare Exception when instantiation fails
            report(dir=d, ok=False, stage="instantiate", error=str(e))
            continue
        try:
            s.setupExperiment(startTime=START)
            s.enterInitializationMode()
            s.exitInitializationMode()
            digest = run_steps(s, vr, outs, START, 96)
            report(dir=d, ok=True, digest=digest)
        except (FMICallException, RuntimeError) as e:
            report(dir=d, ok=False, stage="run", error=str(e))
        finally:
            s.terminate()
            s.freeInstance()


def cmd_state(d: str) -> None:
    """Serialize a state, then deserialize copies with one 8-byte word overwritten (every
    word, three patterns each); an accepted copy is restored and stepped. Finally the
    original bytes must still restore a state that reproduces the reference run exactly."""
    s, vr, outs = open_fmu(d)
    s.setupExperiment(startTime=START)
    s.enterInitializationMode()
    s.exitInitializationMode()
    run_steps(s, vr, outs, START, 48)
    t0 = START + 48 * STEP
    st = s.getFMUstate()
    good = s.serializeFMUstate(st)
    ref = run_steps(s, vr, outs, t0, 8)
    patterns = (b"\xff" * 8, struct.pack("<d", math.nan), struct.pack("<q", 2**31 - 1))
    accepted, refused = [], 0
    for off in range(0, len(good) - 7, 8):
        for pat in patterns:
            bad = good[:off] + pat + good[off + 8 :]
            if bad == good:
                continue
            try:
                st2 = s.deSerializeFMUstate(bad)
            except FMICallException:
                refused += 1
                continue
            accepted.append(off)
            print(f"accepted a state corrupted at byte {off}", flush=True)
            try:
                s.setFMUstate(st2)
                run_steps(s, vr, outs, t0, 2)
            except (FMICallException, RuntimeError):
                pass
            s.freeFMUstate(st2)
    st3 = s.deSerializeFMUstate(good)
    s.setFMUstate(st3)
    again = run_steps(s, vr, outs, t0, 8)
    report(size=len(good), refused=refused, accepted=accepted, same_after=again == ref)
    s.freeFMUstate(st3)
    s.freeFMUstate(st)
    s.terminate()
    s.freeInstance()


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "run":
        cmd_run(sys.argv[2:])
    elif len(sys.argv) == 3 and sys.argv[1] == "state":
        cmd_state(sys.argv[2])
    else:
        sys.exit(__doc__)
