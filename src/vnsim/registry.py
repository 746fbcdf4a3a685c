"""The one registry of block kinds a scenario file can name: vehicle models, channels, triggers.

Each kind is its TOML tag (``[vehicle] model = "alpha-L"``, ``[channel] model =
"gilbert-elliott"``, ``[[trigger]] kind = "self"``), the pydantic schema of its
table, the block class it builds and a one-line description. :mod:`vnsim.config`
registers the shipped kinds and builds its discriminated unions and its error
messages from here; ``vnsim scenarios --kinds`` lists them.

Adding a kind: write the block, write a schema class in :mod:`vnsim.config`
whose tag field is a ``Literal`` of the new tag and whose ``build`` returns the
block, and :func:`register` it there. A tag, once published, keeps its meaning
(a published id keeps its meaning forever: results and files name it; add a new one).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

#: Family -> (the scenario table that names it, the key that holds the tag).
FAMILIES = {"model": ("vehicle", "model"), "channel": ("channel", "model"), "trigger": ("trigger", "kind")}


@dataclass(frozen=True)
class Kind:
    """One registered kind.

    Attributes
    ----------
    family : ``"model"``, ``"channel"`` or ``"trigger"``
    tag : the value of the tag key in the TOML table
    schema : pydantic model of the table (validates it, ``build`` makes the block)
    block : the block class it builds
    description : one line, shown by ``vnsim scenarios --kinds``
    """

    family: str
    tag: str
    schema: type
    block: type
    description: str

    @property
    def table(self) -> str:
        """The scenario table that names this kind (``vehicle``, ``channel``, ``trigger``)."""
        return FAMILIES[self.family][0]

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys its table accepts besides the tag (and, for triggers, ``name``)."""
        skip = {FAMILIES[self.family][1], "name"}
        return tuple(k for k in self.schema.model_fields if k not in skip)


_KINDS: dict[str, dict[str, Kind]] = {f: {} for f in FAMILIES}


def _tag_of(family: str, schema: type) -> str:
    key = FAMILIES[family][1]
    field = schema.model_fields.get(key)
    args = typing.get_args(field.annotation) if field is not None else ()
    if field is None or typing.get_origin(field.annotation) is not typing.Literal or len(args) != 1:
        raise TypeError(f"{schema.__name__}: a {family} schema needs a field {key}: Literal['<tag>']")
    return args[0]


def register(family: str, schema: type, block: type, description: str) -> Kind:
    """Register a kind; its tag is the ``Literal`` of the schema's tag field (one source for the tag)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; families: {', '.join(FAMILIES)}")
    tag = _tag_of(family, schema)
    old = _KINDS[family].get(tag)
    if old is not None and (old.schema, old.block) != (schema, block):
        raise ValueError(f"{family} {tag!r} is already registered ({old.schema.__name__} -> {old.block.__name__})")
    kind = Kind(family, tag, schema, block, description)
    _KINDS[family][tag] = kind
    return kind


def kinds(family: str | None = None) -> tuple[Kind, ...]:
    """Registered kinds of one family (in registration order), or of every family."""
    fams = FAMILIES if family is None else (family,)
    return tuple(k for f in fams for k in _KINDS[f].values())


def tags(family: str) -> tuple[str, ...]:
    """The tags of one family, e.g. ``("alpha-L", "unicycles", "linear")`` for ``"model"``."""
    return tuple(_KINDS[family])


def all_tags() -> frozenset[str]:
    """Every registered tag, of every family."""
    return frozenset(t for f in FAMILIES for t in _KINDS[f])


def get(family: str, tag: str) -> Kind:
    """The kind of ``family`` with ``tag`` (``KeyError`` naming the allowed tags)."""
    try:
        return _KINDS[family][tag]
    except KeyError:
        raise KeyError(f"unknown {family} {tag!r}; allowed: {', '.join(map(repr, tags(family)))}") from None


def family_of_table(table: str) -> str | None:
    """The family a scenario table names (``"vehicle"`` -> ``"model"``), or None."""
    return next((f for f, (t, _) in FAMILIES.items() if t == table), None)


def union(family: str):
    """The pydantic discriminated union of the family's schemas, for a field of the scenario config."""
    from pydantic import Field

    schemas = tuple(k.schema for k in _KINDS[family].values())
    if not schemas:
        raise ValueError(f"no {family} kinds registered")
    return typing.Annotated[typing.Union[schemas], Field(discriminator=FAMILIES[family][1])]
