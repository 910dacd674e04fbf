"""Our own FMI 2.0 co-simulation FMU of BOPTEST's ``singlezone_commercial_hydronic``.

C sources (``tables.c``, ``physics.c``, ``fmi2.c``), the variable list (:mod:`.variables`) and
the build step (:mod:`.build`, ``python -m cpbo_lite.emulator.build``). The model is described
in ``README.md`` in this folder.
"""
