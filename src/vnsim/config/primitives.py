"""The building blocks of every schema: a strict model, finite numbers; the size limits are :mod:`vnsim.limits`'s."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from vnsim.limits import MAX_ARRAY, MAX_DEPTH, MAX_FILE_BYTES, MAX_RUNS, MAX_STAB_POINTS, MAX_STEPS  # noqa: F401


class Strict(BaseModel):
    """A table: unknown keys, values of another type (no coercion) and later edits are refused."""


    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
