"""What the robot experiment measures: transmission rates, formation time, the C8 verdict.

Definitions (also in ``docs/robots.md``)
----------------------------------------
* **Transmission frequency** at sample ``t``: transmissions in the window
  ``(t − 1 s, t]`` divided by 1 s (the window is not yet full during the first
  second). Its grid maximum is ``1 / sample`` = 50 /s.
* **Formation reached** at ``t_f``: the first sample from which
  ``|L − L_d| < 0.1 m`` and ``|α − α_d| < 5°`` (true, not measured, values) hold
  without a break for 1 s.
* **Rates before / after**: transmissions in ``[0, t_f)`` divided by ``t_f``, and
  in ``[t_f, T)`` divided by ``T − t_f``.
* **C8 rule** (docs/claims.md#claims: "ET's transmission rate rises to its maximum once in
  formation; ST's falls"):
  ET passes when its rate after ``t_f`` exceeds its rate before *and* its
  1-s window rate after ``t_f`` reaches at least 90 % of the grid maximum;
  ST passes when its rate after ``t_f`` is below its rate before. C8 holds
  when both pass; it is undetermined when a scheme never reaches formation.
"""

from __future__ import annotations

import math

import numpy as np

from vnsim.experiments.robots.run import RobotRun
from vnsim.experiments.robots.scenario import RobotScenario

#: Fraction of the grid maximum that counts as "its maximum" in the C8 rule.
MAX_FRACTION = 0.9


def window_rate(run: RobotRun, window: float = 1.0) -> np.ndarray:
    """Transmissions per second in the sliding window ``(t − window, t]`` at every sample."""
    h = run.t[1] - run.t[0]
    n = int(round(window / h))
    c = np.concatenate([[0], np.cumsum(run.tx)])
    k = np.arange(len(run.t))
    return (c[k + 1] - c[np.maximum(k + 1 - n, 0)]) / window


def formation_time(run: RobotRun, scn: RobotScenario) -> float | None:
    """First sample time from which the formation tolerance holds for ``formation_hold`` s, else None."""
    ok = (np.abs(run.L - scn.Ld) < scn.formation_L) & \
         (np.abs(np.rad2deg(run.alpha - scn.alphad)) < scn.formation_alpha_deg)
    n = int(round(scn.formation_hold / scn.sample))
    # run length of consecutive ``ok`` samples starting at each index
    run_len = np.zeros(len(ok) + 1, np.int64)
    for i in range(len(ok) - 1, -1, -1):
        run_len[i] = run_len[i + 1] + 1 if ok[i] else 0
    hits = np.flatnonzero(run_len[:-1] > n)
    return float(run.t[hits[0]]) if hits.size else None


def run_summary(run: RobotRun, scn: RobotScenario) -> dict:
    """Per-scheme numbers for ``robots_summary.json`` (seconds, metres, degrees)."""
    T = scn.seconds
    t_tx = run.tx_times
    tf = formation_time(run, scn)
    rate = window_rate(run)
    grid_max = 1.0 / scn.sample
    out = {
        "transmissions": int(run.tx.sum()),
        "rate_overall": float(len(t_tx) / T),
        "formation_time": tf,
        "rate_before": None, "rate_after": None,
        "peak_window_rate_after": None, "median_window_rate_after": None,
        "received_mean": float(run.R[run.tx].mean()) if run.tx.any() else None,
        "received_zero_fraction": float(np.mean(run.R[run.tx] == 0)) if run.tx.any() else None,
        "saturations": int(run.saturations),
        "ST_outside_omega": int(run.outside_omega),
        "M_needed_max": float(run.M_needed.max()),
        "M_needed_max_time": float(run.t[int(run.M_needed.argmax())]),
        "min_L": float(np.min(run.L)),
        "max_lateral_leader": float(scn.road.distance(run.leader[:, 0], run.leader[:, 1]).max()),
        "max_lateral_follower": float(scn.road.distance(run.follower[:, 0], run.follower[:, 1]).max()),
        "final": {"L": float(run.L[-1]), "alpha_deg": float(np.rad2deg(run.alpha[-1]))},
        "tracking_error": {
            "L": float(np.trapezoid(np.abs(run.L - scn.Ld), run.t) / T),
            "alpha_deg": float(np.rad2deg(np.trapezoid(np.abs(run.alpha - scn.alphad), run.t)) / T),
        },
    }
    if tf is not None:
        before = np.sum(t_tx < tf - 1e-9)
        after = len(t_tx) - before
        out["rate_before"] = float(before / tf) if tf > 0 else None
        out["rate_after"] = float(after / (T - tf)) if T > tf else None
        sel = run.t >= tf
        out["peak_window_rate_after"] = float(rate[sel].max())
        out["median_window_rate_after"] = float(np.median(rate[sel]))
        out["fraction_at_grid_max_after"] = float(np.mean(rate[sel] >= MAX_FRACTION * grid_max))
    return out


def c8_verdict(schemes: dict, scn: RobotScenario) -> dict:
    """Apply the written C8 rule (module docstring) to the per-scheme summaries."""
    grid_max = 1.0 / scn.sample
    rule = ("ET: rate_after > rate_before and peak 1-s window rate after formation >= "
            f"{MAX_FRACTION:.0%} of 1/sample ({MAX_FRACTION * grid_max:.0f} /s); "
            "ST: rate_after < rate_before; C8 holds when both pass")
    res = {"rule": rule, "event_rises_to_max": None, "self_falls": None, "holds": None}
    et, st = schemes.get("event"), schemes.get("self")
    if et is not None and et["rate_after"] is not None and et["rate_before"] is not None:
        res["event_rises_to_max"] = bool(et["rate_after"] > et["rate_before"]
                                         and et["peak_window_rate_after"] >= MAX_FRACTION * grid_max)
    if st is not None and st["rate_after"] is not None and st["rate_before"] is not None:
        res["self_falls"] = bool(st["rate_after"] < st["rate_before"])
    if res["event_rises_to_max"] is not None and res["self_falls"] is not None:
        res["holds"] = res["event_rises_to_max"] and res["self_falls"]
    return res


def scenario_record(scn: RobotScenario) -> dict:
    """The resolved numbers of the scenario (units in the key names)."""
    p, lim, road = scn.robot, scn.limits, scn.road
    return {
        "seconds": scn.seconds, "sample_s": scn.sample, "physics_dt_s": scn.physics_dt, "seed": scn.seed,
        "robot": {"length_m": p.length, "width_m": p.width, "mass_kg": p.mass, "d_m": p.front,
                  "wheel_diameter_m": p.wheel_diameter, "axle_length_m": p.axle_length,
                  "wheel_torque_Nm": p.wheel_torque, "wheel_kv_Nms": p.wheel_kv},
        "limits": {"v_max_m_s": lim.v_max, "w_max_deg_s": math.degrees(lim.w_max),
                   "accel_m_s2": lim.accel, "decel_m_s2": lim.decel},
        "road": {"x0_m": road.x0, "curve_start_x_m": road.straight1_end, "curve_radius_m": road.radius,
                 "curve_deg": 90.0, "straight2_m": road.straight2, "half_width_m": road.half_width},
        "leader": {"cruise_m_s": scn.cruise, "pure_pursuit_lookahead_m": scn.lookahead},
        "formation": {"L0_m": scn.L0, "alpha0_deg": scn.alpha0_deg, "Ld_m": scn.Ld,
                      "alphad_deg": scn.alphad_deg, "K_L": scn.K_L, "K_alpha": scn.K_alpha},
        "channel": {"model": "gilbert-elliott", "power": scn.channel.power, "packets": scn.quantizer.packets,
                    "received": scn.channel.received, "slot_s": scn.channel.slot},
        "quantizer": {"U0_rad": scn.quantizer.U0, "U_min_rad": scn.quantizer.U_min},
        "triggers": {"event": {"sigma": scn.sigma},
                     "self": {"G": scn.G, "L_e": scn.L_e, "v1_max_m_s": scn.v1_max, "L_min_m": scn.L_min,
                              "M_rad_s": scn.M, "rho": 1.0, "c": scn.c}},
        "sensors": {"noise_alpha_deg": scn.noise_alpha_deg, "noise_L_m": scn.noise_L},
        "formation_rule": {"L_tol_m": scn.formation_L, "alpha_tol_deg": scn.formation_alpha_deg,
                           "hold_s": scn.formation_hold},
    }
