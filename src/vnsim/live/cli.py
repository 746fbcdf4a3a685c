"""The ``vnsim live`` and ``vnsim live-node`` commands (registered by the main CLI)."""

from __future__ import annotations

from typing import Optional

import typer


def _addr(option: str, value: str):
    from vnsim.terminal import fail

    host, _, port = value.rpartition(":")
    try:
        p = int(port)
        if not 0 < p < 65536:
            raise ValueError
    except ValueError:
        fail(f"{option}: expected HOST:PORT with a port in 1..65535, got {value!r}")
    return host or "127.0.0.1", p


def live_command(
    scenario: str = typer.Argument(..., help="Scenario TOML file, or a bundled name such as paper/states."),
    trigger: str = typer.Option(..., "--trigger", help="The trigger (a [[trigger]] name of the scenario)."),
    out: str = typer.Option(..., "--out", help="Output directory (created; refused if it holds results)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", min=0.0, help="Override [scenario] horizon (s)."),
    speed: float = typer.Option(1.0, "--speed", help="Real time: one dt of simulated time per dt x F of wall time."),
    lockstep: bool = typer.Option(False, "--lockstep", help="No wall clock: a step is taken when every message "
                                                           "due at it has been handled (equals vnsim run)."),
    path: int = typer.Option(0, "--path", min=0, help="The path index (its draws; vnsim run's path I)."),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="Extra latency the channel adds to what it forwards."),
    jitter_ms: float = typer.Option(0.0, "--jitter-ms", help="Extra uniform jitter in [0, J] ms the channel adds."),
    force: bool = typer.Option(False, "--force", help="Replace the results already in OUT."),
    rt_priority: int = typer.Option(0, "--rt-priority", help="Run the nodes with the real-time policy SCHED_FIFO "
                                                              "at this priority (1..99; Linux, root or "
                                                              "CAP_SYS_NICE); 0: the normal scheduler."),
):
    """Run one path with the vehicle, the channel emulator and the controller as three processes over UDP.

    Writes OUT/summary.json (as vnsim run, for this path), live.json (wall time, deadline
    misses, latency percentiles, datagram counts per node) and live.png. Exit status: 0 done;
    2 bad input; 1 a node failed; 130 Ctrl-C, 143 SIGTERM (the nodes are stopped, nothing written).
    """
    from vnsim.terminal import console, fail
    from vnsim.config import ConfigError
    from vnsim.live.launcher import LiveError, run_live
    from vnsim.resultdir import OutDirError

    try:
        res = run_live(scenario, trigger, out, seconds, speed, lockstep, path, latency_ms, jitter_ms, force,
                       rt_priority=rt_priority)
    except (ConfigError, OutDirError) as exc:
        fail(str(exc))
    except LiveError as exc:
        fail(str(exc), 1 if "failed" in str(exc) or "did not start" in str(exc) else 2)
    except KeyboardInterrupt as exc:
        import sys

        from vnsim.live.launcher import Terminated

        print("interrupted; nodes stopped, nothing written", file=sys.stderr)
        raise typer.Exit(143 if isinstance(exc, Terminated) else 130)
    doc = res["live"]
    lat = doc["latency_ms"]
    line = (f"{doc['mode']}: {doc['steps']} steps, {doc['transmissions']} transmissions in {doc['wall_s']:.2f} s")
    if doc["deadline_misses"] is not None:
        line += f"; deadline misses {doc['deadline_misses']} ({doc['deadline_miss_fraction']:.2%})"
    for node, typ in (("controller", "data"), ("vehicle", "ack"), ("vehicle", "control")):
        d = lat.get(node, {}).get(typ)
        if d and d["n"]:
            line += f"; {typ} p50 {d['p50']:.3f} p99 {d['p99']:.3f} max {d['max']:.3f} ms"
    console.print(line, highlight=False)
    console.print(f"wrote {out}/summary.json, live.json, live.png", highlight=False)


def live_node_command(
    role: str = typer.Argument(..., help="vehicle, channel or controller."),
    scenario: str = typer.Argument(..., help="Scenario TOML file, or a bundled name."),
    trigger: str = typer.Option(..., "--trigger", help="The trigger (a [[trigger]] name)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", min=0.0, help="Override [scenario] horizon (s)."),
    path: int = typer.Option(0, "--path", min=0, help="The path index."),
    bind: Optional[str] = typer.Option(None, "--bind", help="HOST:PORT to listen on (default: this role's "
                                                             "address among --vehicle/--channel/--controller)."),
    vehicle: str = typer.Option("127.0.0.1:47101", "--vehicle", help="The vehicle's HOST:PORT."),
    channel: str = typer.Option("127.0.0.1:47102", "--channel", help="The channel emulator's HOST:PORT."),
    controller: str = typer.Option("127.0.0.1:47103", "--controller", help="The controller's HOST:PORT."),
    lockstep: bool = typer.Option(False, "--lockstep", help="Vehicle: no wall clock."),
    speed: float = typer.Option(1.0, "--speed", help="Vehicle: wall time per dt is dt x F."),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="Channel: extra latency (ms)."),
    jitter_ms: float = typer.Option(0.0, "--jitter-ms", help="Channel: extra jitter (ms)."),
    rt_priority: int = typer.Option(0, "--rt-priority", help="SCHED_FIFO priority of this node (0: normal)."),
    fd: Optional[int] = typer.Option(None, "--fd", help="Use this inherited, bound UDP socket (the launcher's)."),
    out_file: Optional[str] = typer.Option(None, "--out-file", help="Write the node's results/counters here."),
    ready_file: Optional[str] = typer.Option(None, "--ready-file", help="Create this file once listening."),
    peer_wait: float = typer.Option(2.0, "--peer-wait", help="Seconds to wait for each peer's first heartbeat once "
                                                             "this node runs (then 1.5 s of silence is a lost peer)."),
):
    """Run one node of vnsim live alone (addresses configurable, loopback by default).

    Each node sends heartbeats to the other two and exits when one is lost: no heartbeat
    within --peer-wait s of its start, or none for 1.5 s after that. Exit status: 0 done (the
    channel and the controller: SIGTERM, or the vehicle finished its path); 1 a socket error;
    2 bad input; 3 a peer lost (one line naming it); 130 Ctrl-C.
    """
    from vnsim.terminal import fail
    from vnsim.config import ConfigError
    from vnsim.live.launcher import LiveError, check_rt_priority, load
    from vnsim.live.heartbeat import EXIT_PEER, PeerLost
    from vnsim.live.serve import main_node

    if role not in ("vehicle", "channel", "controller"):
        fail(f"ROLE: unknown value {role!r}; allowed: 'vehicle', 'channel', 'controller'")
    peers = {"vehicle": _addr("--vehicle", vehicle), "channel": _addr("--channel", channel),
             "controller": _addr("--controller", controller)}
    try:
        scn, trig = load(scenario, trigger, seconds, path)
        check_rt_priority(rt_priority)
        if not 0.0 < peer_wait <= 3600.0:
            raise LiveError(f"--peer-wait: must be in (0, 3600] s, got {peer_wait}")
    except (ConfigError, LiveError) as exc:
        fail(str(exc))
    addr = _addr("--bind", bind) if bind else peers[role]
    try:
        main_node(role, scn, trig, path, addr, fd, peers, out_file, ready_file, lockstep, speed, latency_ms,
                  jitter_ms, rt_priority, peer_wait)
    except PeerLost as exc:
        import os
        import sys

        try:
            fail(f"{role}: {exc}", EXIT_PEER)
        except typer.Exit:
            sys.stderr.flush()
            os._exit(EXIT_PEER)  # at once: no interpreter teardown (numba's) between the line and the exit
    except OSError as exc:
        fail(f"{role}: {exc.strerror or exc}", 1)
    except KeyboardInterrupt:
        raise typer.Exit(130)
