"""Every number of the robot experiment: :class:`RobotScenario` (the blocks, the road, the constants of the bound)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pydantic import ValidationError

from vnsim.channel.gilbert_elliott import GilbertElliott
from vnsim.channel.sdebb import SDEBB
from vnsim.codec.quantizer import BoxQuantizer
from vnsim.config.errors import format_validation_error
from vnsim.config.kinds import AlphaLVehicle
from vnsim.experiments.robots.control import MotionLimits
from vnsim.experiments.robots.model import Pioneer3DX
from vnsim.experiments.robots.road import Road
from vnsim.experiments.robots.trigger import GridSelfTriggered
from vnsim.triggers.event_triggered import EventTriggered
from vnsim.triggers.self_triggered import SelfTriggered

SCHEMES = ("event", "self")
LABELS = {"event": "ET (event-triggered)", "self": "ST (self-triggered)"}

#: The keys the robots share with a scenario file's ``[vehicle] model = "alpha-L"`` table: their name here
#: → in the one α–L schema (:class:`vnsim.config.kinds.AlphaLVehicle`, which holds their ranges and
#: defaults). ``M`` is the schema's ``disturbance``: the stated bound on |Δ| (rad/s) the box grows with.
ALPHA_L_KEYS = {"L0": "L0", "alpha0_deg": "alpha0_deg", "Ld": "Ld", "alphad_deg": "alphad_deg",
                "K_L": "K_L", "K_alpha": "K_alpha", "L_min": "L_min", "M": "disturbance"}
#: Where the robots need other values than the schema's defaults (a scenario file's: 15 m behind
#: at −30°, to 4 m at 20°, L_min = 1 m, no disturbance): two Pioneer 3-DX robots on a road start 3 m
#: apart at −25° and close to 1 m straight behind; ``L_min`` and ``M`` are the constants of the
#: certified error bound (docs/robots.md, :mod:`vnsim.experiments.robots.sim`). The gains ``K_L`` and
#: ``K_alpha`` are the schema's.
ROBOT_ALPHA_L = {"L0": 3.0, "alpha0_deg": -25.0, "Ld": 1.0, "alphad_deg": 0.0, "L_min": 0.5, "M": 0.4}


def _alpha_l(key: str) -> float:
    """The robots' default of the α–L key ``key``: its :data:`ROBOT_ALPHA_L` entry, else the schema's."""
    return ROBOT_ALPHA_L.get(key, AlphaLVehicle.model_fields[ALPHA_L_KEYS[key]].default)


@dataclass(frozen=True)
class RobotScenario:
    """Every number of the robot experiment (SI units, angles in rad unless ``_deg``).

    Parameters
    ----------
    seconds : horizon (s); sample : control and sampling period (s), 20 ms;
    physics_dt : MuJoCo step (s), <= 2 ms; seed : root of the channel draws
    robot, limits, road : the blocks
    cruise : leader cruise speed (m/s); lookahead : pure-pursuit look-ahead (m)
    L0, alpha0_deg : initial formation (m, deg); the follower heads along the road
    Ld, alphad_deg : set-point (m, deg); K_L, K_alpha : gains of eq:control (1/s)
        (these, ``L_min`` and ``M``: the α–L keys, :data:`ALPHA_L_KEYS`, checked by the α–L schema;
        defaults: :data:`ROBOT_ALPHA_L`, else the schema's)
    channel, quantizer : Gilbert–Elliott channel and box quantizer
    sigma : ET threshold; G : ST's ``"markov"`` or ``"sdebb"``
    v1_max, L_min, M : constants of the certified error bound (module docstring)
    c : margin of (TI); with ``c = 0`` the box's expected contraction ``G e^{L_e T}`` is exactly 1,
        so with ``M > 0`` it would not stay bounded; ``c = 0.5`` gives ``(1 + c) G / (G + c) ≈ 0.29``
        at the set-point
    noise_alpha_deg, noise_L : bounds of the uniform sensor noise on the measured ``α`` (leader's
        bearing sensor) and ``L`` (range, used by both robots); 0 gives perfect sensors
    formation_L, formation_alpha_deg, formation_hold : "formation reached" when
        ``|L − L_d| < formation_L`` and ``|α − α_d| < formation_alpha_deg`` hold for ``formation_hold`` s
    """

    seconds: float = 20.0
    sample: float = 0.02
    physics_dt: float = 0.001
    seed: int = 0
    robot: Pioneer3DX = field(default_factory=Pioneer3DX)
    limits: MotionLimits = field(default_factory=MotionLimits)
    road: Road = field(default_factory=Road)
    cruise: float = 0.5
    lookahead: float = 0.8
    L0: float = _alpha_l("L0")
    alpha0_deg: float = _alpha_l("alpha0_deg")
    Ld: float = _alpha_l("Ld")
    alphad_deg: float = _alpha_l("alphad_deg")
    K_L: float = _alpha_l("K_L")
    K_alpha: float = _alpha_l("K_alpha")
    channel: GilbertElliott = field(default_factory=GilbertElliott)
    quantizer: BoxQuantizer = field(default_factory=BoxQuantizer)
    sigma: float = 0.1591
    G: str = "markov"
    v1_max: float = 0.6
    L_min: float = _alpha_l("L_min")
    M: float = _alpha_l("M")
    c: float = 0.5
    noise_alpha_deg: float = 0.5
    noise_L: float = 0.01
    formation_L: float = 0.1
    formation_alpha_deg: float = 5.0
    formation_hold: float = 1.0

    def __post_init__(self):
        if not self.seconds > 0:
            raise ValueError(f"seconds must be > 0, got {self.seconds}")
        if not 0 < self.physics_dt <= 0.002:
            raise ValueError(f"physics_dt must be in (0, 0.002] s, got {self.physics_dt}")
        ratio = self.sample / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError("sample must be a whole number of physics steps")
        if self.G not in ("markov", "sdebb"):
            raise ValueError(f"G must be 'markov' or 'sdebb', got {self.G!r}")
        if self.channel.packets != self.quantizer.packets:
            raise ValueError(f"channel packets ({self.channel.packets}) and quantizer packets "
                             f"({self.quantizer.packets}) differ")
        keys = {ALPHA_L_KEYS[k]: getattr(self, k) for k in ALPHA_L_KEYS}
        try:  # the α–L keys are held to the ranges a scenario file's are
            AlphaLVehicle.model_validate({"model": "alpha-L", **keys})
        except ValidationError as exc:
            raise ValueError("α–L keys (vnsim.config.kinds.AlphaLVehicle; M is its disturbance): "
                             + format_validation_error(exc, AlphaLVehicle)) from None

    @property
    def alphad(self) -> float:
        return math.radians(self.alphad_deg)

    @property
    def d(self) -> float:
        return self.robot.front

    @property
    def nu(self) -> float:
        """Bound on the bearing-measurement noise (rad)."""
        return math.radians(self.noise_alpha_deg)

    @property
    def L_e(self) -> float:
        """Certified ``L_e = v1_max / L_min`` (1/s), see the module docstring."""
        return self.v1_max / self.L_min

    @property
    def n_samples(self) -> int:
        return int(round(self.seconds / self.sample))

    def initial_poses(self):
        """Leader at the origin heading +x; follower's front ``L0`` behind at bearing ``α0``.

        ``α = θ1 − β`` with ``β`` the line of sight from the follower's front to the
        leader (:func:`vnsim.dynamics.unicycles.relative_pose`), so with ``θ1 = 0`` the
        front point is ``P1 − L0 (cos β, sin β)``, ``β = −α0``. The follower heads along
        the road (``θ2 = 0``), its centre ``d`` behind its front.
        """
        beta = -math.radians(self.alpha0_deg)
        fx, fy = -self.L0 * math.cos(beta), -self.L0 * math.sin(beta)
        return (0.0, 0.0, 0.0), (fx - self.d, fy, 0.0)

    def self_trigger(self) -> SelfTriggered:
        return SelfTriggered(name="ST", G=self.G, L_e=self.L_e, rho=1.0, c=self.c, T_floor=self.sample,
                             sdebb=SDEBB(power=self.channel.power, packets=self.quantizer.packets))

    def trigger(self, scheme: str):
        """The trigger block of ``scheme``: ET checked every sample, or ST on the sampling grid."""
        if scheme == "event":
            return EventTriggered(name="ET", sigma=self.sigma)
        return GridSelfTriggered(self.self_trigger(), self.sample)
