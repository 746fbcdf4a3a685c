"""``run_robots``: the robot experiment end to end (simulate, summarise, plot)."""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

from vnsim.experiments.robots.model import MissingMuJoCo

TRIGGERS = {"self": ("self",), "event": ("event",), "both": ("event", "self")}


def check_mujoco() -> str:
    """Version of the installed MuJoCo; raises :class:`MissingMuJoCo` when absent."""
    try:
        import mujoco
    except ImportError as exc:
        raise MissingMuJoCo() from exc
    return mujoco.__version__


def run_robots(trigger: str, out: Path, seconds: float = 20.0, seed: int = 0, animate: bool = True,
               figures: bool = True, progress: bool = False) -> dict:
    """Run the MobileSim-style robot experiment in MuJoCo and write its outputs to ``out``.

    Parameters
    ----------
    trigger : ``"self"``, ``"event"`` or ``"both"``
    out : output folder (created)
    seconds : simulated time (s), > 0
    seed : root of every random draw (channel and sensor noise)
    animate : also write the GIF animation (and MP4 if ffmpeg exists)
    figures : write the snapshot figures (``False``: the summary and the ``.npz`` only, e.g. for the
        several seeds that claim C8 needs)
    progress : on stderr, a line before each stage starts (loading the experiment, building the model and
        simulating a scheme, drawing its figures, the noise-free runs) and a plain progress line every
        ~5 s (stages done, rate, ETA; :mod:`vnsim.progress`)

    Returns
    -------
    The summary written to ``out/robots_summary.json``: per-scheme transmission
    rates before and after the formation is reached, and the C8 verdict.

    Raises
    ------
    ValueError on invalid arguments; MissingMuJoCo when MuJoCo is not installed.
    """
    if trigger not in TRIGGERS:
        raise ValueError(f"trigger must be one of self|event|both, got {trigger!r}")
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds}")

    def say(what: str) -> None:
        if progress:
            print(f"robots: {what}", file=sys.stderr, flush=True)

    mj_version = check_mujoco()
    say(f"{', '.join(TRIGGERS[trigger])}, {seconds:g} s simulated, seed {seed}: loading the experiment (MuJoCo "
        f"{mj_version}, matplotlib)")
    # heavy imports only once MuJoCo is known to be there
    import matplotlib
    import numpy as np

    from vnsim.experiments.robots.plots import animation, snapshot_figures
    from vnsim.experiments.robots.scenario import RobotScenario
    from vnsim.experiments.robots.sim import simulate_robots
    from vnsim.experiments.robots.summary import c8_verdict, scenario_record, run_summary

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scn = RobotScenario(seconds=float(seconds), seed=int(seed))
    schemes, timing, files = {}, {}, []
    from vnsim.progress import PlainProgress

    # per scheme: its run, its figures, its noise-free run
    stages = PlainProgress("robots: stages", 3 * len(TRIGGERS[trigger])) if progress else None
    step = stages.advance if stages is not None else (lambda n=1: None)
    for name in TRIGGERS[trigger]:
        say(f"{name}: building the MuJoCo model (compiling its MJCF) and simulating {seconds:g} s")
        t0 = time.perf_counter()
        run = simulate_robots(scn, name)
        step()
        timing[f"simulate_{name}_s"] = time.perf_counter() - t0
        schemes[name] = run_summary(run, scn)
        np.savez_compressed(out / f"robots_{name}.npz", **run.arrays())
        t0 = time.perf_counter()
        if figures:
            say(f"{name}: drawing the snapshot figures{' and the animation' if animate else ''}")
            files += snapshot_figures(run, scn, out)
        if animate and figures:
            files += animation(run, scn, out)
        timing[f"plots_{name}_s"] = time.perf_counter() - t0
        step()
    # sensitivity: the same run with perfect sensors (see docs/robots.md)
    clean = replace(scn, noise_alpha_deg=0.0, noise_L=0.0)
    noise_free = {}
    for name in TRIGGERS[trigger]:
        say(f"{name}: simulating {seconds:g} s again with perfect sensors (the noise-free sensitivity run)")
        s = run_summary(simulate_robots(clean, name), clean)
        step()
        noise_free[name] = {k: s[k] for k in ("transmissions", "formation_time", "rate_before", "rate_after",
                                              "peak_window_rate_after", "saturations")}
    summary = {
        "experiment": "robots-mujoco-v1",
        "scenario": scenario_record(scn),
        "schemes": schemes,
        "c8": c8_verdict(schemes, scn),
        "sensitivity": {"noise_free": {"schemes": noise_free, "c8": c8_verdict(noise_free, clean)}},
        "timing": timing,
        "files": sorted(p.name for p in files),
        "versions": {"python": platform.python_version(), "mujoco": mj_version, "numpy": np.__version__,
                     "matplotlib": matplotlib.__version__, "vnsim": _vnsim_version()},
    }
    (out / "robots_summary.json").write_text(json.dumps(summary, indent=2))
    if stages is not None:
        stages.close()
    return summary


def _vnsim_version() -> str:
    try:
        from importlib.metadata import version

        return version("vnsim")
    except Exception:  # pragma: no cover - editable installs without metadata
        return "unknown"
