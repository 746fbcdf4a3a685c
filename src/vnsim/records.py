"""Typed records of the sample paths: trajectories on the grid and transmission logs.

The engines store, per sample path, a dict ``{"path", "state", "tx", "failed",
"fail_time", "fail_reason"}`` (:attr:`vnsim.metrics.SchemeStats.samples`):
``state`` is an array ``(n_grid, n_state + n_tx + 1)`` with columns
:func:`sample_columns` and ``tx`` an array ``(k, 4)`` with columns
:data:`TX_COLUMNS`. Readers go through :class:`SamplePaths` and
:class:`Transmissions`, which select by name, so no reader depends on column
positions. Values stay in SI units and radians (unit ``"rad"``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: Columns of an engine's transmission log: time t_k (s), packets usable R_k, the box
#: half-width U(t_k^-) before the decoder's jump, and whether the measurement saturated the box.
TX_COLUMNS = ("t", "R", "U_before", "saturated")


def sample_columns(model) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and units of the columns of a sample path's ``state`` array for ``model``.

    The model's states, the decoder's estimates of the transmitted quantities
    (``<name>_hat``) and the box half-width ``U`` (in the unit of the first
    transmitted quantity).
    """
    tx_units = tuple(model.tx_units)
    K = int(getattr(model, "n_links", 1))
    U_names = ("U",) if K == 1 else tuple(f"U_{n}" for n in model.link_names())  # one box per link
    U_units = ((tx_units[0] if tx_units else ""),) if K == 1 else tuple(tx_units[o] for o in model.link_tx()[:-1])
    names = tuple(model.state_names) + tuple(f"{n}_hat" for n in model.tx_names) + U_names
    units = tuple(model.state_units) + tx_units + U_units
    return names, units


def grid_times(horizon: float, dt: float, n_rows: int) -> np.ndarray:
    """Times (s) of ``n_rows`` grid rows over ``[0, horizon]`` with step ``dt``, or every k-th step of it.

    Rows thinned by a whole stride (``state[::k]``) keep their exact grid times ``i·k·dt``.
    """
    n_steps = int(round(horizon / dt))
    if n_rows <= 1:
        return np.zeros(max(n_rows, 0))
    stride, rem = divmod(n_steps, n_rows - 1)
    if rem == 0:
        return np.arange(n_rows) * stride * dt
    return np.linspace(0.0, horizon, n_rows)


@dataclass(frozen=True)
class SamplePaths:
    """Trajectories of the sample paths of one scheme on the time grid.

    Attributes
    ----------
    path : global path indices, shape ``(P,)``
    t : time grid (s), shape ``(n_t,)``
    data : variable name -> values, shape ``(P, n_t)``, in column order: the model's
        states, its outputs that are not states (when built with the model, e.g. ``L``,
        ``alpha`` of the two unicycles), the estimates ``<name>_hat``, ``U``
    units : variable name -> unit (``"rad"`` for angles)
    failed : whether the path failed (docs/semantics.md#one-path), shape ``(P,)``
    fail_time : when it failed (s), NaN when it did not (or the engine did not say)
    fail_reason : why (``""`` when it did not)
    scheme : the scheme's name
    """

    path: np.ndarray
    t: np.ndarray
    data: dict
    units: dict
    failed: np.ndarray
    fail_time: np.ndarray
    fail_reason: tuple = ()
    scheme: str = ""

    @classmethod
    def from_samples(cls, samples, names, units, t, scheme: str = "") -> "SamplePaths":
        """From an engine's sample dicts (module docstring), whose ``state`` columns are ``names``."""
        names, units = tuple(names), tuple(units)
        t = np.asarray(t, float)
        if samples:
            st = np.stack([np.asarray(sp["state"], float) for sp in samples])
        else:
            st = np.zeros((0, len(t), len(names)))
        if st.shape[1:] != (len(t), len(names)):
            raise ValueError(f"sample paths of {scheme!r}: state arrays of shape {st.shape[1:]}, expected "
                             f"({len(t)}, {len(names)}) for columns {names}")
        return cls(
            path=np.array([int(sp["path"]) for sp in samples], np.int64),
            t=t,
            data={n: st[:, :, j] for j, n in enumerate(names)},
            units=dict(zip(names, units)),
            failed=np.array([bool(sp.get("failed", False)) for sp in samples], bool),
            fail_time=np.array([float(sp.get("fail_time", np.nan)) for sp in samples], float),
            fail_reason=tuple(str(sp.get("fail_reason", "")) for sp in samples),
            scheme=scheme,
        )

    @classmethod
    def from_stats(cls, stats, model=None) -> "SamplePaths":
        """The sample paths kept in :class:`~vnsim.metrics.SchemeStats` ``stats``.

        Column names come from ``stats.sample_names`` (set by the engines), or from ``model``;
        with ``model`` the outputs that are not states are added (:meth:`with_outputs`).
        """
        if model is not None:
            names, units = sample_columns(model)
        elif stats.sample_names:
            names, units = stats.sample_names, stats.sample_units
        else:
            raise ValueError(f"scheme {stats.name!r}: the statistics do not name the sample columns; pass model=")
        n_rows = len(stats.samples[0]["state"]) if stats.samples else int(round(stats.horizon / stats.dt)) + 1
        rec = cls.from_samples(stats.samples, names, units, grid_times(stats.horizon, stats.dt, n_rows),
                               scheme=stats.name)
        return rec.with_outputs(model) if model is not None else rec

    def with_outputs(self, model) -> "SamplePaths":
        """This record plus the model's outputs that are not among its variables, after the states."""
        new = [(n, u) for n, u in zip(model.output_names, model.output_units) if n not in self.data]
        if not new:
            return self
        P, n_t = len(self.path), len(self.t)
        if P:
            x = np.stack([self.data[n] for n in model.state_names], axis=-1).reshape(P * n_t, -1)
            out = np.asarray(model.outputs(x)).reshape(P, n_t, -1)
        else:
            out = np.zeros((0, n_t, len(model.output_names)))
        computed = {n: out[:, :, j] for j, n in enumerate(model.output_names)}
        k = len(model.state_names)
        items = list(self.data.items())
        data = dict(items[:k] + [(n, computed[n]) for n, _ in new] + items[k:])
        units = {**self.units, **dict(new)}
        units = {n: units[n] for n in data}
        return replace(self, data=data, units=units)

    @property
    def names(self) -> tuple[str, ...]:
        """Every variable, in column order."""
        return tuple(self.data)

    def __getitem__(self, name: str) -> np.ndarray:
        """Values of variable ``name``, shape ``(P, n_t)``."""
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(f"{name!r}: no such variable; variables: {list(self.data)}") from None

    def __len__(self) -> int:
        return len(self.path)

    def row(self, path: int) -> int:
        """Position of global path index ``path`` in this record."""
        hit = np.flatnonzero(self.path == path)
        if not hit.size:
            raise KeyError(f"path {path} is not a sample path; sample paths: {self.path.tolist()}")
        return int(hit[0])

    def to_xarray(self):
        """An :class:`xarray.Dataset` with dims ``("path", "t")``; units in each variable's ``attrs``.

        Variables: the model's states, the estimates ``<name>_hat`` and ``U``; per path
        ``failed``, ``fail_time`` (s) and ``fail_reason``. Radians stay radians (unit ``"rad"``).
        """
        import xarray as xr

        coords = {"path": ("path", self.path), "t": ("t", self.t, {"units": "s"})}
        data_vars = {n: (("path", "t"), v, {"units": self.units[n]}) for n, v in self.data.items()}
        data_vars["failed"] = ("path", self.failed)
        data_vars["fail_time"] = ("path", self.fail_time, {"units": "s"})
        data_vars["fail_reason"] = ("path", np.array(self.fail_reason, dtype=object).reshape(len(self.path)))
        return xr.Dataset(data_vars, coords=coords, attrs={"scheme": self.scheme})


@dataclass(frozen=True)
class Transmissions:
    """Transmission logs of the sample paths of one scheme, one entry per transmission (long format).

    Attributes
    ----------
    path : global path index of each transmission
    t : transmission time t_k (s)
    R : packets usable R_k
    U_before : box half-width ``U(t_k^-)`` before the decoder's jump (unit of the transmitted quantity)
    saturated : the measurement was outside the box (clipped)
    scheme : the scheme's name
    link : the link that transmitted, numbered from 1 as everywhere in vnsim's outputs: link
        ``i`` delivers to vehicle ``i`` (a platoon's link ``i`` carries ``u_{i−1}`` from vehicle
        ``i−1`` to ``i``; ``summary.json``'s ``"links"`` and the ``U_i`` columns use the same
        numbers); the one link of the other models is link 1. (The engines' logs count links
        from 0, ``tx_link``; this record adds 1.)
    U_unit : unit of ``U_before`` (the transmitted quantity's: ``"rad"`` for α)
    """

    path: np.ndarray
    t: np.ndarray
    R: np.ndarray
    U_before: np.ndarray
    saturated: np.ndarray
    scheme: str = ""
    link: np.ndarray | None = None
    U_unit: str = ""

    @classmethod
    def from_samples(cls, samples, scheme: str = "", U_unit: str = "") -> "Transmissions":
        """From an engine's sample dicts (``tx`` arrays with columns :data:`TX_COLUMNS`)."""
        logs = [np.asarray(sp["tx"], float).reshape(-1, len(TX_COLUMNS)) for sp in samples]
        tx = np.concatenate(logs) if logs else np.zeros((0, len(TX_COLUMNS)))
        col = {c: tx[:, j] for j, c in enumerate(TX_COLUMNS)}
        return cls(
            path=np.concatenate([np.full(len(g), int(sp["path"]), np.int64) for g, sp in zip(logs, samples)])
            if logs else np.zeros(0, np.int64),
            t=col["t"], R=col["R"].astype(np.int64), U_before=col["U_before"],
            saturated=col["saturated"].astype(bool), scheme=scheme,
            link=np.concatenate([np.asarray(sp.get("tx_link", np.zeros(len(g))), np.int64) + 1
                                 for g, sp in zip(logs, samples)]) if logs else np.zeros(0, np.int64),
            U_unit=U_unit,
        )

    @classmethod
    def from_stats(cls, stats) -> "Transmissions":
        """The transmissions of the sample paths kept in :class:`~vnsim.metrics.SchemeStats` ``stats``."""
        units = dict(zip(stats.sample_names, stats.sample_units))
        U_unit = units.get("U", next((u for n, u in units.items() if n.startswith("U_")), ""))
        return cls.from_samples(stats.samples, scheme=stats.name, U_unit=U_unit)

    @property
    def units(self) -> dict:
        """Unit of each column of :meth:`to_pandas` (``""``: none)."""
        return {"path": "", "link": "", "t": "s", "R": "packets", "U_before": self.U_unit, "saturated": ""}

    def __len__(self) -> int:
        return len(self.t)

    def of(self, path: int) -> "Transmissions":
        """The transmissions of one path (global index), in time order."""
        m = self.path == path
        return Transmissions(self.path[m], self.t[m], self.R[m], self.U_before[m], self.saturated[m], self.scheme,
                             None if self.link is None else self.link[m], self.U_unit)

    @property
    def intervals(self) -> np.ndarray:
        """Inter-transmission intervals ``T_k = t_{k+1} - t_k`` (s) of one path's log (use :meth:`of` first)."""
        if np.unique(self.path).size > 1:
            raise ValueError("intervals of several paths: select one with .of(path)")
        return np.diff(self.t)

    def to_pandas(self):
        """A :class:`pandas.DataFrame` with columns ``path, link, t, R, U_before, saturated``.

        SI units and radians (``U_before`` of α in rad); ``df.attrs["units"]`` maps each column
        to its unit. ``link`` tells apart the transmissions of one path at one time (a platoon's
        links all send at t = 0).
        """
        import pandas as pd

        link = self.link if self.link is not None else np.ones(len(self.t), np.int64)
        df = pd.DataFrame({"path": self.path, "link": link, "t": self.t, "R": self.R, "U_before": self.U_before,
                           "saturated": self.saturated})
        df.attrs["units"] = dict(self.units)
        df.attrs["scheme"] = self.scheme
        return df
