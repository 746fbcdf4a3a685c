"""What the stochastic-stability estimates measure (paper Definition 1, docs/semantics.md#theory): the
settings (:class:`StabilitySpec`), resolved for one scenario (:class:`StabilitySetup`), and the
exceedance counts of one chunk (:func:`stability_counts`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Default spacing of the stability grid (s): the largest whole number of dt up to this that divides the horizon.
STABILITY_STEP = 0.1
#: Default P1 times τ as fractions of the horizon (2, 5 and 8 s for the paper's 10 s).
STABILITY_TAU_FRACTIONS = (0.2, 0.5, 0.8)


def _floats(key, v):
    try:
        out = tuple(float(x) for x in (v if isinstance(v, (list, tuple, np.ndarray)) else [v]))
    except (TypeError, ValueError):
        raise ValueError(f"{key}: must be a list of numbers (got {v!r})") from None
    if not all(np.isfinite(out)):
        raise ValueError(f"{key}: must be finite (got {list(out)})")
    return out


@dataclass(frozen=True)
class StabilitySpec:
    """What the stochastic-stability estimates measure (paper Definition 1, docs/semantics.md#theory).

    The norm is ``|x̄|_w = max_c w_c |x̄_c|`` over the model's outputs minus their
    set-point (``outputs − setpoint``) in SI units (metres, radians), so ``eps``
    and ``delta`` are in those units; ``weights`` make the components comparable
    (e.g. ``(1, 180/π)`` measures α in degrees). All-ones weights are the
    paper's unweighted infinity norm.

    Parameters
    ----------
    step : spacing (s) of the grid on which ``E|x̄(t)|`` is reported; a whole number
        of ``dt`` that divides the horizon. ``None``: the largest such step up to
        :data:`STABILITY_STEP` (0.1 s for the paper's scenarios).
    tau : the times τ (s) of P1, on that grid and within the horizon. ``None``:
        0.2, 0.5 and 0.8 of the horizon rounded to the grid (2, 5, 8 s for 10 s).
    eps : the thresholds ε' (> 0) of P1 and P2, in the norm's units.
    delta : Δ (>= 0) of P2, in the norm's units.
    weights : one weight (>= 0, not all 0) per output; ``None``: all 1.
    """

    step: float | None = None
    tau: tuple | None = None
    eps: tuple = (0.05, 0.1, 0.5)
    delta: float = 0.0
    weights: tuple | None = None

    def __post_init__(self):
        if self.step is not None and not (np.isfinite(self.step) and self.step > 0):
            raise ValueError(f"stability.step: must be a positive number of seconds (got {self.step!r})")
        if self.tau is not None:
            tau = _floats("stability.tau", self.tau)
            if not tau or min(tau) < 0:
                raise ValueError(f"stability.tau: must be a non-empty list of times >= 0 (got {list(tau)})")
            object.__setattr__(self, "tau", tau)
        eps = _floats("stability.eps", self.eps)
        if not eps or min(eps) <= 0:
            raise ValueError(f"stability.eps: must be a non-empty list of numbers > 0 (got {list(eps)})")
        object.__setattr__(self, "eps", eps)
        if not (np.isfinite(self.delta) and self.delta >= 0):
            raise ValueError(f"stability.delta: must be a number >= 0 (got {self.delta!r})")
        if self.weights is not None:
            w = _floats("stability.weights", self.weights)
            if min(w, default=-1.0) < 0 or max(w) <= 0:
                raise ValueError(f"stability.weights: must be >= 0 and not all 0 (got {list(w)})")
            object.__setattr__(self, "weights", w)

    def resolve(self, horizon: float, dt: float, output_names, M: float = 0.0) -> "StabilitySetup":
        """The concrete grid, times and weights for a run of ``horizon`` seconds on the ``dt`` grid.

        Raises ``ValueError`` naming the key (``stability.step``, ``stability.tau``,
        ``stability.weights``) when the settings do not fit the scenario.
        """
        N = int(round(horizon / dt))
        if self.step is None:
            m = max(d for d in range(1, max(1, int(STABILITY_STEP / dt + 1e-9)) + 1) if N % d == 0)
        else:
            m = int(round(self.step / dt))
            if m < 1 or abs(m * dt - self.step) > 1e-9 * max(1.0, self.step) or N % m:
                raise ValueError(f"stability.step: must be a whole number of dt ({dt}) that divides the "
                                 f"horizon ({horizon}) (got {self.step})")
        step = m * dt
        last = N // m
        if self.tau is None:
            idx = tuple(sorted({int(round(f * last)) for f in STABILITY_TAU_FRACTIONS}))
        else:
            idx = []
            for t in self.tau:
                b = int(round(t / step))
                if abs(b * step - t) > 1e-9 * max(1.0, t) or b > last:
                    raise ValueError(f"stability.tau: every τ must be a multiple of the step ({step:g} s) "
                                     f"within the horizon ({horizon}) (got {t})")
                idx.append(b)
            idx = tuple(idx)
        n_out = len(output_names)
        w = self.weights if self.weights is not None else (1.0,) * n_out
        if len(w) != n_out:
            raise ValueError(f"stability.weights: needs one weight per output {list(output_names)} "
                             f"(got {len(w)})")
        return StabilitySetup(step=step, m=m, n_pts=last + 1, tau=tuple(round(b * step, 12) for b in idx), tau_index=idx,
                              eps=self.eps, delta=float(self.delta), weights=tuple(w),
                              output_names=tuple(output_names), M=float(M))


@dataclass(frozen=True)
class StabilitySetup:
    """A :class:`StabilitySpec` resolved for one scenario (what the engines and estimators use).

    ``m`` fine steps of ``dt`` per stability step; ``n_pts = horizon / step + 1``
    points ``t = b * step``; ``tau_index[q]`` is the point of ``tau[q]``; ``M`` the
    disturbance bound (E1/P1 are the paper's notions for ``M = 0``, E2/P2 for ``M > 0``).
    """

    step: float
    m: int
    n_pts: int
    tau: tuple
    tau_index: tuple
    eps: tuple
    delta: float
    weights: tuple
    output_names: tuple
    M: float = 0.0

    @property
    def times(self) -> np.ndarray:
        """The stability grid ``t_b = b * step`` (s; rounded to 1e-12 s so that 0.3 reads 0.3)."""
        return np.round(np.arange(self.n_pts) * self.step, 12)

    @property
    def weights_array(self) -> np.ndarray:
        return np.array(self.weights, dtype=np.float64)


def stability_setup(scn) -> StabilitySetup:
    """The resolved stability settings of a :class:`~vnsim.scenario.Scenario` (its ``stability`` field)."""
    spec = getattr(scn, "stability", None) or StabilitySpec()
    return spec.resolve(scn.horizon, scn.dt, scn.model.output_names, scn.model.error_bound().M)


def stability_counts(setup: StabilitySetup, stab_at, stab_sup, failed):
    """Exceedance counts of one chunk over ALL its paths, a failed path counting as an exceedance.

    Returns ``(p1, p2)``: ``p1[q, e]`` counts paths with ``failed`` or
    ``sup_{t >= tau[q]} |x̄(t)| >= eps[e]`` (on the fine grid, to the horizon);
    ``p2[e]`` counts paths with ``failed`` or ``|x̄(T)| >= delta + eps[e]``.
    """
    failed = np.asarray(failed, bool)
    with np.errstate(invalid="ignore"):
        # sup over blocks b..end, then with the point value at the block's left end
        tail = np.fmax.accumulate(stab_sup[:, ::-1], axis=1)[:, ::-1] if stab_sup.shape[1] else stab_sup
        eps = np.array(setup.eps)
        p1 = np.zeros((len(setup.tau_index), len(eps)), np.int64)
        for q, b in enumerate(setup.tau_index):
            sup = stab_at[:, b] if b >= tail.shape[1] else np.fmax(stab_at[:, b], tail[:, b])
            p1[q] = (failed[:, None] | (sup[:, None] >= eps[None, :])).sum(axis=0)
        p2 = (failed[:, None] | (stab_at[:, -1][:, None] >= setup.delta + eps[None, :])).sum(axis=0)
    return p1, p2.astype(np.int64)


