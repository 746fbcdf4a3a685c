"""``vnsim learn``: train a ``policy`` trigger with CMA-ES on the compiled engine (docs/learned.md#training).

The search is gradient-free: CMA-ES (the ``cma`` package) over the rule's weights; the fitness of
a candidate is its Monte Carlo cost over the same ``--paths`` training paths (common random
numbers: every candidate sees the same draws, so differences are the rule's, not the noise's):

    cost = E[(1/T)∫|x̄_o| dt] (output ``o``, degrees for an angle) + λ · transmissions per second
           + ``fail_penalty`` · fraction of failed paths

Training paths are ``path_offset … path_offset + paths − 1`` (default from 10⁶), disjoint from the paths
``0 … runs − 1`` that ``vnsim run`` reports, on which the trained rule is evaluated at the end
(held-out seeds). One compiled kernel runs every candidate (the weights are run-time constants).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vnsim.engine.semantics import R_HIST, observation_names
from vnsim.triggers.policy import Policy, n_weights, save_policy, unpack

#: the first training path: training never sees the paths ``vnsim run`` reports (0 … runs − 1)
PATH_OFFSET = 10**6


def normalisation(scn):
    """The trainer's feature scaling ``z = (f − shift) · scale`` (stored in the file): ``τ`` in units of
    40 ms, ``U`` of 0.1, ``R`` of ``R̄``, ``e`` of 0.05, channel state and ``x̄`` of their values at ``t = 0``
    (at least 1e-3). Only conditions the search; any scaling gives the same class of rules."""
    m = scn.model
    names = observation_names(m)
    x0 = np.asarray(m.initial_state(), float)
    out = np.empty(len(m.output_names))
    type(m).math.outputs(x0, m.params(), out)
    L0, a0 = type(m).math.channel_state(x0, m.params())
    xbar0 = {n: abs(out[i] - m.setpoint[i]) for i, n in enumerate(m.output_names)}
    scale = []
    for n in names:
        if n == "tau":
            s = 1 / 0.04
        elif n == "U":
            s = 1 / 0.1
        elif n.startswith("R"):
            s = 1 / scn.quantizer.packets
        elif n.startswith("e_"):
            s = 1 / 0.05
        elif n == "chan_L":
            s = 1 / max(abs(L0), 1e-3)
        elif n == "chan_alpha":
            s = 1 / max(abs(a0), 1e-3)
        else:
            s = 1 / max(xbar0[n.removeprefix("xbar_")], 1e-3)
        scale.append(s)
    return np.zeros(len(names)), np.array(scale)


@dataclass
class Evaluation:
    """A rule's metrics on a set of paths."""

    cost: float
    rate: float  # transmissions per second per path
    error: float  # mean (1/T)∫|x̄_o| dt over survivors, in the report's unit
    error_ci: float
    failed: int
    saturations: int
    paths: int
    extra: dict = field(default_factory=dict)


def evaluate(scn, trigger, paths, output: str = "alpha", lam: float = 0.0, fail_penalty: float = 100.0,
             engine: str = "fast") -> Evaluation:
    """Run ``trigger`` on ``paths`` of ``scn`` and return its :class:`Evaluation` (cost as in the module docstring)."""
    from vnsim.engine import fast, reference

    run = fast.run_chunk if engine == "fast" else reference.run_chunk
    st = run(scn, trigger, np.asarray(paths, dtype=np.int64))
    o = list(scn.model.output_names).index(output)
    unit = 180 / math.pi if scn.model.output_units[o] == "rad" else 1.0
    mean, ci = st.tracking_error()
    err, hw = float(mean[o]) * unit, float(ci[o]) * unit
    P = len(paths)
    rate = st.transmissions / (P * scn.horizon)
    failed = int(st.failed_runs)
    cost = (err if np.isfinite(err) else 1e3) + lam * rate + fail_penalty * failed / P
    others = {f"error_{n}": float(mean[i]) * (180 / math.pi if scn.model.output_units[i] == "rad" else 1.0)
              for i, n in enumerate(scn.model.output_names)}
    return Evaluation(cost=cost, rate=rate, error=err, error_ci=hw, failed=failed, saturations=int(st.saturations),
                      paths=P, extra=others)


def initial_weights(kind: str, n_f: int, hidden: int, scale_tau: float, T0: float, rng) -> np.ndarray:
    """A start that is a timer ``τ > T0`` (periodic on the grid), plus small random weights elsewhere."""
    theta = 0.1 * rng.normal(size=n_weights(kind, n_f, hidden))
    if kind == "linear":
        theta[:n_f] = 0.0
        theta[0], theta[n_f] = 1.0, -T0 * scale_tau
        return theta
    H = hidden
    theta[0:n_f] = 0.0  # the first hidden unit reads τ only
    theta[0] = 3.0
    theta[H * n_f] = -3.0 * T0 * scale_tau  # b1[0]
    theta[H * n_f + H] = 2.0  # w2[0]
    theta[H * n_f + 2 * H] = 0.0  # b2
    return theta


def train(scn, out, budget: int = 300, hidden: int = 4, paths: int = 200, lam: float = 0.05, output: str = "alpha",
          fail_penalty: float = 100.0, sigma0: float = 0.5, seed: int = 1, T0: float = 0.04,
          path_offset: int = PATH_OFFSET, eval_paths: int | None = None, log=print, say=None) -> dict:
    """CMA-ES over the weights of a ``policy`` rule (module docstring); writes ``out/policy.npz`` and
    ``out/learn.json`` and returns the latter's content.

    Parameters
    ----------
    log : called with each generation's line and the closing line
    say : called at once, before the first evaluation, with what the search will do and how the
        budget rounds up to whole generations (:func:`budget_line`); default ``log``

    The other parameters are those of ``vnsim learn`` (docs/learned.md#training).
    """
    import cma

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kind = "linear" if hidden == 0 else "mlp"
    names = observation_names(scn.model)
    n_f = len(names)
    shift, scale = normalisation(scn)
    rng = np.random.default_rng(seed)
    x0 = initial_weights(kind, n_f, hidden, scale[0], T0, rng)
    train_paths = np.arange(path_offset, path_offset + paths)

    def policy_of(theta, name="learned"):
        return Policy.from_weights(name, kind, names, shift, scale, **unpack(kind, theta, n_f, hidden))

    es = cma.CMAEvolutionStrategy(x0, sigma0, {"seed": seed, "maxfevals": budget, "verbose": -9})
    (log if say is None else say)(
        f"learn: CMA-ES over the {len(x0)} weights of "
        f"{f'an MLP rule ({hidden} hidden units)' if kind == 'mlp' else 'a linear rule'} on {scn.name}, "
        f"{paths} training paths per evaluation; {budget_line(budget, es.popsize)}")
    history, best = [], (math.inf, x0, None)
    t_start = time.perf_counter()
    while not es.stop():
        cands = es.ask()
        evals = [evaluate(scn, policy_of(c), train_paths, output, lam, fail_penalty) for c in cands]
        es.tell(cands, [e.cost for e in evals])
        i = int(np.argmin([e.cost for e in evals]))
        if evals[i].cost < best[0]:
            best = (evals[i].cost, np.array(cands[i]), evals[i])
        e = evals[i]
        history.append({"evaluations": es.countevals, "best_cost": e.cost, "rate": e.rate, "error": e.error,
                        "failed": e.failed, "sigma": float(es.sigma)})
        log(f"evals {es.countevals:4d}: cost {e.cost:.4f} (error {e.error:.4f}, {e.rate:.2f} tx/s, failed "
            f"{e.failed}/{paths}); best so far {best[0]:.4f}; {time.perf_counter() - t_start:.0f} s")
    theta = best[1]
    pol = policy_of(theta)
    save_policy(out / "policy.npz", kind, names, shift, scale, **unpack(kind, theta, n_f, hidden))
    held = np.arange(scn.runs if eval_paths is None else eval_paths)
    ev = evaluate(scn, pol, held, output, lam, fail_penalty)
    result = {"scenario": scn.name, "kind": kind, "hidden": hidden, "features": names, "R_hist": R_HIST,
              "budget": budget, "evaluations": int(es.countevals), "train_paths": [int(train_paths[0]),
                                                                                     int(train_paths[-1])],
              "lam": lam, "output": output, "fail_penalty": fail_penalty, "sigma0": sigma0, "seed": seed, "T0": T0,
              "train": vars(best[2]), "held_out": {**vars(ev), "paths": [0, int(held[-1])]},
              "wall_s": time.perf_counter() - t_start, "history": history}
    (out / "learn.json").write_text(json.dumps(result, indent=1, default=float))
    log(f"held-out paths 0..{held[-1]}: error {ev.error:.4f} ± {ev.error_ci:.4f}, {ev.rate:.2f} tx/s, failed "
        f"{ev.failed}, saturations {ev.saturations}; wrote {out / 'policy.npz'}, {out / 'learn.json'}")
    return result


def generations(budget: int, popsize: int) -> int:
    """The generations CMA-ES runs for ``maxfevals = budget``: it stops before a generation once
    ``evaluations − 1 >= budget`` (``cma``'s rule), so at the first multiple of ``popsize`` above
    ``budget`` (fewer if it converges first)."""
    return budget // popsize + 1


def budget_line(budget: int, popsize: int) -> str:
    """How ``--budget`` rounds up to whole generations, in words (the first line of ``vnsim learn``)."""
    g = generations(budget, popsize)
    return (f"budget {budget} evaluation{'s' if budget != 1 else ''} → {g} generation{'s' if g != 1 else ''} "
            f"of {popsize} = {g * popsize} evaluations (CMA-ES runs whole generations and stops at the first "
            "past the budget, or earlier if it converges)")


def learn_command(
    scenario: str,
    out: str,
    budget: int = 300,
    hidden: int = 4,
    paths: int = 200,
    lam: float = 0.05,
    output: str = "alpha",
    seed: int = 1,
    T0: float = 0.04,
    log=print,
    say=None,
):
    """The body of ``vnsim learn`` (vnsim.cli wraps it with its options and error handling).

    ``log`` and ``say`` are those of :func:`train`; the other parameters are its options.
    """
    from vnsim import api

    scn = api.load_scenario(scenario)
    if output not in scn.model.output_names:
        raise ValueError(f"--output: {output!r} is not an output of the model; allowed: {list(scn.model.output_names)}")
    if scn.model.n_links != 1:
        raise ValueError(f"{scenario}: the model has {scn.model.n_links} links; vnsim learn trains one link's rule")
    return train(scn, out, budget=budget, hidden=hidden, paths=paths, lam=lam, output=output, seed=seed, T0=T0, log=log,
                 say=say)
