"""The sanitizer harness of our emulator (``tests/emulator_harness.c``): a C program that drives
the FMU's functions directly, for runs under AddressSanitizer and UndefinedBehaviorSanitizer,
and a fuzzer of resource CSVs and serialised states."""

from __future__ import annotations

from pathlib import Path

from cpbo_lite.emulator import build

SOURCE: Path = Path(__file__).resolve().parent / "emulator_harness.c"


def build_harness(dest: str | Path, *, sanitize: bool = True) -> Path:
    """Compile :data:`SOURCE` with the model sources into an executable in ``dest``.

    With ``sanitize`` it is built under AddressSanitizer and UndefinedBehaviorSanitizer
    (``-fsanitize=address,undefined``, ``-O1 -g``). Run it as ``harness RESOURCES_DIR DAYS``
    or ``harness fuzz RESOURCES_DIR SEED MIN_ITERATIONS SECONDS``.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    guid = build.guid_from_digest(build.source_digest())
    (dest / "variables.h").write_text(build.variables_header(guid))
    flags = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
             "-fno-sanitize-recover=all") if sanitize else ()  # fmt: skip
    sources = (*(build.HERE / s for s in build.C_SOURCES), SOURCE)
    return build.compile_library(dest / "harness", dest, shared=False, extra_flags=flags,
                                 sources=sources)  # fmt: skip
