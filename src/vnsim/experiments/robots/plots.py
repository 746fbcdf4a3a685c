"""Figures of the robot experiment: the paper's snapshot layout and an animation.

Each snapshot (paper figs. snapshots-event-triggered / snapshots-self-triggered)
has the transmission frequency over time (top left), ``L`` and ``α`` over time
(top right) and a top-down view of the road, the two robots and the leader's
antenna pattern (bottom). Plotting only reads a :class:`RobotRun`.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from vnsim.experiments.robots.run import RobotRun  # noqa: E402
from vnsim.experiments.robots.scenario import LABELS, RobotScenario  # noqa: E402
from vnsim.experiments.robots.summary import formation_time, window_rate  # noqa: E402

SNAPSHOT_TIMES = (1.0, 7.0, 13.0, 20.0)
LOBE_M = 1.5  # display scale of the antenna pattern (m); the pattern is a gain, not a range
C_LEADER, C_FOLLOWER, C_LOBE = "#c0392b", "#1f5fa8", "#1f77b4"


def _robot_outline(x, y, th, scn: RobotScenario):
    p = scn.robot
    rear = p.length - p.front
    corners = np.array([[p.front, 0.5 * p.width], [-rear, 0.5 * p.width],
                        [-rear, -0.5 * p.width], [p.front, -0.5 * p.width]])
    c, s = math.cos(th), math.sin(th)
    return corners @ np.array([[c, s], [-s, c]]) + [x, y]


def antenna_lobe(x, y, th, scn: RobotScenario, n: int = 61):
    """Points of the leader's rear antenna pattern ``cos ψ``, ``|ψ| < 90°`` around the rear axis."""
    rear = scn.robot.length - scn.robot.front
    ax, ay = x - rear * math.cos(th), y - rear * math.sin(th)
    psi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n)
    r = LOBE_M * np.cos(psi)
    ang = th + np.pi + psi
    return ax + r * np.cos(ang), ay + r * np.sin(ang)


def draw_road(ax, scn: RobotScenario):
    left, right = scn.road.edges()
    ax.add_patch(Polygon(np.vstack([left, right[::-1]]), closed=True, facecolor="0.82", edgecolor="none",
                         zorder=0))
    for e in (left, right):
        ax.plot(e[:, 0], e[:, 1], color="0.35", lw=1.2, zorder=1)
    c = scn.road.centre_line
    ax.plot(c[:, 0], c[:, 1], color="#d4a017", lw=1.0, ls=(0, (6, 4)), zorder=1, label="centre line")


def inverse_interval(run: RobotRun) -> np.ndarray:
    """``1 / T_k`` at every sample, ``T_k`` the interval from the last transmission to the next (1/s).

    After the last transmission the interval is open; it is shown as NaN.
    """
    tt = run.tx_times
    out = np.full(len(run.t), np.nan)
    if len(tt) < 2:
        return out
    k = np.searchsorted(tt, run.t + 1e-9, side="right") - 1  # last transmission at or before t
    ok = (k >= 0) & (k < len(tt) - 1)
    out[ok] = 1.0 / (tt[k[ok] + 1] - tt[k[ok]])
    return out


class Snapshot:
    """The three-panel snapshot of one run; :meth:`show` moves it to a time (for the animation).

    Static parts (road, axes, set-points, limits) are drawn once; :meth:`show`
    only updates the data of the curves, robots and antenna pattern.
    """

    def __init__(self, fig, run: RobotRun, scn: RobotScenario, tf: float | None = None,
                 rate: np.ndarray | None = None):
        self.run, self.scn, self.tf = run, scn, tf
        self.rate = window_rate(run) if rate is None else rate
        gs = fig.add_gridspec(2, 2, height_ratios=[1.0, 1.9])
        ax_f = fig.add_subplot(gs[0, 0])
        ax_s = fig.add_subplot(gs[0, 1])
        ax_m = fig.add_subplot(gs[1, :])
        self.axes = (ax_f, ax_s, ax_m)
        grid_max = 1.0 / scn.sample

        # transmission frequency
        (self.l_rate,) = ax_f.plot([], [], color="k", lw=1.2, label="1-s window")
        self.l_inv = None
        # ET is read against the grid maximum; ST's rate is far below it, so it gets its own scale
        top = float(self.rate.max())
        on_scale = top > 0.3 * grid_max
        ymax = grid_max * 1.12 if on_scale else max(5.0, 1.4 * top)
        if on_scale:
            ax_f.axhline(grid_max, color="0.5", ls="--", lw=0.9, label=f"max (every {scn.sample * 1e3:.0f} ms)")
        else:
            ax_f.text(0.02, 0.95, f"grid max {grid_max:.0f} /s (off scale)", transform=ax_f.transAxes,
                      fontsize=7, va="top", color="0.4")
            # with intervals near 1 s the window count only toggles; 1/T_k shows the trend
            self.inv_T = inverse_interval(run)
            (self.l_inv,) = ax_f.plot([], [], color="tab:purple", lw=1.0, ls="-", drawstyle="steps-post",
                                      label=r"$1/T_k$ (current interval)")
        self.l_tf = ax_f.axvline(tf if tf is not None else 0.0, color="tab:green", ls=":", lw=1.2,
                                 label="formation reached")
        ax_f.set(xlim=(0, scn.seconds), ylim=(0, ymax), xlabel="time (s)",
                 ylabel="transmissions / s", title="Transmission frequency")
        ax_f.legend(fontsize=7, loc="center right")
        ax_f.grid(alpha=0.3)
        self.l_tf.set_visible(False)  # after the legend, so its legend entry keeps a visible line

        # L and alpha
        (self.l_L,) = ax_s.plot([], [], color="tab:blue", lw=1.3, label="L (m)")
        ax_s.axhline(scn.Ld, color="tab:blue", ls="--", lw=0.8, label=r"$L_d$")
        ax_s.set(xlim=(0, scn.seconds), ylim=(0, max(scn.L0 * 1.1, 1.5)), xlabel="time (s)", ylabel="L (m)",
                 title=r"Distance $L$ and bearing $\alpha$")
        ax_s.yaxis.label.set_color("tab:blue")
        ax_a = ax_s.twinx()
        (self.l_a,) = ax_a.plot([], [], color="tab:red", lw=1.1, label=r"$\alpha$ (deg)")
        ax_a.axhline(scn.alphad_deg, color="tab:red", ls="--", lw=0.8, label=r"$\alpha_d$")
        a0 = abs(scn.alpha0_deg)
        ax_a.set(ylim=(-1.3 * a0, 1.3 * a0), ylabel=r"$\alpha$ (deg)")
        ax_a.yaxis.label.set_color("tab:red")
        h1, l1 = ax_s.get_legend_handles_labels()
        h2, l2 = ax_a.get_legend_handles_labels()
        ax_s.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right", ncol=2)
        ax_s.grid(alpha=0.3)

        # top-down view
        draw_road(ax_m, scn)
        (self.tr_l,) = ax_m.plot([], [], color=C_LEADER, lw=0.8, alpha=0.6)
        (self.tr_f,) = ax_m.plot([], [], color=C_FOLLOWER, lw=0.8, alpha=0.6)
        self.p_l = Polygon(np.zeros((4, 2)), closed=True, facecolor=C_LEADER, edgecolor="k", lw=0.6,
                           zorder=3, label="leader")
        self.p_f = Polygon(np.zeros((4, 2)), closed=True, facecolor=C_FOLLOWER, edgecolor="k", lw=0.6,
                           zorder=3, label="follower")
        ax_m.add_patch(self.p_l)
        ax_m.add_patch(self.p_f)
        (self.lobe,) = ax_m.plot([], [], color=C_LOBE, ls="--", lw=1.2, zorder=4,
                                 label=r"antenna pattern ($\cos\psi$, $|\psi|<90°$)")
        self.txt = ax_m.text(0.01, 0.98, "", transform=ax_m.transAxes, va="top", fontsize=8)
        c = scn.road.centre_line
        pad = scn.road.half_width + 0.3
        ax_m.set(xlim=(c[:, 0].min() - 0.3, c[:, 0].max() + pad), ylim=(c[:, 1].min() - pad, c[:, 1].max() + 0.3),
                 xlabel="x (m)", ylabel="y (m)", title="Top-down view")
        ax_m.set_aspect("equal")
        (ant,) = ax_m.plot([], [], "o", color=C_LOBE, ms=3, zorder=5)
        self.antenna = ant
        ax_m.legend(fontsize=7, loc="center left", bbox_to_anchor=(0.0, 0.62))

    def show(self, t_snap: float):
        """Show the run up to ``t_snap`` (s)."""
        run, scn = self.run, self.scn
        k = int(round(min(t_snap, scn.seconds) / scn.sample))
        t = run.t[: k + 1]
        self.l_rate.set_data(t, self.rate[: k + 1])
        if self.l_inv is not None:
            self.l_inv.set_data(t, self.inv_T[: k + 1])
        self.l_tf.set_visible(self.tf is not None and self.tf <= t_snap)
        self.l_L.set_data(t, run.L[: k + 1])
        self.l_a.set_data(t, np.rad2deg(run.alpha[: k + 1]))
        self.tr_l.set_data(run.leader[: k + 1, 0], run.leader[: k + 1, 1])
        self.tr_f.set_data(run.follower[: k + 1, 0], run.follower[: k + 1, 1])
        xl, yl, thl = run.leader[k]
        self.p_l.set_xy(_robot_outline(xl, yl, thl, scn))
        self.p_f.set_xy(_robot_outline(*run.follower[k], scn))
        lx, ly = antenna_lobe(xl, yl, thl, scn)
        self.lobe.set_data(lx, ly)
        self.antenna.set_data([lx[0]], [ly[0]])  # ψ = ±90° ends of the lobe sit on the antenna
        tx_now = bool(run.tx[k])
        self.txt.set_text(f"t = {run.t[k]:.2f} s   L = {run.L[k]:.2f} m   "
                          f"α = {math.degrees(run.alpha[k]):+.1f}°" + ("   ● transmitting" if tx_now else ""))


def snapshot_figures(run: RobotRun, scn: RobotScenario, out: Path, times=SNAPSHOT_TIMES) -> list[Path]:
    """The paper's 2×2 snapshot figure (PNG + PDF) and one PNG per snapshot time."""
    out.mkdir(parents=True, exist_ok=True)
    tf = formation_time(run, scn)
    rate = window_rate(run)
    times = [t for t in times if t <= scn.seconds + 1e-9] or [scn.seconds]
    written = []
    fig = plt.figure(figsize=(17, 17), layout="constrained")
    subs = np.atleast_1d(fig.subfigures(2, 2, wspace=0.04, hspace=0.04)).ravel()
    for sub, ts in zip(subs, times):
        Snapshot(sub, run, scn, tf, rate).show(ts)
        sub.suptitle(f"({'abcd'[list(times).index(ts)]}) t = {ts:.0f} s", fontsize=11)
    fig.suptitle(f"{LABELS[run.scheme]}: leader–follower robots, α_d = {scn.alphad_deg:.0f}°, "
                 f"L_d = {scn.Ld:g} m", fontsize=13)
    for ext in ("png", "pdf"):
        p = out / f"snapshots_{run.scheme}.{ext}"
        fig.savefig(p, dpi=90)
        written.append(p)
    plt.close(fig)
    for ts in times:
        fig = plt.figure(figsize=(8.5, 9), layout="constrained")
        Snapshot(fig, run, scn, tf, rate).show(ts)
        fig.suptitle(f"{LABELS[run.scheme]} — t = {ts:.0f} s", fontsize=12)
        p = out / f"snapshot_{run.scheme}_t{int(round(ts)):02d}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        written.append(p)
    return written


def animation(run: RobotRun, scn: RobotScenario, out: Path, frame_dt: float = 0.5, fps: int = 4) -> list[Path]:
    """Animated GIF of the snapshot layout (and MP4 when ffmpeg is on the PATH).

    One frame every ``frame_dt`` simulated seconds played at ``fps``: the defaults
    show 20 s in 10 s (2× real time).
    """
    out.mkdir(parents=True, exist_ok=True)
    tf = formation_time(run, scn)
    rate = window_rate(run)
    times = np.arange(0.0, scn.seconds + 1e-9, frame_dt)
    fig = plt.figure(figsize=(7.5, 8), layout="constrained")
    snap = Snapshot(fig, run, scn, tf, rate)
    title = fig.suptitle(f"{LABELS[run.scheme]} — t = {scn.seconds:.2f} s", fontsize=11)  # lay out with it
    snap.show(scn.seconds)
    fig.canvas.draw()                 # lay out once, with the longest labels
    fig.set_layout_engine("none")     # then freeze it: re-running the layout per frame is slow

    def update(i):
        snap.show(float(times[i]))
        title.set_text(f"{LABELS[run.scheme]} — t = {times[i]:.2f} s")
        return []

    anim = FuncAnimation(fig, update, frames=len(times), blit=False)
    written = [out / f"robots_{run.scheme}.gif"]
    anim.save(written[0], writer=PillowWriter(fps=fps), dpi=60)
    if shutil.which("ffmpeg"):
        written.append(out / f"robots_{run.scheme}.mp4")
        anim.save(written[-1], writer=FFMpegWriter(fps=fps), dpi=80)
    plt.close(fig)
    return written
