"""Gymnasium environments of the encoder's decision (docs/learned.md#environment).

How it stays faithful
---------------------
The environment does not simulate anything itself. It runs the reference engine
(:func:`vnsim.engine.reference.run_chunk`) on one path, in a worker thread, with a trigger
(:class:`Agent`) whose grid test is the agent: at every grid point where a grid-test trigger is
asked (``t = dt, 2 dt, …, horizon − dt``; every scheme transmits at ``t = 0``), the engine computes
the observation (:func:`vnsim.engine.semantics.observe`, the features a ``policy`` trigger reads),
hands it to :meth:`TriggerEnv.step`'s caller and waits for the action. So every block, draw and
the transmission sequence are the engine's own, and the environment run with a policy's actions
*is* ``vnsim run`` with that ``policy`` trigger, to the bit (tests/test_gym.py checks it against
the compiled engine).

Episodes and seeds
------------------
An episode is one path of the scenario: the path index ``j`` decides every draw, by the
scenario's seed rules (``uniform(seed, j, stream, counter)``, :mod:`vnsim.engine.rng`). ``reset(seed=s)``
seeds Gymnasium's generator and draws ``j`` from it in ``[path_low, path_high)`` (default
``[10**6, 2**31)``: disjoint from the paths ``0 … runs − 1`` that ``vnsim run`` reports);
``reset(options={"path": j})`` runs path ``j`` exactly. ``terminated`` on a failure of the
path (the engine's failure rules, ``lost link at horizon`` included), ``truncated`` at the horizon.

Reward
------
``r_k = −(∫_{t_k}^{t_{k+1}} Σ_c w_c |x̄_c| dt + λ · a_k)``: the trapezoid of the weighted
set-point error between consecutive decisions (the ``x̄`` features) and ``λ`` per
transmission asked for. ``weights`` (one per ``x̄`` feature, default all 1) and ``λ`` are the
constructor's ``reward``.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import queue
import threading
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import SyncVectorEnv

from vnsim.engine import reference
from vnsim.engine.semantics import TIME_EPS, observation_names, observe
from vnsim.triggers.base import TriggerMath, never_fires
from vnsim.triggers.event_triggered import event_schedule

#: default range of path indices ``reset(seed=…)`` draws from (disjoint from ``vnsim run``'s 0 … runs − 1)
PATH_LOW, PATH_HIGH = 10**6, 2**31


class Reward(NamedTuple):
    """Reward settings: ``weights`` one per ``x̄`` feature (None: all 1), ``lam`` the cost of a transmission."""

    weights: tuple | None = None
    lam: float = 0.0


# --- the agent as a trigger of the reference engine -----------------------------------------------
_SESSIONS: dict = {}
_IDS = itertools.count(1)


class _Abort(Exception):
    """Raised inside the engine's thread to end an episode early (reset or close)."""


def _ask(tp, t, ob):
    """Hand the observation to the session ``tp[0]`` and return its decision (the engine waits)."""
    return _SESSIONS[int(tp[0])].decide(t, ob)


def agent_decide(e, xbar, tp, cfg, t, x, mp, l, lk, ob):
    """``TriggerMath.decide`` of :class:`Agent`: the observation of :func:`~vnsim.engine.semantics.observe`,
    then the agent's action."""
    n = observe(cfg, t, x, mp, l, e, xbar, lk, ob)
    return _ask(tp, t, ob[:n])


@dataclass(frozen=True)
class Agent:
    """A grid-test trigger whose decision comes from a :class:`TriggerEnv` (reference engine only)."""

    name: str
    session: int
    kind: str = "agent"
    math: ClassVar[TriggerMath] = TriggerMath(schedule=event_schedule, fires=never_fires, decide=agent_decide)
    checks_grid: ClassVar[bool] = True

    def params(self) -> np.ndarray:
        return np.array([float(self.session)])


class _Session:
    """One episode: the engine in a worker thread, the observations out, the actions in."""

    def __init__(self, scn, path: int):
        self.id = next(_IDS)
        self.out: queue.Queue = queue.Queue()
        self.act: queue.Queue = queue.Queue()
        self.trigger = Agent("agent", self.id)
        _SESSIONS[self.id] = self
        self.thread = threading.Thread(target=self._run, args=(scn, path), daemon=True,
                                       name=f"vnsim-gym-{self.id}")
        self.thread.start()

    def _run(self, scn, path):
        try:
            self.out.put(("done", reference.run_chunk(scn, self.trigger, [path])))
        except _Abort:
            self.out.put(("aborted", None))
        except BaseException as exc:  # noqa: BLE001 (handed to the caller's thread, raised there)
            self.out.put(("error", exc))
        finally:
            _SESSIONS.pop(self.id, None)

    def decide(self, t, ob):
        self.out.put(("obs", float(t), np.array(ob, dtype=np.float64).reshape(-1)))
        a = self.act.get()
        if a is None:
            raise _Abort
        return np.array([bool(a)])

    def next(self):
        msg = self.out.get()
        if msg[0] == "error":
            raise msg[1]
        return msg

    def abort(self):
        if self.thread.is_alive():
            self.act.put(None)
            self.thread.join()


def _scenario(scenario, overrides=None):
    if isinstance(scenario, (str, dict)) or hasattr(scenario, "__fspath__"):
        from vnsim.api import load_scenario

        return load_scenario(scenario, overrides=overrides)
    if overrides:
        raise ValueError("overrides: only with a scenario file, name or dict")
    return scenario


class TriggerEnv(gym.Env):
    """The encoder's decision "transmit now or not" on one path (module docstring).

    Parameters
    ----------
    scenario : a :class:`~vnsim.scenario.Scenario`, a scenario file, a bundled name (``"paper/states"``)
        or a TOML dict; its triggers are not used (the agent is the trigger)
    reward : :class:`Reward` or a dict of its fields
    path_low, path_high : the range ``reset(seed=…)`` draws path indices from
    overrides : dotted keys applied to a scenario file (``{"vehicle.alphad_deg": 30}``)

    Observation: the features of :func:`vnsim.engine.semantics.observe` (``self.feature_names``), float64.
    Action: ``Discrete(2)``, 1 = transmit at this grid point. ``info`` holds ``t`` (s), ``path``,
    ``transmissions`` (so far, the one at ``t = 0`` included) and, at the end, ``stats`` (the
    engine's :class:`~vnsim.metrics.SchemeStats` of the path) and ``failed``.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="paper/states", reward=Reward(), path_low: int = PATH_LOW,
                 path_high: int = PATH_HIGH, overrides=None):
        scn = _scenario(scenario, overrides)
        if scn.model.n_links != 1:
            raise ValueError(f"TriggerEnv: the model has {scn.model.n_links} links; the environment drives one link")
        self.scenario = dataclasses.replace(scn, triggers=())
        self.reward_spec = Reward(**reward) if isinstance(reward, dict) else Reward(*reward)
        self.feature_names = observation_names(scn.model)
        self.n_xbar = sum(n.startswith("xbar_") for n in self.feature_names)
        w = self.reward_spec.weights
        self.weights = np.ones(self.n_xbar) if w is None else np.asarray(w, dtype=np.float64)
        if self.weights.shape != (self.n_xbar,) or not np.all(np.isfinite(self.weights)) or np.any(self.weights < 0):
            raise ValueError(f"reward.weights: one finite weight >= 0 per x̄ feature "
                             f"{self.feature_names[-self.n_xbar:]} (got {w})")
        self.path_low, self.path_high = int(path_low), int(path_high)
        n = len(self.feature_names)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._session = None
        self._last = None

    # --- the episode ------------------------------------------------------------------------------
    def _start(self, path):
        if self._session is not None:
            self._session.abort()
        self.path = int(path)
        self.transmissions = 1  # every scheme transmits at t = 0
        self.stats = None
        self._session = _Session(self.scenario, self.path)
        return self._receive()

    def _receive(self):
        """The next message of the engine: ``(obs, t, done)``."""
        msg = self._session.next()
        if msg[0] == "obs":
            _, t, ob = msg
            return ob, t, False
        self.stats = msg[1]
        ob = self._last[0] if self._last is not None else np.zeros(self.observation_space.shape)
        return ob, self.scenario.horizon, True

    def _error_term(self, ob):
        return float(np.dot(self.weights, np.abs(ob[-self.n_xbar:]))) if self.n_xbar else 0.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        path = options.get("path")
        if path is None:
            path = int(self.np_random.integers(self.path_low, self.path_high))
        ob, t, done = self._start(path)
        self._last = (ob, t)
        self._done = done
        return ob.copy(), self._info(t)

    def _info(self, t, done=False):
        info = {"t": t, "path": self.path, "transmissions": self.transmissions}
        if done:
            info["stats"] = self.stats
            info["failed"] = bool(self.stats is not None and self.stats.failed_runs > 0)
        return info

    def step(self, action):
        if self._session is None:
            raise RuntimeError("step() before reset()")
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset()")
        a = int(action)
        ob0, t0 = self._last
        self.transmissions += a
        self._session.act.put(a)
        ob, t, done = self._receive()
        # the trapezoid of the weighted |x̄| between the two decisions (none after the last one)
        err = 0.5 * (self._error_term(ob0) + self._error_term(ob)) * (t - t0) if not done else 0.0
        reward = -(err + self.reward_spec.lam * a)
        self._last, self._done = (ob, t), done
        failed = done and self.stats is not None and self.stats.failed_runs > 0
        return ob.copy(), float(reward), bool(failed), bool(done and not failed), self._info(t, done)

    def close(self):
        if self._session is not None:
            self._session.abort()
            self._session = None
        super().close()


class TriggerIntervalEnv(TriggerEnv):
    """The ``Box`` variant: the action is the next transmission interval ``T`` (s), in ``[dt, T_max]``.

    After a transmission the environment transmits at the first grid point where the time since the
    last transmission ``τ`` reaches ``T`` (``τ >= T``, up to ``1e-12`` s) and returns the observation
    at the grid point after it (``τ = dt``: the new ACK is in it). One step spans one interval; the
    reward sums the per-grid-point rewards of :class:`TriggerEnv` over it.
    """

    def __init__(self, scenario="paper/states", reward=Reward(), T_max: float = 1.0, **kw):
        super().__init__(scenario, reward, **kw)
        dt = self.scenario.dt
        if not T_max >= dt:
            raise ValueError(f"T_max: must be >= dt ({dt}), got {T_max}")
        self.action_space = spaces.Box(np.float64(dt), np.float64(T_max), shape=(1,), dtype=np.float64)

    def step(self, action):
        T = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], self.action_space.low[0],
                          self.action_space.high[0]))
        total = 0.0
        while True:
            fire = bool(self._last[0][0] >= T - TIME_EPS)  # τ, the first feature
            ob, r, term, trunc, info = super().step(1 if fire else 0)
            total += r
            if term or trunc or fire:
                return ob, total, term, trunc, info


class TriggerVectorEnv(SyncVectorEnv):
    """``num_envs`` independent paths stepped together (one :class:`TriggerEnv` each, Gymnasium's sync vector)."""

    def __init__(self, scenario="paper/states", num_envs: int = 4, interval: bool = False, **kw):
        scn = _scenario(scenario, kw.pop("overrides", None))
        cls = TriggerIntervalEnv if interval else TriggerEnv
        super().__init__([functools.partial(cls, scn, **kw) for _ in range(int(num_envs))])
