"""A learned trigger: a linear threshold rule or a small MLP over what the encoder knows (docs/learned.md).

The rule is evaluated on the ``dt`` grid like the event-triggered test, on the features of
:func:`vnsim.engine.semantics.observe` (time since the link's last transmission, the box
half-width ``U``, the last ``R_HIST`` ACKs, ``e = y − x̂``, the channel state ``(L, α)`` and
the set-point error ``x̄``). The link transmits when the score is positive:

* ``"linear"``: ``s = b + Σ_i w_i z_i``;
* ``"mlp"`` (one hidden layer): ``s = b2 + Σ_h w2_h tanh(b1_h + Σ_i W1_hi z_i)``;

with the normalised features ``z_i = (f_i − shift_i) · scale_i``. Every weight is a run-time
constant of the trigger (its ``tp``, :func:`policy_params`), so one compiled kernel serves every
policy file of a model (training evaluates thousands without a recompile). ``tanh`` is written
with vnsim's ``expm1`` (bound by the engines), so both engines give the same bits.

No guarantee of Theorem 1 holds for a learned rule: it is a heuristic, reported with its
failures and saturations like every other scheme.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

from vnsim.kernel.roles import encoder_observe
from vnsim.triggers.base import Trigger, TriggerMath, never_fires
from vnsim.triggers.event_triggered import event_schedule

#: the file format's tag (``format`` in the ``.npz``); a published tag keeps its meaning
FORMAT = "vnsim-policy-1"
#: ``tanh`` saturates to ±1 (to the last bit) beyond this argument; clipping keeps ``expm1`` finite
TANH_CLIP = 20.0


def tanh(z):
    """``tanh(z)`` from vnsim's ``expm1`` (branch-free; ``expm1(2|z|) / (expm1(2|z|) + 2)`` with the sign of ``z``).

    Relative error a few ulp (that of ``expm1``); exactly ``±1`` for ``|z| >= 20``.
    """
    a = np.minimum(np.abs(z), TANH_CLIP)
    m = np.expm1(2.0 * a)
    th = m / (m + 2.0)
    return np.where(z < 0.0, -th, th)


def policy_score(ob, tp):
    """The score of the rule with constants ``tp`` (:func:`policy_params`) at the features ``ob``
    (component-major: ``ob[i]`` a float or an array over paths). Positive: transmit."""
    nf = int(tp[0])
    H = int(tp[1])
    o = 2 + 2 * nf  # after n_f, H, shift, scale
    if H == 0:  # a constant of the trigger, not a value of the state
        s = tp[o + nf]  # b
        for i in range(nf):
            s = s + tp[o + i] * ((ob[i] - tp[2 + i]) * tp[2 + nf + i])
        return s
    ob1 = o + H * nf  # b1, then w2, then b2
    s = tp[ob1 + 2 * H]
    for h in range(H):
        z = tp[ob1 + h]
        for i in range(nf):
            z = z + tp[o + h * nf + i] * ((ob[i] - tp[2 + i]) * tp[2 + nf + i])
        s = s + tp[ob1 + H + h] * tanh(z)
    return s


def policy_decide(e, xbar, tp, cfg, t, x, mp, l, lk, ob):
    """``TriggerMath.decide``: the features of :func:`~vnsim.engine.semantics.observe` (the role
    ``encoder_observe``: a block does not import the engine), then the score ``> 0``."""
    encoder_observe(cfg, t, x, mp, l, e, xbar, lk, ob)
    return policy_score(ob, tp) > 0.0


class PolicyFileError(ValueError):
    """A policy file that cannot be used (the message names the file and what is wrong)."""


def policy_params(kind: str, shift, scale, **w) -> np.ndarray:
    """The flat constants ``tp`` of a rule: ``[n_f, H, shift, scale, weights…]``.

    ``kind = "linear"``: ``w`` (n_f,), ``b``; ``H = 0``. ``kind = "mlp"``: ``W1`` (H, n_f), ``b1`` (H,),
    ``w2`` (H,), ``b2``.
    """
    shift, scale = np.asarray(shift, float).ravel(), np.asarray(scale, float).ravel()
    nf = shift.size
    if kind == "linear":
        body = [np.asarray(w["w"], float).ravel(), np.asarray(w["b"], float).ravel()]
        H = 0
    else:
        W1 = np.asarray(w["W1"], float)
        H = W1.shape[0]
        body = [W1.ravel(), np.asarray(w["b1"], float).ravel(), np.asarray(w["w2"], float).ravel(),
                np.asarray(w["b2"], float).ravel()]
    return np.concatenate([[float(nf), float(H)], shift, scale, *body])


def n_weights(kind: str, n_features: int, hidden: int = 0) -> int:
    """The number of trainable weights of a rule (the normalisation excluded)."""
    return n_features + 1 if kind == "linear" else hidden * (n_features + 2) + 1


def unpack(kind: str, theta, n_features: int, hidden: int = 0) -> dict:
    """The named weights of a flat vector ``theta`` (:func:`n_weights` long): the trainer's view."""
    theta = np.asarray(theta, float)
    nf, H = n_features, hidden
    if kind == "linear":
        return {"w": theta[:nf].copy(), "b": np.float64(theta[nf])}
    return {"W1": theta[:H * nf].reshape(H, nf).copy(), "b1": theta[H * nf:H * nf + H].copy(),
            "w2": theta[H * nf + H:H * nf + 2 * H].copy(), "b2": np.float64(theta[H * nf + 2 * H])}


def save_policy(path, kind: str, features, shift, scale, **weights) -> Path:
    """Write a policy file (docs/learned.md#file-format); checked as :func:`load_policy` checks it."""
    path = Path(path)
    arrays = {"format": np.array(FORMAT), "kind": np.array(kind), "features": np.array(list(features), dtype=str),
              "shift": np.asarray(shift, float), "scale": np.asarray(scale, float)}
    arrays.update({k: np.asarray(v, float) for k, v in weights.items()})
    _check(arrays, str(path), list(features))
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


_KEYS = {"linear": ("w", "b"), "mlp": ("W1", "b1", "w2", "b2")}


def _check(d: dict, src: str, expected) -> None:
    def bad(msg):
        raise PolicyFileError(f"policy file {src!r}: {msg}")

    for k in ("format", "kind", "features", "shift", "scale"):
        if k not in d:
            bad(f"missing array {k!r} (needs format, kind, features, shift, scale and the weights)")
    if str(d["format"]) != FORMAT:
        bad(f"format is {str(d['format'])!r}, expected {FORMAT!r}")
    kind = str(d["kind"])
    if kind not in _KEYS:
        bad(f"kind is {kind!r}; allowed: 'linear', 'mlp'")
    extra = set(d) - {"format", "kind", "features", "shift", "scale", *_KEYS[kind]}
    missing = [k for k in _KEYS[kind] if k not in d]
    if missing or extra:
        bad(f"a {kind!r} policy holds {', '.join(_KEYS[kind])}" + (f"; missing {missing}" if missing else "")
            + (f"; unknown {sorted(extra)}" if extra else ""))
    feats = [str(v) for v in np.asarray(d["features"]).ravel()]
    if expected is not None and feats != list(expected):
        bad(f"features {feats} do not match the scenario's observation {list(expected)} "
            "(docs/learned.md#features)")
    nf = len(feats)
    shapes = {"shift": (nf,), "scale": (nf,)}
    if kind == "linear":
        shapes.update(w=(nf,), b=())
    else:
        W1 = np.asarray(d["W1"])
        if W1.ndim != 2 or W1.shape[1] != nf or W1.shape[0] < 1:
            bad(f"W1 must have shape (hidden >= 1, {nf}), got {W1.shape}")
        H = W1.shape[0]
        shapes.update(W1=(H, nf), b1=(H,), w2=(H,), b2=())
    for k, shape in shapes.items():
        v = np.asarray(d[k])
        if v.dtype.kind not in "fiu":
            bad(f"{k} must be numbers, got dtype {v.dtype}")
        if v.shape != shape:
            bad(f"{k} must have shape {shape}, got {v.shape}")
        if not np.all(np.isfinite(v)):
            bad(f"{k} holds non-finite values")


def load_policy(path, expected_features=None) -> dict:
    """Read and check a policy file; return its arrays (``PolicyFileError`` with one clear line otherwise)."""
    src = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise PolicyFileError(f"policy file {src!r}: no such file") from None
    except Exception as exc:  # noqa: BLE001 (a corrupt or foreign file: say so in one line)
        raise PolicyFileError(f"policy file {src!r}: not a readable .npz ({type(exc).__name__}: {exc})") from None
    _check(d, src, expected_features)
    return d


@dataclass(frozen=True)
class Policy(Trigger):
    """A learned grid-test trigger (module docstring); ``tp`` the flat constants of :func:`policy_params`.

    Build one with :meth:`from_file` or :meth:`from_weights`. Checked on the ``dt`` grid (at most one
    transmission per grid point), and every scheme transmits at ``t = 0``.
    """

    name: str
    tp: tuple
    features: tuple
    file: str = ""
    kind: str = "policy"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=event_schedule, fires=never_fires, decide=policy_decide)
    checks_grid: ClassVar[bool] = True

    @classmethod
    def from_weights(cls, name, kind, features, shift, scale, file="", **weights) -> Policy:
        return cls(name=name, tp=tuple(float(v) for v in policy_params(kind, shift, scale, **weights)),
                   features=tuple(features), file=str(file))

    @classmethod
    def from_file(cls, name, path, model=None) -> Policy:
        from vnsim.triggers.observation import observation_names

        d = load_policy(path, None if model is None else observation_names(model))
        kind = str(d["kind"])
        return cls.from_weights(name, kind, [str(v) for v in d["features"]], d["shift"], d["scale"], file=path,
                                **{k: d[k] for k in _KEYS[kind]})

    def params(self) -> np.ndarray:
        return np.array(self.tp, dtype=np.float64)

    def schedule(self, channel, t, L, alpha):
        """Only the grid test transmits: ``inf`` everywhere (no bound math to run)."""
        return np.full(np.shape(t), np.inf), np.zeros(np.shape(t), dtype=bool)

    def score(self, ob):
        """The score at features ``ob`` (``(n_f,)`` or ``(n_f, P)``), as the engines compute it (bitwise)."""
        from vnsim.kernel.binding import LIBM, bind

        return bind(policy_score, LIBM, {})(np.asarray(ob, dtype=np.float64), self.params())


class PolicyTriggerConfig(BaseModel):
    """``[[trigger]] kind = "policy"``: ``file`` a policy ``.npz`` (docs/learned.md#file-format), relative to the
    scenario file's folder (or absolute)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    name: str
    kind: Literal["policy"]
    file: str

    @field_validator("file")
    @classmethod
    def _resolve(cls, v: str, info: ValidationInfo) -> str:
        p = Path(v)
        src = (info.context or {}).get("source") if info.context else None
        if not p.is_absolute() and src and Path(src).is_file():
            p = Path(src).resolve().parent / p
        return str(p)

    def build(self, model, sdebb, dt):
        try:
            return Policy.from_file(self.name, self.file, model)
        except PolicyFileError as exc:
            raise ValueError(f"file: {exc}") from None
