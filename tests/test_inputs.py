"""Bad inputs of an audit (issue 11): each gets a clear error or warning, never a traceback.

One test per case of the issue: input file → exit status, a message naming the
key and the file, nothing written in ``--out``. Then a property test that
mutates valid scenario dicts and checks that each either validates and builds
or raises :class:`ConfigError` naming a key — never another exception.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import edit, small_scenario_toml, write
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import vnsim.cli as cli
from vnsim.cli import app
from vnsim.codec import BoxQuantizer
from vnsim.config import MAX_RUNS, ConfigError, parse_config, read_config
from vnsim.metrics import PathAccumulators, SchemeStats, exact_sum, from_fixed

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

ALPHA_L = small_scenario_toml(name="small", horizon=0.2, runs=2, sample_paths=1)

LINEAR = """
[scenario]
name = "lin"
horizon = 0.2
runs = 2
sample_paths = 1
[vehicle]
model = "linear"
A = [[0.0, 1.0], [-1.0, -1.0]]
B = [[0.0], [1.0]]
K = [[1.0, 1.0]]
x0 = [2.0, -1.0]
[channel]
model = "ideal"
[[trigger]]
name = "ET"
kind = "event"
"""


def _refused(tmp_path, text, key, *words, command="run"):
    """``vnsim run FILE --out OUT`` exits 2 with one line naming ``key`` and FILE; OUT is not created."""
    p = write(tmp_path, text)
    out = tmp_path / "out"
    args = [command, str(p)] + (["--out", str(out), "--engine", "reference"] if command == "run" else [])
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert key in res.output and str(p) in res.output, res.output
    for w in words:
        assert w in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1, res.output
    assert not out.exists()
    return res.output


# --- case 1: U0 below U_min --------------------------------------------------------------------
def test_U0_below_U_min_is_refused(tmp_path):
    _refused(tmp_path, ALPHA_L + "[quantizer]\nU0 = 1.0\nU_min = 10.0\n", "quantizer.U0", "U_min")
    # the model's default U0 (π/2) against a too large floor names the default
    msg = _refused(tmp_path, ALPHA_L + "[quantizer]\nU_min = 10.0\n", "quantizer.U0", "default")
    assert "1.5708" in msg


# --- case 2: matrices of the linear model, the certified L_e -------------------------------------
@pytest.mark.parametrize("old, new, key", [
    ("[-1.0, -1.0]]", "[0.0]]", "vehicle.A"),                               # ragged
    ("K = [[1.0, 1.0]]", "K = [[1.0, 1.0, 1.0]]", "vehicle.K"),             # 1×3, must be 1×2
    ("B = [[0.0], [1.0]]", "B = [[0.0], [1.0], [2.0]]", "vehicle.B"),       # 3 rows, n = 2
    ("x0 = [2.0, -1.0]", "x0 = [2.0, -1.0, 0.0]", "vehicle.A"),             # n = 3 from x0
    ("x0 = [2.0, -1.0]", "x0 = []", "vehicle.x0"),
    ("B = [[0.0], [1.0]]", "B = [[], []]", "vehicle.B"),
])
def test_linear_shapes_name_the_matrix_and_file(tmp_path, old, new, key):
    msg = _refused(tmp_path, edit(LINEAR, old, new), key)
    assert "inhomogeneous" not in msg


def test_zero_certified_L_e_names_key_and_file(tmp_path):
    text = edit(ALPHA_L, 'model = "alpha-L"', 'model = "alpha-L"\nleader_speed_gain = 0.0\nleader_turn_gain = 0.0')
    _refused(tmp_path, text, "trigger[0].L_e", "L_e > 0")


def test_non_finite_certified_bound_is_refused(tmp_path):
    text = edit(ALPHA_L, 'model = "alpha-L"', 'model = "alpha-L"\nleader_speed_gain = 1e308\nleader_turn_gain = 1e308')
    _refused(tmp_path, text, "vehicle", "not finite")


# --- case 3: overflow is a failed run, never a crash ---------------------------------------------
def test_exact_sum_takes_every_finite_float():
    big = np.finfo(float).max
    assert exact_sum([big, -big, 0.25]) == 2**58           # exact, no OverflowError
    assert from_fixed(exact_sum([big, big])) == math.inf    # beyond the float range: ±inf, no crash
    assert from_fixed(exact_sum([1e300, 1e300])) == 2e300
    assert from_fixed(exact_sum([0.1] * 10)) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError, match="non-finite"):
        exact_sum([np.inf])


def _stats(err_integral, failed=None):
    acc = PathAccumulators(n_paths=len(err_integral), n_out=2, packets=4, n_grid=3, n_rate_bins=2)
    acc.abs_error_integral[:] = err_integral
    n = len(err_integral)
    meta = dict(name="ET", kind="event", horizon=2.0, dt=0.1, packets=4, output_names=("x1", "x2"),
                output_units=("", ""))
    failed = np.zeros(n, bool) if failed is None else np.asarray(failed)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning either
        return SchemeStats.from_paths(meta, acc, failed, np.full(n, np.nan), np.full(n, "", dtype=object),
                                      np.zeros((n, 2)), [])


def test_non_finite_accumulators_fail_the_path():
    # 1e200 is finite but its square (the CI's sum of squares) overflows; inf is not finite at all
    s = _stats([[1.0, 2.0], [1e200, 0.0], [np.inf, 0.0], [3.0, 4.0]], failed=[False, False, False, True])
    assert (s.runs, s.failed_runs) == (4, 3)
    assert s.failure_reasons == {"non-finite": 2, "": 1}
    assert sorted(s.failure_times)[:2] == [2.0, 2.0]  # detected at the end of the run
    mean, ci = s.tracking_error()
    assert mean.tolist() == [0.5, 1.0]  # the one survivor, divided by the horizon


@pytest.mark.parametrize("new", ["x0 = [1e160, -1.0]", "x0 = [2.0, -1.0]\ndisturbance = 1e300"])
def test_overflowing_run_is_written_with_failed_paths(tmp_path, new):
    text = edit(LINEAR, "x0 = [2.0, -1.0]", new)
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(write(tmp_path, text)), "--out", str(out), "--engine", "reference"])
    assert res.exit_code in (0, 3), res.output  # finished (3: it saturated on the way)
    s = json.loads((out / "summary.json").read_text())["schemes"]["ET"]
    assert s["failed_runs"] == s["runs"] == 2
    assert set(s["failure_reasons"]) <= {"non-finite", "undefined"}


# --- case 5: rich markup must not swallow brackets -----------------------------------------------
def test_robots_without_mujoco_shows_the_extra(tmp_path, monkeypatch):
    pytest.importorskip("vnsim.experiments.robots.cli")
    from vnsim.experiments.robots import experiment
    from vnsim.experiments.robots.model import MissingMuJoCo

    def missing(*a, **k):
        raise MissingMuJoCo()

    # the command imports the experiment when it runs (vnsim --help does not): patched where it lives
    monkeypatch.setattr(experiment, "run_robots", missing)
    res = runner.invoke(app, ["robots", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "pip install 'vnsim[robots]'" in res.output, res.output


def test_error_lines_print_brackets_literally(tmp_path):
    # a file name with a bracketed word: rich would take "[robots]" for a style tag
    p = tmp_path / "[robots].toml"
    p.write_text(ALPHA_L + "[quantizer]\nU0 = 1.0\nU_min = 10.0\n")
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "[robots].toml" in res.output, res.output


# --- case 6: likely mistakes, errors or warnings -------------------------------------------------
@pytest.mark.parametrize("extra, key", [
    ("[[channel.deep_fade]]\nstart = 5.0\nduration = 0.5\n", "channel.deep_fade[0].start"),
    ("[[trigger]]\nname = \"P\"\nkind = \"periodic\"\nperiod = 0.5\n", "trigger[2].period"),
    ("[quantizer]\nzoom_factor = 3.0\n", "quantizer.zoom_factor"),
])
def test_likely_mistakes_are_warnings(tmp_path, extra, key):
    text = ALPHA_L + extra
    cfg = parse_config(tomllib.loads(text), "w.toml")
    assert [m.split(":")[0] for m in cfg.likely_mistakes()] == [key]
    # the command line shows it on stderr and goes on (design: no simulation needed)
    res = runner.invoke(app, ["design", str(write(tmp_path, text))])
    assert res.exit_code == 0, res.output
    assert f"warning: {key}" in res.stderr


def test_T_floor_beyond_horizon_is_a_warning():
    cfg = parse_config(tomllib.loads(edit(ALPHA_L, "c = 3.33717", "c = 3.33717\nT_floor = 0.5")), "w.toml")
    assert [m.split(":")[0] for m in cfg.likely_mistakes()] == ["trigger[0].T_floor"]
    assert parse_config(tomllib.loads(ALPHA_L), "ok.toml").likely_mistakes() == []


@pytest.mark.parametrize("old, new, key", [
    ('name = "ET"', 'name = ""', "trigger[1].name"),
    ('name = "ET"', 'name = "  "', "trigger[1].name"),
    ('kind = "event"', 'kind = "periodic"\nperiod = 1e-300', "trigger[1].period"),  # would never advance t
    ("runs = 2", "runs = 2_000_000_000", "scenario.runs"),
])
def test_mistakes_that_are_errors(tmp_path, old, new, key):
    _refused(tmp_path, edit(ALPHA_L, old, new), key)


def test_runs_option_has_an_upper_bound(tmp_path):
    p = write(tmp_path, ALPHA_L)
    for cmd in (["run", str(p), "--out", str(tmp_path / "o")], ["reproduce", "--out", str(tmp_path / "o")]):
        res = runner.invoke(app, [*cmd, "--runs", str(10**30)])
        assert res.exit_code == 2 and "--runs" in res.output, res.output
        assert "Traceback" not in res.output
    assert not (tmp_path / "o").exists()
    assert MAX_RUNS == 10**9


# --- case 7: a confidence interval needs two runs ------------------------------------------------
def test_ci_half_width_undefined_with_one_run():
    mean, ci = _stats([[1.0, 2.0]]).tracking_error()
    assert mean.tolist() == [0.5, 1.0] and np.isnan(ci).all()
    mean, ci = _stats([[1.0, 2.0], [3.0, 2.0]]).tracking_error()
    assert ci[0] == pytest.approx(1.96 * math.sqrt(0.5) / math.sqrt(2)) and ci[1] == 0.0  # sample sd / √n


def test_one_run_writes_null_ci(tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(write(tmp_path, ALPHA_L)), "--out", str(out), "--runs", "1",
                              "--engine", "reference"])
    assert res.exit_code == 0, res.output
    for s in json.loads((out / "summary.json").read_text())["schemes"].values():
        assert s["tracking_error_ci95"] == {"L": None, "alpha_deg": None}
        assert s["tracking_error"]["alpha_deg"] > 0


# --- case 8: saturations end with a warning and exit status 3 -------------------------------------
def test_saturation_warns_and_exits_3(tmp_path, monkeypatch):
    real = cli.simulate

    def saturating(*a, **k):  # an honest bound never saturates: force a count to see the CLI's answer
        res = real(*a, **k)
        res.stats["ET"].saturations = 7
        return res

    monkeypatch.setattr(cli, "simulate", saturating)
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(write(tmp_path, ALPHA_L)), "--out", str(out), "--engine", "reference"])
    assert res.exit_code == 3, res.output
    assert "warning: scheme 'ET': the quantizer saturated 7 times" in res.stderr
    assert "'ST'" not in res.stderr
    assert json.loads((out / "summary.json").read_text())["schemes"]["ET"]["saturations"] == 7


# --- case 9: a byte-order mark ------------------------------------------------------------------
def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + ALPHA_L.encode())
    assert read_config(p).scenario.name == "small"


# --- case 10: no warning leak, no traceback on Ctrl-C --------------------------------------------
def test_calibrate_c_huge_target_has_no_runtime_warning(tmp_path):
    p = write(tmp_path, ALPHA_L)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = runner.invoke(app, ["design", str(p), "--calibrate-c", "1e9"])
    assert res.exit_code == 2 and "--calibrate-c" in res.output and "needs c < 0" in res.output
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in seen]


@pytest.mark.skipif(os.name != "posix", reason="console entry point")
def test_ctrl_c_during_start_up_prints_no_traceback():
    # what the console script does, with Ctrl-C arriving while numpy is imported (start-up)
    code = (
        "import builtins, sys\n"
        "real = builtins.__import__\n"
        "def imp(name, *a, **k):\n"
        "    if name == 'numpy' or name.startswith('numpy.'):\n"
        "        raise KeyboardInterrupt\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = imp\n"
        "sys.argv = ['vnsim', 'scenarios']\n"
        "from vnsim.__main__ import main\n"
        "sys.exit(main())\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr and "interrupted" in proc.stderr


def test_console_script_is_main():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert pyproject["project"]["scripts"]["vnsim"] == "vnsim.__main__:main"


# --- case 11: the initial box, per model; the saturation policy ----------------------------------
def test_each_model_supplies_its_default_U0():
    lin = parse_config(tomllib.loads(LINEAR), "l.toml").build()
    assert lin.quantizer.U0 == 4.0  # 2 |x0 − x̂(0)|∞, x̂(0) = 0
    assert lin.model.initial_error() == 2.0
    al = parse_config(tomllib.loads(ALPHA_L), "a.toml").build()
    assert al.quantizer.U0 == pytest.approx(math.pi / 2)  # the antenna half-range
    at_zero = parse_config(tomllib.loads(edit(LINEAR, "x0 = [2.0, -1.0]", "x0 = [0.0, 0.0]")), "z.toml").build()
    assert at_zero.quantizer.U0 == 1.0  # a start at the estimate still gets a box
    given = parse_config(tomllib.loads(LINEAR + "[quantizer]\nU0 = 2.5\n"), "g.toml").build()
    assert given.quantizer.U0 == 2.5


def test_initial_state_outside_the_box_is_refused(tmp_path):
    msg = _refused(tmp_path, LINEAR + "[quantizer]\nU0 = 1.5707963267948966\n", "quantizer.U0")
    assert "smallest U0 that works is 2.0" in msg
    # and that value is accepted
    ok = parse_config(tomllib.loads(LINEAR + "[quantizer]\nU0 = 2.0\n"), "ok.toml").build()
    assert ok.quantizer.U0 == 2.0


def test_linear_default_box_does_not_saturate(tmp_path):
    # the audit's case: x0 = [2, -1] with U0 = π/2 saturated on every transmission
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(write(tmp_path, edit(LINEAR, "horizon = 0.2", "horizon = 1.0"))),
                              "--out", str(out), "--engine", "reference"])
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())["schemes"]["ET"]
    assert s["saturations"] == 0 and s["transmissions_per_run"] > 1


def test_saturation_policy_keys_reach_the_quantizer(tmp_path):
    q = parse_config(tomllib.loads(ALPHA_L + '[quantizer]\non_saturation = "zoom-out"\nzoom_factor = 4.0\n'),
                     "z.toml").build().quantizer
    assert (q.on_saturation, q.zoom_factor) == ("zoom-out", 4.0)
    default = parse_config(tomllib.loads(ALPHA_L), "d.toml").build().quantizer
    assert (default.on_saturation, default.zoom_factor) == ("count", 2.0)
    _refused(tmp_path, ALPHA_L + "[quantizer]\nzoom_factor = 1.0\n", "quantizer.zoom_factor", "greater than 1")
    _refused(tmp_path, ALPHA_L + '[quantizer]\non_saturation = "clip"\n', "quantizer.on_saturation", "zoom-out")
    with pytest.raises(ValueError, match="zoom_factor"):
        BoxQuantizer(zoom_factor=0.5)
    with pytest.raises(ValueError, match="on_saturation"):
        BoxQuantizer(on_saturation="clip")


# --- property: every mutation of a valid scenario validates or names a key ------------------------
VALID = [tomllib.loads(t) for t in (
    ALPHA_L,
    LINEAR + "[quantizer]\nU0 = 3.0\nU_min = 1e-6\n[sdebb]\nh_gain = 0.8\n",
    """
    [scenario]
    horizon = 1.0
    dt = 0.01
    [vehicle]
    model = "unicycles"
    d = 0.3
    disturbance = 0.1
    [channel]
    model = "iid-outage"
    slot = "none"
    received = "count"
    [[channel.deep_fade]]
    start = 0.2
    duration = 0.1
    [[trigger]]
    name = "ST"
    kind = "self"
    G = "sdebb"
    w1 = 1.0
    w2 = 2.0
    L_x = 0.5
    chi1 = 0.1
    T_floor = 0.01
    [[trigger]]
    name = "P"
    kind = "periodic"
    period = 0.05
    """,
)]
SECTIONS = ("scenario", "vehicle", "channel", "quantizer", "sdebb", "trigger")
KEY_FIRST = re.compile(r"^[A-Za-z_][\w-]*(\[\d+\])*(\.[\w-]+(\[\d+\])*)*: ")
SOURCE = "prop.toml"

WEIRD = st.one_of(
    st.sampled_from([0, -1, 1, 2**63 - 1, -(2**63), 0.0, -0.0, -1.0, 1e308, -1e308, 1e-308, 5e-324, 1e-300,
                     1e300, math.inf, -math.inf, math.nan, True, False, "", "x", "none", "prefix", "linear",
                     "self", [], [1.0], [[1.0]], {}, {"a": 1}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.text(max_size=5),
).map(copy.deepcopy)  # a fresh list or table each time: mutations must not alias


def _paths(node, prefix=()):
    """Every (path, value) in a nested dict/list document."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        out.append((prefix + (k,), v))
        out += _paths(v, prefix + (k,))
    return out


@st.composite
def mutated(draw):
    doc = copy.deepcopy(draw(st.sampled_from(VALID)))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc)]
        action = draw(st.sampled_from(["replace", "scale", "scale", "delete", "unknown", "unknown-top"]))
        if action == "unknown-top" or not paths:
            doc[draw(st.sampled_from(["zz_unknown", "scenari", "triggers"]))] = draw(WEIRD)
            continue
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        value = parent[path[-1]]
        if action == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
            # huge and tiny numbers of the right type and sign reach past validation into build
            factor = draw(st.sampled_from([1e300, 1e-300, 1e10, 1e-10, 2.0, 0.5, -1.0]))
            parent[path[-1]] = (int(value * factor) if abs(value * factor) < 2**63 else value) \
                if isinstance(value, int) else value * factor
        elif action in ("replace", "scale"):
            parent[path[-1]] = draw(WEIRD)
        elif action == "delete":
            del parent[path[-1]]
        else:  # an unknown key beside the chosen one (or inside it, if it is a table)
            target = parent[path[-1]] if isinstance(parent[path[-1]], dict) else parent
            if isinstance(target, dict):
                target["zz_unknown"] = draw(WEIRD)
    return doc


@settings(max_examples=150, deadline=None)
@given(mutated())
def test_every_mutated_scenario_validates_or_names_a_key(doc):
    try:
        cfg = parse_config(doc, SOURCE)
        scn = cfg.build()
        cfg.likely_mistakes()
    except ConfigError as exc:
        msg = str(exc)
        assert msg.startswith(f"{SOURCE}: "), msg
        body = msg.removeprefix(f"{SOURCE}: ")
        assert KEY_FIRST.match(body), msg
        assert "\n" not in msg
        return
    # what validates is usable: finite constants, an initial box that holds x(0)
    assert math.isfinite(scn.quantizer.U0) and scn.quantizer.U0 >= scn.quantizer.U_min
    assert scn.model.initial_error() <= scn.quantizer.U0
    assert 1 <= scn.runs <= MAX_RUNS and 1 <= scn.n_steps <= 10**8
