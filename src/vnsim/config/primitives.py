"""The building blocks of every schema: a strict model, finite numbers, the size limits (README "Limits")."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


class Strict(BaseModel):
    """A table: unknown keys, values of another type (no coercion) and later edits are refused."""


    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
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
