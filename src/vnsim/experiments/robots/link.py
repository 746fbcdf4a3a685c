"""The robots' link: the docs/semantics.md#one-path sequence bound to what the robots measure.

The engines build :class:`~vnsim.engine.semantics.SimConfig`, :class:`~vnsim.engine.semantics.Inputs` and
their bound functions from a :class:`~vnsim.scenario.Scenario` (``semantics.config``, ``semantics.inputs``,
``reference.bound_functions``). The robots have no :class:`~vnsim.dynamics.base.VehicleModel` (MuJoCo moves
them) and bind a role the engines' ``semantics.roles`` cannot express (``model_trigger_state``: the measured
state, not the channel's), so the three are built here, from :class:`RobotScenario`, with the same types.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from vnsim.channel.base import HALF_PI
from vnsim.codec.quantizer import quantizer_params
from vnsim.engine import semantics
from vnsim.kernel import binding
from vnsim.experiments.robots.scenario import RobotScenario
from vnsim.metrics import RATE_BIN


class RobotState(NamedTuple):
    """What the docs/semantics.md#one-path sequence reads of the robots at a sample: the state ``x`` (m, rad)."""

    L: float  # true range
    alpha: float  # true bearing
    L_meas: float  # measured range
    alpha_meas: float  # measured bearing


#: Indices into ``x`` (a float array laid out as :class:`RobotState`), generated from its field names: the
#: roles below index the array (the bound functions take arrays), the loop fills it from a RobotState.
X_L, X_ALPHA, X_L_MEAS, X_ALPHA_MEAS = (RobotState._fields.index(f) for f in ("L", "alpha", "L_meas", "alpha_meas"))
N_STATE = len(RobotState._fields)


def robot_channel_state(x, p):
    """Role ``model_channel_state``: the true ``(L, α)``, the geometry the physical channel sees."""
    return x[X_L], x[X_ALPHA]


def robot_measured(x, p, out):
    """Role ``model_measured``: the measured bearing ``α_m``, what the encoder quantizes."""
    out[0] = x[X_ALPHA_MEAS]


def robot_trigger_state(x, p):
    """Role ``model_trigger_state``: the measured ``(L_m, α_m)``, all the leader's trigger knows."""
    return x[X_L_MEAS], x[X_ALPHA_MEAS]


def link_config(scn: RobotScenario, trigger) -> semantics.SimConfig:
    """The scalars :func:`~vnsim.engine.semantics.transmission` reads, for the robots.

    One path on the sampling grid; the certified constants ``L_e = v1_max / L_min``,
    ``L_w = 1``, ``M`` and the sensor-noise margin ``ν`` of the box (module docstring).
    The robots never stop a run, so ``lost_link_s`` is infinite.
    """
    q = scn.quantizer
    return semantics.SimConfig(
        seed=int(scn.seed), n_steps=scn.n_samples, dt=float(scn.sample), horizon=float(scn.seconds),
        lost_link_s=math.inf, n_rate=int(np.ceil(scn.seconds / RATE_BIN - 1e-9)), n_state=N_STATE, n_tx=1, n_out=2,
        n_dist=0, packets=int(q.packets), U0=float(q.U0), L_e=float(scn.L_e), L_w=1.0, M=float(scn.M),
        checks_grid=bool(type(trigger).checks_grid), stab_m=0, nu=float(scn.nu))


def link_inputs(scn: RobotScenario, trigger) -> semantics.Inputs:
    """The arrays :func:`~vnsim.engine.semantics.transmission` reads, for the robots.

    ``bounds``: a reception proves ``|α| < π/2``, so the measured ``α_m`` lies within
    ``π/2 + ν`` (read only with ``quantizer.bound = "antenna"``). ``x0`` is NaN: the
    robots' state comes from MuJoCo.
    """
    ch = scn.channel
    return semantics.Inputs(
        mp=np.zeros(0), cp=np.ascontiguousarray(ch.params(), dtype=np.float64), qp=quantizer_params(scn.quantizer),
        tp=np.ascontiguousarray(trigger.params(), dtype=np.float64),
        fades=np.array(ch.fades, dtype=np.float64).reshape(-1, 2),
        bounds=np.array([[-HALF_PI - scn.nu, HALF_PI + scn.nu]]), x0=np.full(N_STATE, np.nan), xh0=np.zeros(1),
        setpoint=np.array([scn.Ld, scn.alphad]), weights=np.ones(2))


_BOUND: dict = {}


def link_functions(channel, trigger) -> SimpleNamespace:
    """The docs/semantics.md#one-path steps bound to the robots' roles and blocks (NumPy with libm, as the reference engine)."""
    classes = (type(channel), type(trigger))
    if classes not in _BOUND:
        cm, tm = type(channel).math, type(trigger).math
        roles = dict(model_channel_state=robot_channel_state, model_measured=robot_measured,
                     model_trigger_state=robot_trigger_state, channel_init=cm.init, channel_packets=cm.packets,
                     channel_law=cm.law, trigger_schedule=tm.schedule, trigger_fires=tm.fires)
        memo: dict = {}

        def b(fn):
            return binding.bind(fn, binding.LIBM, roles, _memo=memo)

        _BOUND[classes] = SimpleNamespace(
            transmission=b(semantics.transmission), start_link=b(semantics.start_link),
            box_half_width=b(semantics.box_half_width), measured=b(robot_measured), fires=b(tm.fires))
    return _BOUND[classes]
