"""``vnsim live``: start the three nodes as OS processes on the loopback, collect, write.

The launcher binds one UDP socket per node on ``127.0.0.1`` with a free port (port 0) and
hands it to the node's process (``pass_fds``), so no port can be taken in between. Each
node runs in its own session (``start_new_session``: its own process group), so a Ctrl-C
at the terminal reaches the launcher only, and the launcher ends every group it started
on every way out — the vehicle done, an error, Ctrl-C, SIGTERM: SIGTERM first (the channel
and the controller then write their counters), SIGKILL after :data:`STOP_S`. A launcher that
is killed (``kill -9`` included) takes its nodes with it: each node is started with the
parent-death signal SIGKILL (:func:`vnsim.procs.preexec`), and its temporary directory
(``vnsim-live-PID-*`` in the system's temporary folder) is removed by the next ``vnsim live``.
While the vehicle runs, the launcher watches the other two: a channel or controller that dies
stops the run within :data:`WATCH_S` (one line naming the node). The nodes also watch each
other (:mod:`vnsim.live.heartbeat`; the launcher gives them :data:`START_S` for a peer's first
heartbeat, since it starts the vehicle only when the other two are ready, and watches the
start itself). The launcher reads only typed files of its nodes (JSON, and the vehicle's
statistics as a checksummed ``.npz`` fragment: :func:`vnsim.live.serve.read_vehicle`), so
nothing a node wrote runs code in it.

Outputs in ``DIR`` (one transaction, :mod:`vnsim.resultdir`): the files ``vnsim run``
writes, for the one path (``summary.json`` …, engine ``"live"``); ``live.json`` (below);
``live.png`` (the path, its transmission times and ``R_k``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vnsim import procs as children

LIVE_FILES = ("live.json", "live.png")
#: seconds a node may take to start (imports) and to stop after SIGTERM
START_S = 60.0
STOP_S = 5.0
ROLES = ("channel", "controller", "vehicle")
#: seconds between two looks of the launcher at its nodes while the vehicle runs
WATCH_S = 0.02
TMP_PREFIX = "vnsim-live-"


class LiveError(ValueError):
    """Bad input or a node that failed: one line."""


class Terminated(KeyboardInterrupt):
    """SIGTERM reached the launcher (handled as Ctrl-C: the nodes are stopped, nothing is written)."""


def load(source, trigger_name: str, seconds=None, path: int = 0):
    """The scenario (horizon ``seconds`` if given) and its trigger ``trigger_name``."""
    from vnsim import api
    from vnsim.live.protocol import Unsupported, check_supported

    overrides = {"scenario.horizon": float(seconds)} if seconds is not None else None
    scn = api.load_scenario(source, overrides=overrides)
    names = [t.name for t in scn.triggers]
    if trigger_name not in names:
        raise LiveError(f"--trigger: unknown value {trigger_name!r}; allowed: {', '.join(map(repr, names))}")
    if not 0 <= path < 2**31:
        raise LiveError(f"--path: must be >= 0, got {path}")
    try:
        check_supported(scn)
    except Unsupported as exc:
        raise LiveError(str(exc)) from None
    return scn, next(t for t in scn.triggers if t.name == trigger_name)


def _percentiles(values, scale=1.0) -> dict:
    v = np.asarray(values, float) * scale
    if v.size == 0:
        return {"n": 0, "p50": None, "p99": None, "max": None, "mean": None}
    return {"n": int(v.size), "p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max()), "mean": float(v.mean())}


def latency_block(lat_ns) -> dict:
    """Percentiles (ms) and jitter (ms: standard deviation, and RFC 3550's mean |D_i − D_{i−1}|)."""
    out = {}
    for name, v in sorted(lat_ns.items()):
        ms = np.asarray(v, float) / 1e6
        d = _percentiles(ms)
        d["jitter_std"] = float(ms.std()) if ms.size else None
        d["jitter_rfc3550"] = float(np.abs(np.diff(ms)).mean()) if ms.size > 1 else None
        out[name] = d
    return out


def live_document(scn, trigger, path, lockstep, speed, vehicle_live, node_stats, wall_s) -> dict:
    """The ``live.json`` document."""
    steps = vehicle_live["steps"]
    lat = {"vehicle": latency_block(vehicle_live["node"]["latency_ns"])}
    counts = {"vehicle": vehicle_live["node"]["counts"]}
    for role, s in node_stats.items():
        lat[role] = latency_block(s["latency_ns"])
        counts[role] = s["counts"]
    return {
        "scenario": scn.name, "trigger": trigger.name, "path": path,
        "mode": "lockstep" if lockstep else "real-time", "speed": None if lockstep else speed,
        "dt": scn.dt, "horizon": scn.horizon, "wall_s": wall_s, "vehicle_wall_s": vehicle_live["wall_s"],
        "steps": steps, "transmissions": len(vehicle_live["tx"]),
        "deadline_misses": None if lockstep else vehicle_live["deadline_misses"],
        "deadline_miss_fraction": None if lockstep else vehicle_live["deadline_misses"] / max(steps, 1),
        "deadline_misses_in_transmission_steps": None if lockstep else len(
            set(vehicle_live["miss_steps"]) & set(vehicle_live["tx_steps"])),
        "steps_with_transmissions": len(set(vehicle_live["tx_steps"])),
        "missed_steps": None if lockstep else vehicle_live["miss_steps"],
        "lateness_ms": None if lockstep else _percentiles(vehicle_live["late_s"], 1e3),
        "setup_s": vehicle_live["setup_s"],
        "round_trip_ms": _percentiles(vehicle_live["round_trip_s"], 1e3),
        "setup_round_trip_ms": _percentiles(vehicle_live.get("setup_round_trip_s", []), 1e3),
        "latency_ms": lat,
        "latency_note": "one-way, receive minus send time (monotonic clock of this host) per message type at "
                        "each receiving node; data at the controller and ack/control at the vehicle are end "
                        "to end through the channel",
        "datagrams": counts,
        "desync": vehicle_live["desync"],
        "fate_mismatch": node_stats.get("channel", {}).get("fate_mismatch"),
    }


def figure(scn, vehicle_live, path_png: Path, title: str):
    """The path (states and estimates against t) with its transmission times and ``R_k``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = scn.model
    traj = np.asarray(vehicle_live["traj"], float).reshape(-1, 1 + m.n_state + m.n_tx)
    tx = np.asarray(vehicle_live["tx"], float).reshape(-1, 4)
    fig, axes = plt.subplots(m.n_state + 1, 1, sharex=True, figsize=(8, 2.0 * (m.n_state + 1)))
    tx_names = list(m.tx_names)
    for c, (name, unit) in enumerate(zip(m.state_names, m.state_units)):
        ax = axes[c]
        scale = np.degrees(1.0) if unit == "rad" else 1.0
        ax.plot(traj[:, 0], traj[:, 1 + c] * scale, lw=1.0, label=name)
        if name in tx_names:
            h = 1 + m.n_state + tx_names.index(name)
            ax.plot(traj[:, 0], traj[:, h] * scale, lw=0.8, ls="--", label=f"{name} estimate")
        for t in tx[:, 0]:
            ax.axvline(t, color="0.85", lw=0.4, zorder=0)
        ax.set_ylabel(f"{name} ({'deg' if unit == 'rad' else unit})")
        ax.legend(loc="upper right", fontsize=7)
    ax = axes[-1]
    ax.stem(tx[:, 0], tx[:, 1], basefmt=" ")
    ax.set_ylabel("R_k")
    ax.set_ylim(-0.2, scn.quantizer.packets + 0.5)
    ax.set_xlabel("t (s)")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def _last_line(path: Path) -> str:
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return "no message"
    return lines[-1] if lines else "no message"


def _wait_ready(files, procs, timeout):
    t0 = time.monotonic()
    while not all(Path(f).exists() for f in files):
        for role, p in procs.items():
            if p.poll() is not None:
                err = _last_line(Path(files[0]).parent / f"{role}.err")
                raise LiveError(f"node {role} failed while starting (status {p.returncode}): {err}")
        if time.monotonic() - t0 > timeout:
            raise LiveError(f"nodes did not start within {timeout:.0f} s")
        time.sleep(0.02)


def stop(procs: dict, timeout: float = STOP_S):
    """SIGTERM every node's process group, then SIGKILL what is left after ``timeout``; reap all."""
    for p in procs.values():
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    t0 = time.monotonic()
    for p in procs.values():
        try:
            p.wait(max(0.0, timeout - (time.monotonic() - t0)))
        except subprocess.TimeoutExpired:
            pass
    for p in procs.values():
        try:
            os.killpg(p.pid, signal.SIGKILL)  # the group: anything a node started goes too
        except (ProcessLookupError, PermissionError):
            pass
        p.wait()


def check_rt_priority(priority: int) -> None:
    """Refuse ``--rt-priority`` where SCHED_FIFO cannot be had (raises :class:`LiveError`); 0 is always fine.

    Tried on this process and given back at once, before any node starts.
    """
    if priority == 0:
        return
    if not 1 <= priority <= 99 or not hasattr(os, "SCHED_FIFO"):
        raise LiveError(f"--rt-priority: must be 0 (off) or 1..99 on Linux, got {priority}")
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        os.sched_setscheduler(0, old[0], old[1])
    except PermissionError:
        raise LiveError("--rt-priority: SCHED_FIFO is not permitted here (it needs root or CAP_SYS_NICE)") from None


def run_live(source, trigger_name: str, out, seconds=None, speed: float = 1.0, lockstep: bool = False,
             path: int = 0, latency_ms: float = 0.0, jitter_ms: float = 0.0, force: bool = False,
             on_started=None, python: str = sys.executable, rt_priority: int = 0) -> dict:
    """Run one path through three node processes; write ``out``; return ``{"summary", "live"}``.

    ``on_started(ports)`` (tests) is called with ``{role: port}`` once every node runs, while
    the vehicle goes on; it runs in this thread, so the vehicle's run overlaps it.
    ``rt_priority`` > 0 runs each node with the real-time policy SCHED_FIFO at that priority.
    """
    from vnsim.resultdir import ResultDir
    from vnsim.results import RESULT_FILES, SUMMARY_PNG, write_results

    scn, trigger = load(source, trigger_name, seconds, path)
    if not speed > 0:
        raise LiveError(f"--speed: must be > 0, got {speed}")
    if latency_ms < 0 or jitter_ms < 0:
        raise LiveError("--latency-ms/--jitter-ms: must be >= 0")
    check_rt_priority(rt_priority)
    tx = ResultDir(out, (*RESULT_FILES, *LIVE_FILES), force=force, derived=(SUMMARY_PNG,))
    tx.open()
    clean_stale_tmp()
    tmp = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-"))
    socks = {r: socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for r in ROLES}
    procs: dict = {}
    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise Terminated

    if threading_main():
        signal.signal(signal.SIGTERM, on_term)  # SIGTERM = Ctrl-C: stop the nodes, write nothing
    t0 = time.perf_counter()
    try:
        for s in socks.values():
            s.bind(("127.0.0.1", 0))
        ports = {r: s.getsockname()[1] for r, s in socks.items()}
        peers = [f"--{r}=127.0.0.1:{ports[r]}" for r in ROLES]
        common = [str(source), "--trigger", trigger_name, "--path", str(path), "--speed", repr(float(speed)),
                  "--latency-ms", repr(float(latency_ms)), "--jitter-ms", repr(float(jitter_ms)), *peers,
                  "--peer-wait", repr(START_S)]
        if seconds is not None:
            common += ["--seconds", repr(float(seconds))]
        if lockstep:
            common.append("--lockstep")
        if rt_priority:
            common += ["--rt-priority", str(int(rt_priority))]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        die_with_me = children.preexec()  # nodes never outlive the launcher, kill -9 included
        for role in ROLES:
            if role == "vehicle":
                _wait_ready([tmp / "channel.ready", tmp / "controller.ready"], procs, START_S)
            fd = socks[role].fileno()
            args = [python, "-m", "vnsim", "live-node", role, *common, "--fd", str(fd),
                    "--out-file", str(tmp / f"{role}.out"), "--ready-file", str(tmp / f"{role}.ready")]
            procs[role] = subprocess.Popen(args, pass_fds=(fd,), start_new_session=True, env=env,
                                           preexec_fn=die_with_me,
                                           stdout=subprocess.DEVNULL, stderr=open(tmp / f"{role}.err", "wb"))
        for s in socks.values():
            s.close()  # the nodes hold them now
        _wait_ready([tmp / "vehicle.ready"], procs, START_S)
        if on_started is not None:
            on_started(ports)
        v = procs["vehicle"]
        while v.poll() is None:  # a dead peer is noticed here (and by the nodes' heartbeats)
            for role in ("channel", "controller"):
                # status 0: it ended because the vehicle said it is done (the vehicle exits next)
                if procs[role].poll() not in (None, 0) and v.poll() is None:
                    raise LiveError(f"node {role} died (status {procs[role].returncode}) while the vehicle "
                                    f"ran: {_last_line(tmp / f'{role}.err')}; nothing written")
            time.sleep(WATCH_S)
        if v.returncode != 0:
            raise LiveError(f"the vehicle node failed (status {v.returncode}): {_last_line(tmp / 'vehicle.err')}")
        stop({r: p for r, p in procs.items() if r != "vehicle"})
        from vnsim.live.serve import read_counters, read_vehicle

        try:
            stats, vehicle_live = read_vehicle(tmp / "vehicle.out", trigger.name, path)
        except ValueError as exc:
            raise LiveError(f"the vehicle node failed: its result {exc}") from None
        got = {"stats": stats, "live": vehicle_live}
        node_stats = {}
        for role in ("channel", "controller"):
            try:
                node_stats[role] = read_counters(tmp / f"{role}.out")
            except ValueError as exc:
                raise LiveError(f"node {role} failed: it wrote no counters (status {procs[role].returncode}): {exc}") from None
        wall = time.perf_counter() - t0
        doc = live_document(scn, trigger, path, lockstep, speed, got["live"], node_stats, wall)
        doc["rt_priority"] = int(rt_priority)
        d = tx.stage()
        (d / "live.json").write_text(json.dumps(doc, indent=1) + "\n")
        figure(scn, got["live"], d / "live.png",
               f"{scn.name} / {trigger.name}, path {path}, {doc['mode']}: {doc['transmissions']} transmissions")
        one = dataclasses.replace(scn, triggers=(trigger,), runs=1)
        dump = scn.config.model_dump() if scn.config is not None else None
        summary = write_results(tx, one, {trigger.name: got["stats"]}, dump, "live", False)
        return {"summary": summary, "live": doc, "stats": got["stats"], "vehicle": got["live"]}
    finally:
        stop(procs)
        for s in socks.values():
            s.close()
        if threading_main():
            signal.signal(signal.SIGTERM, old_term)
        tx.close()
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)  # the nodes' files (and the vehicle's fragments/)


def clean_stale_tmp() -> None:
    """Remove the temporary directories of launchers that were killed (their pid is in the name)."""
    import shutil

    for q in Path(tempfile.gettempdir()).glob(f"{TMP_PREFIX}*-*"):
        try:
            pid = int(q.name[len(TMP_PREFIX):].split("-", 1)[0])
        except ValueError:
            continue
        if pid != os.getpid() and not children.alive(pid) and q.is_dir():
            shutil.rmtree(q, ignore_errors=True)


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
