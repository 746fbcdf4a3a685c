"""Reading scenario files: TOML within the limits, and the bundled scenarios by name."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from vnsim.config.errors import ConfigError, did_you_mean
from vnsim.config.primitives import MAX_ARRAY, MAX_DEPTH, MAX_FILE_BYTES
from vnsim.safeio import NotRegular, TooLarge, path_kind, read_capped


def check_limits(doc, source: str = "<scenario>") -> None:
    """Refuse a document nested deeper than :data:`MAX_DEPTH` or with an array longer than
    :data:`MAX_ARRAY` (:class:`ConfigError`, one line naming where); walks without recursion."""
    stack = [(doc, "", 0)]
    while stack:
        v, where, depth = stack.pop()
        if isinstance(v, dict):
            items = [(f"{where}.{k}" if where else str(k), x) for k, x in v.items()]
        elif isinstance(v, (list, tuple)):
            if len(v) > MAX_ARRAY:
                raise ConfigError(f"{source}: {where or '(top level)'}: {len(v)} entries; "
                                  f"at most {MAX_ARRAY} allowed")
            items = [(f"{where}[{i}]", x) for i, x in enumerate(v)]
        else:
            continue
        if depth >= MAX_DEPTH:
            raise ConfigError(f"{source}: {where or '(top level)'}: nested deeper than {MAX_DEPTH} levels "
                              f"(tables and arrays); at most {MAX_DEPTH} allowed")
        stack.extend((x, w, depth + 1) for w, x in items)


def parse_toml_text(path, read) -> dict:
    """``tomllib`` on the text ``read()`` gives, within the limits (file size, nesting, array length).

    ``read`` is called only when the file at ``path`` is at most :data:`MAX_FILE_BYTES`; every
    problem is one :class:`ConfigError` line (``RecursionError`` of a deep file included).
    """
    if "\0" in str(path):  # no file system takes it (os.stat would raise ValueError)
        raise ConfigError(f"{str(path)!r}: a file name may not contain a NUL character")
    what = path_kind(path)  # a device or FIFO says 0 bytes and never ends (or blocks): refused unread
    if what is not None:
        raise ConfigError(f"cannot read {str(path)!r}: {what}, not a regular file (a scenario or sweep file must be one)")
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # read() reports it
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: {size} bytes; a scenario or sweep file may have at most "
                          f"{MAX_FILE_BYTES} bytes")
    text = read()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested deeper than {MAX_DEPTH} levels (tables and arrays); "
                          f"at most {MAX_DEPTH} allowed") from None
    check_limits(data, str(path))
    return data


def bundled_names() -> list[str]:
    """The names of the bundled scenarios (``paper/states``), as ``vnsim run`` accepts them."""
    return [str(p.relative_to(bundled_dir()).with_suffix("")) for p in bundled_scenarios()]


def read_toml(path: str | Path, with_text: bool = False):
    """The parsed TOML document of a scenario file, not yet validated (:class:`ConfigError` if unreadable).

    With ``with_text``, ``(document, text)``. A name that is neither a file nor a bundled
    scenario gets the closest bundled name (difflib) and a pointer to ``vnsim scenarios``.
    """
    path = Path(path)
    box: dict = {}

    def read():
        try:
            # at most MAX_FILE_BYTES, whatever stat said; a byte-order mark (Windows editors) is not TOML
            box["text"] = read_capped(path, MAX_FILE_BYTES).decode("utf-8-sig")
        except (NotRegular, TooLarge) as exc:
            raise ConfigError(f"{path}: {exc}; a scenario or sweep file must be a regular file of at most "
                              f"{MAX_FILE_BYTES} bytes") from None
        except FileNotFoundError:
            hint = did_you_mean(str(path).removesuffix(".toml"), bundled_names())
            raise ConfigError(f"cannot read scenario file {str(path)!r}: no such file, and no bundled scenario of "
                              f"that name{hint} ('vnsim scenarios' lists the bundled names)") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read scenario file {str(path)!r}: "
                              f"{exc.strerror if isinstance(exc, OSError) else exc}") from None
        return box["text"]

    data = parse_toml_text(path, read)  # within the limits: file size, nesting, array lengths
    return (data, box.get("text")) if with_text else data



def bundled_dir() -> Path:
    """Folder of the bundled scenarios: inside the installed wheel, or ``scenarios/`` of a source checkout."""
    package = Path(__file__).resolve().parents[1]  # vnsim/ (this file is vnsim/config/files.py)
    installed = package / "_bundled_scenarios"
    if installed.is_dir():
        return installed
    return package.parents[1] / "scenarios"  # src/vnsim -> the checkout


def bundled_scenarios() -> list[Path]:
    """Every bundled scenario file, sorted."""
    return sorted(bundled_dir().rglob("*.toml"))


def resolve_scenario(arg: str | Path) -> Path:
    """A path as given if it exists, else a bundled scenario by name (``paper/states`` or ``paper/states.toml``)."""
    p = Path(arg)
    if p.exists():
        return p
    name = str(arg).removesuffix(".toml")
    cand = bundled_dir() / f"{name}.toml"
    if cand.exists():
        return cand
    return p  # reading it gives the clear "cannot read" error
