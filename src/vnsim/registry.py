"""The one registry of block kinds a scenario file can name: vehicle models, channels, triggers.

Each kind is its TOML tag (``[vehicle] model = "alpha-L"``, ``[channel] model =
"gilbert-elliott"``, ``[[trigger]] kind = "self"``), the pydantic schema of its
table, the block class it builds and a one-line description. The registry is a
container: it imports no kind. The shipped kinds (:mod:`vnsim.config.kinds`) come
through vnsim's own entry point, loaded before any plugin's; :mod:`vnsim.config`
builds its discriminated unions and its error messages from here *when it validates*
(so a kind registered later is accepted by every file read after); ``vnsim scenarios
--kinds`` lists them.

Adding a kind from outside the package (docs/architecture.md has a worked example):
write the block, a schema (a :class:`vnsim.config.Strict` subclass whose tag field is a
``Literal`` of the tag and whose ``build`` returns the block) and call
:func:`register_model`, :func:`register_channel` or :func:`register_trigger` (also
``vnsim.register_*``), from Python or from an entry point of the group
:data:`ENTRY_POINT_GROUP` (``[project.entry-points."vnsim.blocks"]``), which is loaded
lazily, once, at the first read of the registry.

Versions (as Gymnasium's ids): a tag is ``NAME`` or ``NAME-vN``. ``NAME`` alone is
version 0, so ``alpha-L`` and ``alpha-L-v0`` are one kind, and a file may spell it
either way (the validated config records the tag as registered). A published tag keeps
its meaning forever (results and files name it): a change of a kind's meaning is a new
version, ``NAME-v1``, registered beside the old one.
"""

from __future__ import annotations

import contextlib
import re
import typing
import warnings
from dataclasses import dataclass

#: Family -> (the scenario table that names it, the key that holds the tag).
FAMILIES = {"model": ("vehicle", "model"), "channel": ("channel", "model"), "trigger": ("trigger", "kind")}
#: The entry point group of plugins: each entry point is a callable (called with no arguments) or a
#: module (imported) that registers its kinds.
ENTRY_POINT_GROUP = "vnsim.blocks"
#: The distribution whose entry point in :data:`ENTRY_POINT_GROUP` registers the shipped kinds (loaded first).
OWN_DISTRIBUTION = "vnsim"

#: A tag: letters, digits, ``_``, ``.`` and ``-``, starting with a letter; ``-vN`` at the end is a version.
_TAG = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")
_VERSIONED = re.compile(r"(?P<name>.+)-v(?P<version>0|[1-9][0-9]*)")


class PluginWarning(UserWarning):
    """A plugin of :data:`ENTRY_POINT_GROUP` failed to load (its kinds are missing; the others work)."""


def split_tag(tag: str) -> tuple[str, int]:
    """``(name, version)`` of a tag: ``"scalar-v2"`` -> ``("scalar", 2)``, ``"alpha-L"`` -> ``("alpha-L", 0)``."""
    m = _VERSIONED.fullmatch(tag)
    return (m["name"], int(m["version"])) if m else (tag, 0)


def canonical(tag: str) -> str:
    """The tag with its version written out: ``"alpha-L"`` -> ``"alpha-L-v0"``."""
    name, version = split_tag(tag)
    return f"{name}-v{version}"


@dataclass(frozen=True)
class Kind:
    """One registered kind.

    Attributes
    ----------
    family : ``"model"``, ``"channel"`` or ``"trigger"``
    tag : the value of the tag key in the TOML table, as registered (the schema's ``Literal``)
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

    @property
    def id(self) -> str:
        """The tag with its version written out (``alpha-L-v0``): what identifies the kind."""
        return canonical(self.tag)

    @property
    def version(self) -> int:
        return split_tag(self.tag)[1]


#: family -> canonical id -> kind (registration order)
_KINDS: dict[str, dict[str, Kind]] = {f: {} for f in FAMILIES}
#: bumped at every change of the registry: :mod:`vnsim.config` rebuilds its unions when it moves
_GENERATION = [0]
#: entry points tried: (name, value) -> None (loaded) or the one-line error
_PLUGINS: dict[tuple[str, str], str | None] = {}
_STATE = {"shipped": False, "plugins": False}


def _tag_of(family: str, schema: type) -> str:
    key = FAMILIES[family][1]
    fields = getattr(schema, "model_fields", None)
    if not isinstance(fields, dict):
        raise TypeError(f"{getattr(schema, '__name__', schema)!r}: a {family} schema must be a pydantic model "
                        "(subclass vnsim.config.Strict)")
    field = fields.get(key)
    args = typing.get_args(field.annotation) if field is not None else ()
    if field is None or typing.get_origin(field.annotation) is not typing.Literal or len(args) != 1:
        raise TypeError(f"{schema.__name__}: a {family} schema needs a field {key}: Literal['<tag>']")
    return args[0]


def register(family: str, schema: type, block: type, description: str | None = None, tag: str | None = None) -> Kind:
    """Register a kind; its tag is the ``Literal`` of the schema's tag field (``tag``, if given, must name the same
    kind: ``"x"`` and ``"x-v0"`` are one). Registering the same kind again is a no-op; another schema or block
    for a registered tag is a ``ValueError`` (a published tag keeps its meaning: register ``NAME-v1``)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; families: {', '.join(FAMILIES)}")
    literal = _tag_of(family, schema)
    if not isinstance(literal, str) or not _TAG.fullmatch(literal) or re.search(r"-v0[0-9]", literal):
        raise ValueError(f"{schema.__name__}: tag {literal!r} is not a valid tag (letters, digits, '_', '.', '-', "
                         "starting with a letter; an optional version '-vN' at the end, no leading zeros)")
    if tag is not None and canonical(tag) != canonical(literal):
        raise ValueError(f"tag {tag!r} and the schema's {FAMILIES[family][1]}: Literal[{literal!r}] "
                         f"({schema.__name__}) name different kinds")
    if description is None:
        description = ((block.__doc__ or "").strip().splitlines() or [""])[0]
    description = " ".join(description.split())  # one line
    ident = canonical(literal)
    old = _KINDS[family].get(ident)
    if old is not None:
        if (old.schema, old.block) != (schema, block):
            raise ValueError(f"{family} {literal!r} is already registered ({old.schema.__name__} -> "
                             f"{old.block.__name__}, tag {old.tag!r}); a published tag keeps its meaning: "
                             f"register a new version, e.g. {split_tag(literal)[0] + '-v' + str(old.version + 1)!r}")
        return old
    if not callable(getattr(schema, "build", None)):
        raise TypeError(f"{schema.__name__}: a {family} schema needs a method build() that returns the block")
    if not isinstance(block, type):
        raise TypeError(f"block: must be the block's class, got {type(block).__name__} {block!r:.60}")
    kind = Kind(family, literal, schema, block, description)
    _KINDS[family][ident] = kind
    _GENERATION[0] += 1
    return kind


def _own(ep) -> bool:
    """Whether the entry point ``ep`` is vnsim's own (the shipped kinds), not a plugin's."""
    dist = getattr(ep, "dist", None)
    return dist is not None and re.sub(r"[-_.]+", "-", dist.name).lower() == OWN_DISTRIBUTION


def _ensure() -> None:
    """The shipped kinds first (so no plugin can take their tags), then the plugins, once.

    The shipped kinds come through vnsim's own entry point of :data:`ENTRY_POINT_GROUP` (its
    ``pyproject.toml``), so this container imports no configuration: ``vnsim.config`` is above it.
    """
    if not _STATE["shipped"]:
        _STATE["shipped"] = True
        from importlib import metadata

        own = [ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if _own(ep)]
        if not own:
            _STATE["shipped"] = False
            raise ImportError("vnsim's own kinds are registered through its entry point of "
                              f"{ENTRY_POINT_GROUP!r}, which the installed metadata lacks: reinstall vnsim "
                              "(pip install -e .)")
        own[0].load()()  # several copies of the metadata on sys.path name one function
    if not _STATE["plugins"]:
        load_plugins()


def load_plugins(force: bool = False) -> dict[str, str | None]:
    """Load the entry points of :data:`ENTRY_POINT_GROUP` not tried yet (the first read of the registry does it).

    Each is loaded once per process; a plugin that fails (import error, a conflicting tag, …)
    gives a :class:`PluginWarning` naming it and its error, and its kinds are missing; the
    message for an unknown tag names the plugins that failed. ``force`` looks for entry points
    again (ones installed, or put on ``sys.path``, since). Returns ``{entry point: None | error}``
    for every entry point tried so far.
    """
    if _STATE["plugins"] and not force:
        return {n: e for (n, _), e in _PLUGINS.items()}
    _STATE["plugins"] = True  # before loading: a plugin that reads the registry must not load itself again
    if not _STATE["shipped"]:
        _ensure()
    from importlib import metadata

    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        key = (ep.name, ep.value)
        if key in _PLUGINS or _own(ep):  # vnsim's own: loaded first, by _ensure
            continue
        try:
            obj = ep.load()
            if callable(obj):
                obj()
            _PLUGINS[key] = None
        except Exception as exc:  # noqa: BLE001 (a plugin's failure is reported, never fatal to the rest)
            dist = getattr(getattr(ep, "dist", None), "name", None)
            where = f"{ep.value}" + (f", distribution {dist}" if dist else "")
            msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
            _PLUGINS[key] = msg
            warnings.warn(f"vnsim plugin {ep.name!r} ({where}) failed to load, its kinds are missing: {msg}",
                          PluginWarning, stacklevel=2)
    return {n: e for (n, _), e in _PLUGINS.items()}


def plugin_failures() -> str:
    """``"; plugin(s) that failed to load: 'x' (Error: ...)"`` for the unknown-tag messages, or ``""``."""
    bad = [f"{n!r} ({e})" for (n, _), e in _PLUGINS.items() if e]
    return f"; plugin(s) that failed to load: {', '.join(bad)}" if bad else ""


def generation() -> int:
    """A number that changes whenever the registry does (:mod:`vnsim.config` caches its unions by it)."""
    _ensure()
    return _GENERATION[0]


def kinds(family: str | None = None) -> tuple[Kind, ...]:
    """Registered kinds of one family (in registration order), or of every family."""
    _ensure()
    fams = FAMILIES if family is None else (family,)
    return tuple(k for f in fams for k in _KINDS[f].values())


def tags(family: str) -> tuple[str, ...]:
    """The tags of one family as registered, e.g. ``("alpha-L", "unicycles", "linear", "platoon")`` for ``"model"``."""
    _ensure()
    return tuple(k.tag for k in _KINDS[family].values())


def all_tags() -> frozenset[str]:
    """Every registered tag of every family, in both spellings of version 0 (``x`` and ``x-v0``)."""
    _ensure()
    return frozenset(s for f in FAMILIES for k in _KINDS[f].values() for s in (k.tag, k.id))


def resolve(family: str, tag) -> Kind | None:
    """The kind ``tag`` names in ``family`` (either spelling of a version: ``x`` is ``x-v0``), or None."""
    _ensure()
    if not isinstance(tag, str):
        return None
    return _KINDS[family].get(canonical(tag))


def get(family: str, tag: str) -> Kind:
    """The kind of ``family`` with ``tag`` (``KeyError`` naming the allowed tags)."""
    kind = resolve(family, tag)
    if kind is None:
        raise KeyError(f"unknown {family} {tag!r}; allowed: {', '.join(map(repr, tags(family)))}"
                       + plugin_failures())
    return kind


def family_of_table(table: str) -> str | None:
    """The family a scenario table names (``"vehicle"`` -> ``"model"``), or None."""
    return next((f for f, (t, _) in FAMILIES.items() if t == table), None)


def union(family: str):
    """The pydantic discriminated union of the family's schemas, for a field of the scenario config."""
    from pydantic import Field

    schemas = tuple(k.schema for k in kinds(family))
    if not schemas:
        raise ValueError(f"no {family} kinds registered")
    return typing.Annotated[typing.Union[schemas], Field(discriminator=FAMILIES[family][1])]


@contextlib.contextmanager
def temporary():
    """Registrations inside the ``with`` block are undone at its end (for tests: a kind registered by one
    test must not reach the others, nor the lists of every registered block they parametrize over)."""
    _ensure()
    saved = {f: dict(d) for f, d in _KINDS.items()}
    plugins = dict(_PLUGINS)
    try:
        yield
    finally:
        for f in FAMILIES:
            _KINDS[f] = saved[f]
        _PLUGINS.clear()
        _PLUGINS.update(plugins)
        _GENERATION[0] += 1


# --- the public registration functions (``vnsim.register_*``) -------------------------------------------
def register_model(tag: str, schema: type, block: type, description: str | None = None) -> Kind:
    """Make ``[vehicle] model = "<tag>"`` build ``block`` through ``schema`` (see :func:`register`).

    ``block`` follows the rules of :mod:`vnsim.dynamics.base`; :func:`vnsim.check_model` checks them.
    """
    _ensure()
    return register("model", schema, block, description, tag=tag)


def register_channel(tag: str, schema: type, block: type, description: str | None = None) -> Kind:
    """Make ``[channel] model = "<tag>"`` build ``block`` through ``schema`` (see :func:`register`).

    ``block`` follows the rules of :mod:`vnsim.channel.base`; :func:`vnsim.check_channel` checks them.
    """
    _ensure()
    return register("channel", schema, block, description, tag=tag)


def register_trigger(tag: str, schema: type, block: type, description: str | None = None) -> Kind:
    """Make ``[[trigger]] kind = "<tag>"`` build ``block`` through ``schema`` (see :func:`register`).

    ``block`` follows the rules of :mod:`vnsim.triggers.base`; :func:`vnsim.check_trigger` checks them.
    """
    _ensure()
    return register("trigger", schema, block, description, tag=tag)
