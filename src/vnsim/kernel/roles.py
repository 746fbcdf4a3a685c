"""The roles: the names through which the engines and the block math call the scenario's blocks.

A role is a function (or, for the lane sizes, an integer) that the binding
(:func:`vnsim.kernel.binding.bind`) supplies per scenario: ``model_rhs`` is the model's
right-hand side, ``channel_law`` the channel's packet law, and so on. This module is the
contract: each role's name, its arguments and what it does, in one place. Code that calls
a role imports it from here by name (``from vnsim.kernel.roles import model_rhs``), so
that readers and IDEs find the contract; the object imported is a placeholder that says,
if called unbound, which role it is. ``bind`` replaces every role a function uses by the
one supplied, and refuses a function that uses a role the binding does not supply.

The blocks provide the roles through their ``math`` records (:class:`vnsim.dynamics.base.ModelMath`,
:class:`vnsim.channel.base.ChannelMath`, :class:`vnsim.triggers.base.TriggerMath`);
:func:`vnsim.engine.semantics.roles` maps them to these names.

*Hooks* are different: functions of the engine's semantics that a client may replace by
its own (the live vehicle sends transmissions over UDP instead of drawing them). They are
declared here too (:data:`HOOKS`), so a renamed function is an error, not a silent no-op.
"""

from __future__ import annotations

from typing import NamedTuple


class RoleError(LookupError):
    """A role called without a binding, or a binding that does not supply a role a function uses."""


class Role(NamedTuple):
    """One role: its name, its arguments and what it does."""

    name: str
    args: tuple[str, ...]
    doc: str


def _placeholder(role: Role):
    def fn(*args):
        raise RoleError(f"{role.name}({', '.join(role.args)}) is a role: it has no body until "
                        "vnsim.kernel.binding.bind supplies the scenario's block (call the bound copy)")

    fn.__name__ = fn.__qualname__ = role.name
    fn.__doc__ = role.doc
    fn._vnsim_role = role
    return fn


class _Size(int):
    """A lane size (a compile-time integer of a kernel variant); 0 until bound."""

    _vnsim_role: Role


def _size(role: Role) -> _Size:
    s = _Size(0)
    s._vnsim_role = role
    return s


#: every role, by name
ROLES: dict[str, Role] = {r.name: r for r in (
    Role("model_rhs", ("x", "xh", "w", "p", "out"), "ẋ = f(x, x̂, w) into ``out`` (the plant with its controller)."),
    Role("model_predictor", ("x", "xh", "p", "out"), "dx̂/dt, the decoder's prediction between transmissions, into ``out``."),
    Role("model_measured", ("x", "p", "out"), "y, the quantities the encoder transmits, into ``out``."),
    Role("model_outputs", ("x", "p", "out"), "The outputs the metrics track, into ``out``."),
    Role("model_channel_state", ("x", "p"), "``(L, α)``: distance and antenna bearing of the (first) link."),
    Role("model_trigger_state", ("x", "p"), "``(L, α)`` the trigger reads at t_k (the channel state)."),
    Role("model_link_state", ("x", "p", "l"), "``(L, α)`` of link ``l``."),
    Role("model_broken", ("x", "p"), "A positive number where the model is not defined (a failure), else 0."),
    Role("model_on_reception", ("x", "p", "l", "R", "U"),
         "Told the packets ``R`` link ``l`` delivered and U(t_k⁺); may write states the receiver keeps."),
    Role("channel_init", ("L", "alpha", "u", "cp"), "The channel's state at t = 0 (e.g. Gilbert–Elliott good/bad)."),
    Role("channel_packets", ("L", "alpha", "L_prev", "alpha_prev", "gap", "g", "u", "cp", "X"),
         "The receptions of one transmission into ``X`` and the channel state after it."),
    Role("channel_law", ("L", "alpha", "cp", "law"), "The law of the packet count R at channel state ``(L, α)`` into ``law``."),
    Role("trigger_schedule", ("t", "L", "alpha", "tp", "cp", "law"),
         "``(t_next, outside)``: the next transmission time after one at ``t``."),
    Role("trigger_fires", ("e", "xbar", "tp"), "Whether the grid test fires (event-triggered schemes)."),
    Role("trigger_decide", ("e", "xbar", "tp", "cfg", "t", "x", "mp", "l", "lk", "ob"),
         "The grid test with all the encoder knows (the link state ``lk``; ``ob`` the observation's work array)."),
    Role("encoder_observe", ("cfg", "t", "x", "mp", "l", "e", "xbar", "lk", "ob"),
         "The encoder's observation on link ``l`` at grid time ``t`` into ``ob`` (the engine's ``observe``)."),
    Role("stack_empty", ("n",), "A float64 array of compile-time length ``n`` (on the stack when compiled)."),
    Role("N_STATE", (), "Lane size: components of x."),
    Role("N_TX", (), "Lane size: transmitted components (y, x̂)."),
    Role("N_DIST", (), "Lane size: disturbance components w."),
    Role("N_OUT", (), "Lane size: outputs."),
    Role("N_XBAR", (), "Lane size: the set-point errors a link's trigger reads."),
    Role("N_OBS", (), "Lane size: features of the encoder's observation (the policy trigger's input)."),
)}

#: functions of :mod:`vnsim.engine.semantics` and the channel base that a client may replace by name
HOOKS = ("link_transmission", "grid_check", "deliver")

# one name per role (explicit, so that readers and IDEs can follow an import to its contract)
model_rhs = _placeholder(ROLES["model_rhs"])
model_predictor = _placeholder(ROLES["model_predictor"])
model_measured = _placeholder(ROLES["model_measured"])
model_outputs = _placeholder(ROLES["model_outputs"])
model_channel_state = _placeholder(ROLES["model_channel_state"])
model_trigger_state = _placeholder(ROLES["model_trigger_state"])
model_link_state = _placeholder(ROLES["model_link_state"])
model_broken = _placeholder(ROLES["model_broken"])
model_on_reception = _placeholder(ROLES["model_on_reception"])
channel_init = _placeholder(ROLES["channel_init"])
channel_packets = _placeholder(ROLES["channel_packets"])
channel_law = _placeholder(ROLES["channel_law"])
trigger_schedule = _placeholder(ROLES["trigger_schedule"])
trigger_fires = _placeholder(ROLES["trigger_fires"])
trigger_decide = _placeholder(ROLES["trigger_decide"])
encoder_observe = _placeholder(ROLES["encoder_observe"])
stack_empty = _placeholder(ROLES["stack_empty"])
N_STATE = _size(ROLES["N_STATE"])
N_TX = _size(ROLES["N_TX"])
N_DIST = _size(ROLES["N_DIST"])
N_OUT = _size(ROLES["N_OUT"])
N_XBAR = _size(ROLES["N_XBAR"])
N_OBS = _size(ROLES["N_OBS"])


def role_of(v) -> Role | None:
    """The role ``v`` is the placeholder of, or None."""
    return getattr(v, "_vnsim_role", None) if callable(v) or isinstance(v, _Size) else None


__all__ = ["HOOKS", "ROLES", "Role", "RoleError", "role_of", *ROLES]
