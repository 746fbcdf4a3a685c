"""A newcomer's contract: the CLI sets any key, messages suggest the fix, figures from every run,
results that load back, progress off a terminal, one link numbering, units in the files."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import differences, small_scenario_toml, write
from typer.testing import CliRunner

import vnsim
from vnsim.cli import app, parse_sets
from vnsim.config import ConfigError, did_you_mean

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
SMALL = small_scenario_toml(name="small", horizon=0.5, runs=3, sample_paths=2)


# --- help text, --version ------------------------------------------------------------------------
COMMANDS = ["run", "sweep", "scenarios", "design", "reproduce", "plot", "live", "live-node", "robots"]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_help_renders_brackets_and_whole_paragraphs(cmd):
    if cmd not in {c.name or c.callback.__name__ for c in app.registered_commands}:
        pytest.skip(f"{cmd} is not registered here (its extra is not installed)")
    res = runner.invoke(app, [cmd, "--help"], terminal_width=100)
    assert res.exit_code == 0, res.output
    assert "[]" not in res.output and "( base" not in res.output  # rich markup swallowed "[sweep]"


def test_help_sentences():
    out = runner.invoke(app, ["sweep", "--help"], terminal_width=100).output
    assert "[sweep] base, runs, block, mode; [[axis]] key, values" in " ".join(out.split())
    # the exit-status paragraph is one paragraph, not broken where the docstring's lines end
    flat = " ".join(out.split())
    assert "1 some tasks failed (the failed points are named) or writing failed;" in flat
    out = " ".join(runner.invoke(app, ["run", "--help"], terminal_width=100).output.split())
    assert "--set" in out and "--seed" in out and "--plot" in out and "KEY=VALUE (repeatable)" in out
    out = " ".join(runner.invoke(app, ["live", "--help"], terminal_width=100).output.split())
    assert "The trigger (a [[trigger]] name of the scenario)." in out


def test_version():
    from importlib import metadata

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"vnsim {metadata.version('vnsim')}"
    assert vnsim.__version__ == metadata.version("vnsim")


# --- --set, --seed, scenarios --show -------------------------------------------------------------
def test_parse_sets_reads_toml_values():
    assert parse_sets(["vehicle.alphad_deg=30", "channel.model=ideal", "stability.eps=[0.1, 0.2]",
                       "scenario.name=\"a b\"", "trigger.ET.sigma = 0.2"], seed=7) == {
        "vehicle.alphad_deg": 30, "channel.model": "ideal", "stability.eps": [0.1, 0.2], "scenario.name": "a b",
        "trigger.ET.sigma": 0.2, "scenario.seed": 7}


def test_run_set_and_seed(tmp_path):
    f = write(tmp_path, SMALL)
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", str(f), "--out", str(out), "--engine", "reference", "--seed", "11",
                              "--set", "scenario.horizon=0.25", "--set", "trigger.ET.sigma=0.3"])
    assert res.exit_code == 0, res.output
    man = json.loads((out / "manifest.json").read_text())
    assert man["seed"] == 11 and man["config"]["scenario"]["horizon"] == 0.25
    assert [t["sigma"] for t in man["config"]["trigger"] if t["name"] == "ET"] == [0.3]


@pytest.mark.parametrize("item, words", [
    ("vehicle.alphad_degg=3", ["vehicle.alphad_degg: unknown key", "did you mean 'alphad_deg'"]),
    ("trigger.Et.sigma=0.2", ["no trigger named 'Et'", "did you mean 'ET'"]),
    ("vehicel.L0=3", ["unknown table 'vehicel'", "did you mean 'vehicle'"]),
    ("vehicle.L0=-1", ["vehicle.L0", "greater than 0", "(set by --set vehicle.L0=...)"]),
    ("novalue", ["--set 'novalue': expected KEY=VALUE"]),
])
def test_set_bad_key_is_one_line_with_the_fix(tmp_path, item, words):
    f = write(tmp_path, SMALL)
    for cmd in (["run", str(f), "--out", str(tmp_path / "o")], ["design", str(f)]):
        res = runner.invoke(app, [*cmd, "--set", item])
        assert res.exit_code == 2 and "Traceback" not in res.output
        for w in words:
            assert w in res.output, res.output
    assert not (tmp_path / "o").exists()


def test_design_set_changes_the_table(tmp_path):
    f = write(tmp_path, SMALL)
    a = runner.invoke(app, ["design", str(f)], terminal_width=250).output
    b = runner.invoke(app, ["design", str(f), "--set", "trigger.ST.c=0.5"], terminal_width=250).output
    assert "3.337" in a and "0.5 " in b and "3.337" not in b
    # ST uses G = markov: the SD-EBB column says the scheme does not use the bound
    assert "not used by this scheme" in a and "VIOLATED" not in a


def test_scenarios_show_prints_the_bundled_toml():
    res = runner.invoke(app, ["scenarios", "--show", "paper/states"])
    assert res.exit_code == 0
    assert res.output == (ROOT / "scenarios" / "paper" / "states.toml").read_text()
    res = runner.invoke(app, ["scenarios", "--show", "paper/state"])
    assert res.exit_code == 2 and "did you mean 'paper/states'" in res.output


def test_kinds_show_defaults_and_units():
    out = runner.invoke(app, ["scenarios", "--kinds"], terminal_width=250).output
    assert "L0 (m) = 15.0" in out and "alphad_deg (deg) = 20.0" in out and "period (s): required" in out
    assert "sigma = 0.1591" in out and "L_e (1/s) = auto" in out


# --- messages ------------------------------------------------------------------------------------
def test_did_you_mean():
    assert did_you_mean("horizn", ["horizon", "dt"]) == "; did you mean 'horizon'?"
    assert did_you_mean("Et", ["ET", "ST"]) == "; did you mean 'ET'?"
    assert did_you_mean("zzz", ["horizon"]) == ""
    assert did_you_mean("alphad", ["K_alpha", "alphad_deg", "alpha0_deg"]) == "; did you mean 'alphad_deg'?"


def test_unknown_scenario_name_suggests_the_bundled_one(tmp_path):
    res = runner.invoke(app, ["run", "paper/state", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "did you mean 'paper/states'" in res.output and "vnsim scenarios" in res.output


def test_unknown_key_names_the_fix_and_the_line(tmp_path):
    text = SMALL.replace("horizon = 0.5", "horizn = 0.5")
    line = text.splitlines().index("horizn = 0.5") + 1
    f = write(tmp_path, text)
    with pytest.raises(ConfigError, match=rf"scenario\.horizn: unknown key; did you mean 'horizon'\? \(line {line}\)"):
        vnsim.load_scenario(f)


def test_unknown_kind_and_trigger_key_suggest(tmp_path):
    f = write(tmp_path, SMALL.replace('model = "alpha-L"', 'model = "alpha-l"'))
    with pytest.raises(ConfigError, match="did you mean 'alpha-L'"):
        vnsim.load_scenario(f)
    f = write(tmp_path, SMALL.replace('kind = "event"', 'kind = "event"\nsigmaa = 0.2'))
    with pytest.raises(ConfigError, match=r"trigger\[1\]\.sigmaa: unknown key; did you mean 'sigma'\?"):
        vnsim.load_scenario(f)


def test_toml_syntax_error_has_line_and_column(tmp_path):
    f = write(tmp_path, SMALL.replace("runs = 3", "runs = = 3"))
    res = runner.invoke(app, ["run", str(f), "--out", str(tmp_path / "o")])
    line = SMALL.splitlines().index("runs = 3") + 1
    assert res.exit_code == 2 and f"line {line}, column" in res.output and "not valid TOML" in res.output


def test_sweep_bad_axis_key_is_the_axis_fault(tmp_path):
    base = write(tmp_path, SMALL, "base.toml")
    sweep = write(tmp_path, f'[sweep]\nbase = "{base}"\n[[axis]]\nkey = "vehicle.alphad_degg"\nvalues = [0.0, 10.0]\n',
                   "sw.toml")
    res = runner.invoke(app, ["sweep", str(sweep), "--out", str(tmp_path / "sw")])
    assert res.exit_code == 2, res.output
    flat = " ".join(res.output.split())
    assert "axis[0].key 'vehicle.alphad_degg'" in flat and "did you mean 'alphad_deg'" in flat


def test_sweep_line_when_everything_was_reused():
    from types import SimpleNamespace

    from vnsim.cli import sweep_line

    r = SimpleNamespace(status="complete", reused=4, computed=0, failed=[], tasks=4, wall_s=0.3, task_s=19.7, out="o")
    assert "nothing computed" in sweep_line(r) and "19.7" not in sweep_line(r)
    r.computed, r.reused = 2, 2
    assert "19.7 s in tasks (reused ones included)" in sweep_line(r)


def test_api_errors_speak_python(tmp_path):
    scn = vnsim.load_scenario(write(tmp_path, SMALL), runs=1)
    res = vnsim.simulate(scn, engine="reference")
    res.save(tmp_path / "o")
    with pytest.raises(Exception, match=r"force=True") as e:
        res.save(tmp_path / "o")
    assert "--force" not in str(e.value)


# --- progress off a terminal ---------------------------------------------------------------------
def test_plain_progress_lines():
    from vnsim.progress import PlainProgress

    now = [0.0]
    buf = io.StringIO()
    p = PlainProgress("runs", 100, every=5.0, stream=buf, clock=lambda: now[0])
    for _ in range(10):
        now[0] += 1.0
        p.advance(5)
    p.close()
    lines = buf.getvalue().splitlines()
    # one line after 5 s (25 of 100 at 5/s: ETA 15 s), one at 10 s, one at the end
    assert lines[0] == "runs: 25/100 (25%), 5/s, 5 s elapsed, ETA 15 s"
    assert lines[1].startswith("runs: 50/100 (50%), 5/s, 10 s elapsed, ETA 10 s")
    assert len(lines) == 3


def test_progress_mode():
    from vnsim import progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    assert progress.mode(False) is None
    assert progress.mode(True, Tty()) == "bar"
    assert progress.mode(True, io.StringIO()) == "lines"


def test_progress_in_jupyter_is_a_bar_given_ipywidgets(monkeypatch):
    from vnsim import progress

    monkeypatch.setattr(progress, "in_jupyter", lambda: True)
    monkeypatch.setattr(progress, "_has_ipywidgets", lambda: True)
    assert progress.mode(True, io.StringIO()) == "bar"
    monkeypatch.setattr(progress, "_has_ipywidgets", lambda: False)  # rich would draw nothing
    assert progress.mode(True, io.StringIO()) == "lines"


def test_simulate_progress_off_a_terminal_prints_lines(tmp_path, capsys, monkeypatch):
    from vnsim import progress

    monkeypatch.setattr(progress, "EVERY_S", 0.0)
    scn = vnsim.load_scenario(write(tmp_path, SMALL), runs=2)
    vnsim.simulate(scn, engine="reference", progress=True)
    err = capsys.readouterr().err
    assert re.search(r"^runs: 4/4 \(100%\), .* \(scheme ET\)$", err, flags=re.M), err


def test_the_progress_starts_after_the_kernels_are_compiled(tmp_path, monkeypatch):
    """The ETA counts runs only: with progress on, the fast engine's kernels are compiled (or loaded)
    before the progress clock starts, not inside its first chunk."""
    from vnsim import progress
    from vnsim.engine import fast

    order = []
    monkeypatch.setattr(fast, "warmup", lambda scn: order.append("warmup") or [])
    real = progress.PlainProgress

    def plain(*a, **k):
        order.append("progress")
        return real(*a, **k)

    monkeypatch.setattr(progress, "PlainProgress", plain)
    monkeypatch.setattr(progress, "mode", lambda on, stream=None: "lines" if on else None)
    scn = vnsim.load_scenario(write(tmp_path, SMALL), runs=2)
    vnsim.simulate(scn, engine="fast", progress=True)
    assert order[:2] == ["warmup", "progress"], order
    order.clear()
    vnsim.simulate(scn, engine="fast", progress=False)  # no progress: nothing compiled ahead
    assert order == []


# --- figures, load_result, links, units ----------------------------------------------------------
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("saved")
    f = write(tmp, SMALL)
    out = tmp / "out"
    res = runner.invoke(app, ["run", str(f), "--out", str(out), "--engine", "reference", "--plot"])
    assert res.exit_code == 0, res.output
    return out


def test_load_result_is_bit_identical(saved, tmp_path):
    res = vnsim.load_result(saved)
    assert res.summary() == {k: v for k, v in json.loads((saved / "summary.json").read_text()).items() if k != "run_id"}
    scn = vnsim.load_scenario(write(tmp_path, SMALL))
    again = vnsim.simulate(scn, engine="reference")
    for name in again:
        assert differences(again[name].stats, res[name].stats) == []
    assert res.engine == "reference" and not res.partial
    # saved again from the loaded result: the same statistics file content
    res.save(tmp_path / "again")
    back = vnsim.load_result(tmp_path / "again")
    for name in res:
        assert differences(res[name].stats, back[name].stats) == []


def test_load_result_refuses_a_damaged_set(saved, tmp_path):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(saved, bad)
    (bad / "stats.npz").write_bytes(b"x")
    with pytest.raises(ValueError, match="stats.npz"):
        vnsim.load_result(bad)
    res = runner.invoke(app, ["plot", str(bad)])
    assert res.exit_code == 2 and "Traceback" not in res.output


def test_run_plot_writes_summary_png_and_plot_redraws_it(saved):
    from PIL import Image

    png = saved / "summary.png"
    with Image.open(png) as im:
        assert im.size[0] > 800 and im.size[1] > 500
    png.unlink()
    res = runner.invoke(app, ["plot", str(saved)])
    assert res.exit_code == 0 and png.is_file()
    from vnsim.resultdir import read_record

    read_record(saved)  # the figure is derived: the set stays valid


def test_summary_figure_alpha_L_panels(saved):
    fig = vnsim.load_result(saved).plot()
    titles = [ax.get_title() for ax in fig.axes]
    assert any(t.startswith("L: max") for t in titles) and any(t.startswith("α: max") for t in titles)
    assert "distribution of the intervals T_k" in titles
    assert any(t.startswith("transmission rate over time") for t in titles)
    ax_a = next(ax for ax in fig.axes if ax.get_title().startswith("α"))
    assert ax_a.get_ylabel() == "α (deg)"
    # the set-point line is drawn at α_d = 20°
    assert any(np.allclose(l.get_ydata(), 20.0) for l in ax_a.lines if len(l.get_ydata()) == 2)


def test_failed_paths_do_not_set_the_axes():
    """A failed path whose α winds up to 1e5° is marked but the axes stay on the surviving runs."""
    from vnsim.metrics import SchemeStats
    from vnsim.plotting.summary import fig_summary

    scn = vnsim.load_scenario("paper/states", runs=1)
    n = 101
    env_min = np.column_stack([np.linspace(15, 4, n), np.radians(np.linspace(-30, 20, n))])
    env_max = env_min.copy()
    env_max[60:80, 1] = np.radians(1.4e5)  # the failing path until it failed at t = 8 s
    s = SchemeStats(name="ET", kind="event", horizon=10.0, dt=0.1, packets=4, output_names=("L", "alpha"),
                    output_units=("m", "rad"), runs=10, failed_runs=1, failure_times=[8.0],
                    failure_reasons={"lost link": 1}, env_min=env_min, env_max=env_max,
                    final_min=np.array([4.0, np.radians(20)]), final_max=np.array([4.0, np.radians(20)]),
                    rate_counts=np.zeros(100, np.int64))
    fig = fig_summary({"ET": s}, scn.model)
    ax = next(a for a in fig.axes if a.get_title().startswith("α"))
    lo, hi = ax.get_ylim()
    assert hi < 100 and lo > -100  # not stretched to 1.4e5°
    assert "without the failed runs" in ax.get_title()
    assert any("1 failed" in t.get_text() for t in ax.get_legend().get_texts())


def test_units_in_parquet_and_frames(saved):
    import pyarrow.parquet as pq

    tx = pq.read_schema(saved / "transmissions.parquet")
    assert "U_before_deg" in tx.names and "U_before" not in tx.names
    assert tx.field("U_before_deg").metadata[b"unit"] == b"deg" and tx.field("t").metadata[b"unit"] == b"s"
    sa = pq.read_schema(saved / "samples.parquet")
    assert sa.field("alpha_deg").metadata[b"unit"] == b"deg" and sa.field("L").metadata[b"unit"] == b"m"
    env = pq.read_schema(saved / "envelopes.parquet")
    assert env.field("alpha_deg_max").metadata[b"unit"] == b"deg"
    res = vnsim.load_result(saved)
    t = pq.read_table(saved / "transmissions.parquet").to_pandas()
    raw = res["ST"].transmissions.to_pandas()
    np.testing.assert_allclose(t[t.scheme == "ST"]["U_before_deg"].to_numpy(), np.degrees(raw["U_before"]))
    df = res.to_pandas()
    assert df.attrs["units"]["tracking_error_alpha_deg"] == "deg" and df.attrs["units"]["interval_mean"] == "s"


def test_platoon_links_numbered_from_one_everywhere(tmp_path):
    from vnsim.records import Transmissions

    scn = vnsim.load_scenario("platoon/sinusoid", runs=1, overrides={
        "scenario.horizon": 0.5, "vehicle.vehicles": 3, "scenario.sample_paths": 1, "stability.weights": [1] * 6})
    res = vnsim.simulate(scn, engine="reference")
    name = next(iter(res))
    df = res[name].transmissions.to_pandas()
    assert set(df["link"]) == {1, 2}
    assert len(df[(df.t == 0.0)]) == 2 and df[(df.t == 0.0)]["link"].tolist() == [1, 2]  # told apart at t = 0
    assert set(res[name].summary()["platoon"]["links"]) == {"1", "2"}
    raw = res[name].stats.samples[0]["tx_link"]
    np.testing.assert_array_equal(Transmissions.from_stats(res[name].stats).link, raw + 1)
    doc = res.save(tmp_path / "p")
    import pyarrow.parquet as pq

    assert set(pq.read_table(tmp_path / "p" / "transmissions.parquet")["link"].to_pylist()) == {1, 2}
    from vnsim.cli import _platoon_table
    from rich.console import Console

    c = Console(width=250, record=True, file=io.StringIO())
    c.print(_platoon_table(doc))
    text = c.export_text()
    assert "max|e_i|" in text and "min gap (m)" in text and "collisions" in text
    emax = doc["schemes"][name]["platoon"]["max_spacing_error"]
    worst = int(np.argmax(emax))
    assert f"/ {emax[worst]:.3f} ({worst + 1})" in text
    assert "err α" not in text
    fig = res.plot()
    assert len(fig.axes) <= 8  # one panel per scheme and two summary panels, not 21 in a row


# --- the README's Python snippet runs as written, after the set-up command ----------------------
def test_readme_snippet_runs_after_the_setup_command(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    setup = re.search(r"pip install \. && (vnsim run (\S+) --out (\S+)( --plot)?)\n", readme)
    assert setup, "the set-up command of the README"
    cmd, scenario, out, _ = setup.groups()
    snippet = re.search(r"### From Python\n+```python\n(.*?)```", readme, flags=re.S).group(1)
    assert "runs=200" in snippet
    monkeypatch.chdir(tmp_path)
    # the set-up command, as written (with few runs: the snippet is what is tested)
    res = runner.invoke(app, ["run", str(ROOT / scenario), "--out", out, "--runs", "2"])
    assert res.exit_code == 0, res.output
    ns: dict = {}
    exec(compile(snippet.replace("runs=200", "runs=3"), "README.md", "exec"), ns)  # noqa: S102
    assert (tmp_path / "out-python" / "summary.json").is_file()
    assert ns["saved"].summary()["schemes"]["ET"]["runs"] == 2
    assert ns["res"]["ET"].summary()["runs"] == 3


def quickstart_lines(text: str) -> list[str]:
    """The commands of a ``## Quickstart`` block, one per line: comment lines (continuations of the
    comment above, indented) and trailing comments (two or more spaces, then ``#``) left out."""
    block = re.search(r"## Quickstart\n.*?```bash\n(.*?)```", text, flags=re.S).group(1)
    lines = []
    for line in block.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        lines.append(re.split(r"\s{2,}#", line)[0].rstrip())
    return lines


def test_quickstart_lines_are_what_the_test_runs():
    lines = quickstart_lines((ROOT / "README.md").read_text())
    assert 6 <= len(lines) <= 12, lines
    outs = [re.search(r"--out (\S+)", ln).group(1) for ln in lines if "--out" in ln]
    assert len(outs) == len(set(outs)), "each command its own --out"
    ref = next(ln for ln in lines if "--engine reference" in ln)
    assert int(re.search(r"--runs (\d+)", ref).group(1)) <= 5, "the reference engine is slow: few runs"


@pytest.mark.slow
def test_quickstart_every_line_works_as_written_in_a_fresh_directory(tmp_path):
    """The README's Quickstart, line by line, in order, in an empty directory, with the run counts
    it states: every line exits 0, the figures it names exist, and the confidence target is met."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    for line in quickstart_lines((ROOT / "README.md").read_text()):
        r = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=600, stdin=subprocess.DEVNULL)
        assert r.returncode == 0, f"{line}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        if "--ci-target" in line:
            verdicts = re.findall(r"\((met|NOT met), target", r.stdout + r.stderr)
            assert verdicts and set(verdicts) == {"met"}, r.stdout[-2000:]
            assert "two-stage (Stein)" in r.stdout + r.stderr
        if "--engine reference" in line:
            out = re.search(r"--out (\S+)", line).group(1)
            assert json.loads((tmp_path / out / "summary.json").read_text())["engine"] == "reference"
    assert (tmp_path / "my.toml").stat().st_size > 0
    assert (tmp_path / "qs-run" / "summary.png").is_file()
    assert (tmp_path / "qs-30" / "summary.png").is_file()


def test_robots_wrote_line_names_every_file(tmp_path):
    from vnsim.experiments.robots.cli import wrote_line

    line = wrote_line(tmp_path, {"schemes": {"self": {}, "event": {}}, "files": ["a.png", "a.pdf", "s.gif"]})
    assert line.startswith("wrote 6 files to ") and "robots_summary.json" in line and "robots_event.npz" in line
    assert "s.gif" in line


def test_reproduce_cached_simulation_reports_progress(tmp_path, capsys, monkeypatch):
    from vnsim import progress
    from vnsim.experiments.reproduce.pipeline import _simulate

    monkeypatch.setattr(progress, "EVERY_S", 0.0)
    scn = vnsim.load_scenario(write(tmp_path, SMALL), runs=2)
    stats, used = _simulate(scn, "reference", tmp_path / "cache")
    assert set(stats) == {"ST", "ET"} and used == "reference"
    err = capsys.readouterr().err
    assert "small: blocks of 50 paths: 2/2 (100%)" in err, err


def test_sweep_set_applies_to_the_base_and_refuses_an_axis(tmp_path):
    from vnsim import sweep as sw

    base = write(tmp_path, SMALL, "base.toml")
    f = write(tmp_path, f'[sweep]\nbase = "{base}"\n[[axis]]\nkey = "vehicle.alphad_deg"\nvalues = [0.0, 10.0]\n',
               "sw.toml")
    spec = sw.read_sweep(f, engine="reference", overrides={"scenario.horizon": 0.25, "scenario.seed": 5})
    assert [p.config.scenario.horizon for p in spec.points] == [0.25, 0.25]
    assert [p.config.scenario.seed for p in spec.points] == [5, 5]
    plain = sw.read_sweep(f, engine="reference")
    assert set(spec.tasks).isdisjoint(plain.tasks)  # another sweep: other fragments
    with pytest.raises(ConfigError, match="is an axis of the sweep"):
        sw.read_sweep(f, overrides={"vehicle.alphad_deg": 5})
    res = runner.invoke(app, ["sweep", str(f), "--out", str(tmp_path / "o"), "--set", "scenario.horizn=1"])
    assert res.exit_code == 2 and "did you mean 'horizon'" in res.output


def test_a_new_set_removes_the_old_figure(tmp_path):
    f = write(tmp_path, SMALL)
    out = tmp_path / "o"
    assert runner.invoke(app, ["run", str(f), "--out", str(out), "--engine", "reference", "--plot"]).exit_code == 0
    assert (out / "summary.png").is_file()
    res = runner.invoke(app, ["run", str(f), "--out", str(out), "--engine", "reference", "--force", "--seed", "3",
                              "--no-plot"])
    assert res.exit_code == 0 and not (out / "summary.png").exists()  # it showed the set just replaced
