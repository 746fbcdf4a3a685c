"""The size limits of every input (README "Limits"), in a module of their own.

:mod:`vnsim.config` validates against them (and re-exports them); the command line's options
(``--runs``) are bounded by them without importing the configuration's schemas, so that
``vnsim --help`` does not load pydantic (tests/test_startup.py).
"""

#: The grid is stored per step (envelopes, sample paths): refuse absurd lengths early.
MAX_STEPS = 10**8
#: Paths per trigger: 1e9 is days of compute on a cluster; more is a typo (e.g. ``--runs 10**30``).
MAX_RUNS = 10**9
#: Bounds on any input document (scenario and sweep files, dicts given to the API), README
#: "Limits": bytes of a file, levels of nesting (tables and arrays), entries of one array,
#: entries of ``[stability] tau`` and ``eps`` (each is a column of every summary).
MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_ARRAY = 10_000
MAX_STAB_POINTS = 1000
