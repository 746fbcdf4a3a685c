"""Robot experiment in MuJoCo (issue 5): model, determinism, sanity, limits, transmissions."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from vnsim.experiments.robots.control import MotionLimits, limit_command, wheel_speeds  # noqa: E402
from vnsim.experiments.robots.model import Pioneer3DX, load_model, robots_mjcf  # noqa: E402
from vnsim.experiments.robots.road import Road  # noqa: E402
from vnsim.experiments.robots.scenario import RobotScenario  # noqa: E402
from vnsim.experiments.robots.sim import simulate_robots  # noqa: E402

SCN = RobotScenario(seconds=5.0, seed=3)


@pytest.fixture(scope="module")
def runs():
    return {s: simulate_robots(SCN, s) for s in ("event", "self")}


def test_import_does_not_need_mujoco():
    code = "import sys, vnsim.experiments.robots as r; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_model_loads():
    p = Pioneer3DX()
    model, data = load_model(robots_mjcf(p, Road(), (0, 0, 0), (-3, -1, 0)))
    assert model.opt.timestep <= 0.002
    assert model.nu == 4  # two wheel actuators per robot
    assert model.body("leader").subtreemass[0] == pytest.approx(9.0)
    assert model.body("follower").subtreemass[0] == pytest.approx(9.0)
    assert np.all(model.actuator_forcerange[:, 1] == p.wheel_torque)
    with pytest.raises(ValueError):
        robots_mjcf(p, Road(), (0, 0, 0), (-3, -1, 0), timestep=0.005)


def test_straight_drive_matches_kinematics():
    """Wheel speeds from the inverse kinematics give the commanded (v, ω) in the physics."""
    p = Pioneer3DX()
    model, data = load_model(robots_mjcf(p, Road(), (0, 0, 0), (-3, -1, 0)))
    data.ctrl[0:2] = wheel_speeds(0.4, 0.5, p.wheel_radius, p.axle_length)
    for _ in range(2000):
        mujoco.mj_step(model, data)
    th = 2 * math.atan2(data.qpos[6], data.qpos[3])
    v = data.qvel[0] * math.cos(th) + data.qvel[1] * math.sin(th)
    assert v == pytest.approx(0.4, abs=0.02)
    assert data.qvel[5] == pytest.approx(0.5, abs=0.03)


def test_deterministic_for_a_seed(runs):
    again = simulate_robots(SCN, "event")
    for name, arr in runs["event"].arrays().items():
        np.testing.assert_array_equal(arr, again.arrays()[name], err_msg=name)
    other = simulate_robots(RobotScenario(seconds=5.0, seed=4), "event")
    assert not np.array_equal(other.alpha_meas, runs["event"].alpha_meas)


@pytest.mark.parametrize("scheme", ["event", "self"])
def test_formation_sane_and_on_road(runs, scheme):
    r = runs[scheme]
    assert np.all((r.L > 0.2) & (r.L < 6.0))
    assert r.L[-1] < r.L[0]  # the follower closes the gap
    hw = SCN.road.half_width
    assert SCN.road.distance(r.leader[:, 0], r.leader[:, 1]).max() < hw
    assert SCN.road.distance(r.follower[:, 0], r.follower[:, 1]).max() < hw
    assert r.saturations == 0
    assert r.M_needed.max() <= SCN.M  # the stated disturbance bound covered the run


@pytest.mark.parametrize("scheme", ["event", "self"])
@pytest.mark.parametrize("who", ["cmd_leader", "cmd_follower"])
def test_commands_respect_motion_limits(runs, scheme, who):
    lim, h = SCN.limits, SCN.sample
    cmd = getattr(runs[scheme], who)[:-1]
    v, w = cmd[:, 0], cmd[:, 1]
    assert np.all(np.abs(v) <= lim.v_max + 1e-12)
    assert np.all(np.abs(w) <= lim.w_max + 1e-12)
    vp = np.concatenate([[0.0], v[:-1]])  # both robots start at rest
    dv = v - vp
    assert np.all(np.abs(dv) <= lim.decel * h + 1e-12)
    speeding_up = (np.abs(v) > np.abs(vp)) & (v * vp >= 0)
    assert np.all(np.abs(dv[speeding_up]) <= lim.accel * h + 1e-12)


def test_limit_command_rules():
    lim = MotionLimits()
    assert limit_command(5.0, 9.0, 0.0, 0.02, lim) == pytest.approx((0.006, lim.w_max))
    assert limit_command(0.0, 0.0, 0.5, 0.02, lim)[0] == pytest.approx(0.5 - 0.012)
    assert limit_command(-1.0, -9.0, 0.0, 0.02, lim) == pytest.approx((-0.006, -lim.w_max))


@pytest.mark.parametrize("scheme", ["event", "self"])
def test_transmissions_recorded(runs, scheme):
    r = runs[scheme]
    assert r.tx[0]  # every scheme transmits at t = 0
    assert r.tx.sum() >= 3
    assert np.all((r.R[r.tx] >= 0) & (r.R[r.tx] <= SCN.quantizer.packets))
    assert np.all(r.R[~r.tx] == -1)
    gaps = np.diff(r.tx_times)
    assert np.all(gaps >= SCN.sample - 1e-9)
    # every transmission time lies on the 20 ms grid
    np.testing.assert_allclose(r.tx_times / SCN.sample, np.round(r.tx_times / SCN.sample), atol=1e-9)


def test_robots_run_the_engines_transmission():
    """At a transmission the robots run SPEC 4 as the engines do (issue 8): the same code, the robots' roles."""
    from vnsim.engine import semantics
    from vnsim.experiments.robots.link import link_functions, robot_measured, robot_trigger_state

    for scheme in ("event", "self"):
        F = link_functions(SCN.channel, SCN.trigger(scheme))
        assert F.transmission.__code__ is semantics.transmission.__code__
        g = F.transmission.__globals__
        assert g["model_trigger_state"].__code__ is robot_trigger_state.__code__
        assert g["model_measured"].__code__ is robot_measured.__code__


def test_box_noise_margin():
    """U = e^{L_e τ}(U⁺ + ν) + (e^{L_e τ} − 1) M / L_e + ν; ν = 0 (every scenario) is Prop. 2 to the bit."""
    from vnsim.codec.quantizer import grow
    from vnsim.engine.semantics import box_half_width
    from vnsim.experiments.robots.link import link_config

    cfg = link_config(SCN, SCN.trigger("self"))
    assert cfg.nu == SCN.nu > 0 and cfg.L_e == pytest.approx(1.2) and cfg.L_w == 1.0
    g = math.exp(cfg.L_e * 0.3)
    assert box_half_width(0.1, 0.3, cfg) == pytest.approx(g * (0.1 + SCN.nu) + (g - 1) * SCN.M / cfg.L_e + SCN.nu,
                                                         rel=1e-14)
    for U, tau in [(0.1, 0.3), (1e-9, 0.02), (np.pi / 2, 0.0), (3.7, 2.5)]:
        assert box_half_width(U, tau, cfg._replace(nu=0.0)) == grow(U, tau, cfg.L_e, 1.0, cfg.M)


def test_st_times_rounded_up_to_the_grid():
    """ST's next time: (TI) at the same state, rounded up to the 20 ms grid, at least one sample ahead."""
    from vnsim.kernel import binding
    from vnsim.experiments.robots.trigger import grid_self_schedule

    trig, ch, h = SCN.trigger("self"), SCN.channel, SCN.sample
    fn = binding.bind(grid_self_schedule, binding.LIBM, {"channel_law": ch.math.law})
    tp, cp, law = trig.params(), ch.params(), np.zeros(ch.packets + 1)
    for k, L, alpha in [(0, 3.0, -0.44), (17, 1.0, 0.0), (250, 0.6, 0.3), (3, 8.0, 1.4)]:
        t = k * h
        t_raw, out_raw = SCN.self_trigger().schedule(ch, np.array([t]), np.array([L]), np.array([alpha]))
        t_next, out = fn(t, L, alpha, tp, cp, law)
        assert out == bool(out_raw[0])
        steps = (t_next - t) / h
        assert steps == pytest.approx(round(steps), abs=1e-9) and round(steps) >= 1
        assert t_raw[0] - 1e-9 <= t_next < max(t_raw[0], t + h) + h


def test_parameter_and_state_layouts_are_generated_from_the_blocks():
    """T_GRID is the slot after every SelfTriggered's parameters (markov and sdebb alike); x's indices are
    RobotState's fields; the roles read x through them."""
    from vnsim.experiments.robots.link import (X_ALPHA, X_ALPHA_MEAS, X_L, X_L_MEAS, RobotState, robot_channel_state,
                                               robot_trigger_state)
    from vnsim.experiments.robots.trigger import T_GRID
    from vnsim.triggers.self_triggered import T_FLOOR, T_LE

    for G in ("markov", "sdebb"):
        scn = RobotScenario(seconds=1.0, G=G, sample=0.04)
        st, tp = scn.self_trigger(), scn.trigger("self").params()
        assert tp.shape == (st.params().size + 1,) and T_GRID == st.params().size
        assert tp[T_GRID] == 0.04 and tp[T_FLOOR] == 0.04 and tp[T_LE] == scn.L_e
        np.testing.assert_array_equal(tp[:T_GRID], st.params())
    x = np.array(RobotState(L=1.0, alpha=2.0, L_meas=3.0, alpha_meas=4.0))
    assert (x[X_L], x[X_ALPHA], x[X_L_MEAS], x[X_ALPHA_MEAS]) == (1.0, 2.0, 3.0, 4.0)
    assert robot_channel_state(x, None) == (1.0, 2.0) and robot_trigger_state(x, None) == (3.0, 4.0)


def test_event_test_reads_range_and_bearing():
    """ET's test is |e| > σ max(|α_m − α_d|, |L_m − L_d|): a range error alone holds it back."""
    from vnsim.experiments.robots.link import link_functions

    trig = SCN.trigger("event")
    F = link_functions(SCN.channel, trig)
    tp = trig.params()
    assert not F.fires(np.array([0.05]), np.array([0.0, 1.0]), tp)  # 0.05 <= 0.1591 · 1 m
    assert F.fires(np.array([0.05]), np.array([0.0, 0.2]), tp)
    assert F.fires(np.array([-0.05]), np.array([0.2, 0.0]), tp)


def test_event_run_fires_exactly_when_the_test_holds(runs):
    """In the ET run, a sample k >= 1 transmits iff the test holds at α̂(t_k^−) (predicted over one sample)."""
    r = runs["event"]
    decay = math.exp(-SCN.K_alpha * SCN.sample)
    ah_minus = SCN.alphad + (r.alpha_hat[:-2] - SCN.alphad) * decay  # α̂(t_k^−), k = 1 .. N − 1
    am, Lm = r.alpha_meas[1:-1], r.L_meas[1:-1]
    test = np.abs(am - ah_minus) > SCN.sigma * np.maximum(np.abs(am - SCN.alphad), np.abs(Lm - SCN.Ld))
    assert test.sum() >= 3
    np.testing.assert_array_equal(r.tx[1:-1], test)


@pytest.mark.slow
def test_run_robots_writes_summary(tmp_path):
    from vnsim.experiments.robots import run_robots

    s = run_robots("both", tmp_path, seconds=2.0, seed=1, animate=False)
    on_disk = json.loads((tmp_path / "robots_summary.json").read_text())
    assert on_disk["schemes"].keys() == {"event", "self"}
    assert s["schemes"]["event"]["transmissions"] == on_disk["schemes"]["event"]["transmissions"]
    assert (tmp_path / "snapshots_self.png").exists() and (tmp_path / "snapshots_event.pdf").exists()
    assert set(s["c8"]) >= {"rule", "event_rises_to_max", "self_falls", "holds"}


@pytest.mark.parametrize("args", [["--trigger", "bogus"], ["--seconds", "0"], ["--seconds", "-1"]])
def test_cli_rejects_bad_arguments(tmp_path, args):
    import typer
    from typer.testing import CliRunner

    from vnsim.experiments.robots.cli import robots_command

    app = typer.Typer()
    app.command()(robots_command)
    res = CliRunner().invoke(app, ["--out", str(tmp_path / "o"), *args])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_cli_without_mujoco(tmp_path, monkeypatch):
    import typer
    from typer.testing import CliRunner

    from vnsim.experiments.robots import experiment
    from vnsim.experiments.robots.cli import robots_command
    from vnsim.experiments.robots.model import MissingMuJoCo

    def missing():
        raise MissingMuJoCo()

    monkeypatch.setattr(experiment, "check_mujoco", missing)
    app = typer.Typer()
    app.command()(robots_command)
    res = CliRunner().invoke(app, ["--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "MuJoCo is not installed" in res.output
    assert not (tmp_path / "o").exists()


def test_alpha_l_keys_come_from_the_one_schema():
    """The robots' α–L keys are the α–L schema's: its defaults but for the robots' stated overrides, and its
    ranges (a bad value names the key); the robots' own checks keep their messages."""
    from vnsim.config.kinds import AlphaLVehicle
    from vnsim.experiments.robots.scenario import ALPHA_L_KEYS, ROBOT_ALPHA_L

    schema = AlphaLVehicle.model_fields
    for key, name in ALPHA_L_KEYS.items():
        assert name in schema, key
        assert getattr(RobotScenario(), key) == ROBOT_ALPHA_L.get(key, schema[name].default), key
    assert (RobotScenario().K_L, RobotScenario().K_alpha) == (1.0, 1.0)  # the schema's, unchanged
    with pytest.raises(ValueError, match=r"L0: Input should be greater than 0 \(got -1.0\)"):
        RobotScenario(L0=-1.0)
    with pytest.raises(ValueError, match=r"alphad_deg: Input should be less than 90"):
        RobotScenario(alphad_deg=95.0)
    with pytest.raises(ValueError, match=r"M is its disturbance.*disturbance: Input should be greater than or equal"):
        RobotScenario(M=-0.1)
    with pytest.raises(ValueError, match=r"^seconds must be > 0, got 0$"):
        RobotScenario(seconds=0)
    with pytest.raises(ValueError, match=r"^G must be 'markov' or 'sdebb', got 'x'$"):
        RobotScenario(G="x")


class _Stop(Exception):
    pass


def test_cli_says_what_it_starts_before_the_first_simulation(tmp_path, monkeypatch):
    """Issue 30 (nothing silent): the lines on stderr are written before the long steps start,
    off a terminal too (CliRunner's streams are not terminals)."""
    import typer
    from typer.testing import CliRunner

    from vnsim.experiments.robots import sim
    from vnsim.experiments.robots.cli import robots_command

    def stop(scn, scheme):  # the first simulation: what the command printed before it is in the output
        raise _Stop

    monkeypatch.setattr(sim, "simulate_robots", stop)
    app = typer.Typer()
    app.command()(robots_command)
    res = CliRunner().invoke(app, ["--out", str(tmp_path / "o"), "--seconds", "1"])
    assert isinstance(res.exception, _Stop)
    assert "robots: event, self, 1 s simulated, seed 0: loading the experiment" in res.output
    assert "robots: event: building the MuJoCo model (compiling its MJCF) and simulating 1 s" in res.output


def test_run_robots_announces_each_stage_before_it_runs(tmp_path, monkeypatch, capsys):
    from vnsim.experiments.robots import experiment, plots, sim

    order = []
    real_sim = sim.simulate_robots

    def spy_sim(scn, scheme):
        order.append(("sim", scheme, capsys.readouterr().err))
        return real_sim(scn, scheme)

    def spy_figs(run, scn, out):
        order.append(("figs", run.scheme, capsys.readouterr().err))
        return []

    monkeypatch.setattr(sim, "simulate_robots", spy_sim)
    monkeypatch.setattr(plots, "snapshot_figures", spy_figs)
    experiment.run_robots("event", tmp_path, seconds=0.2, seed=0, animate=False, progress=True)
    (k0, s0, e0), (k1, s1, e1), (k2, s2, e2) = order
    assert (k0, s0) == ("sim", "event") and "loading the experiment" in e0 and "event: building the MuJoCo" in e0
    assert (k1, s1) == ("figs", "event") and "event: drawing the snapshot figures\n" in e1
    assert (k2, s2) == ("sim", "event") and "with perfect sensors" in e2
