"""Generate docs/learned-results.md and its figures: the learned trigger beside ST, ET (σ sweep) and periodic
(period sweep) on fig:states' trade-off, on held-out paths, and its robustness.

    python docs/learned_study.py [--policy scenarios/paper/policy.npz] [--paths 200]

Every scheme runs on paths ``0 … paths − 1`` of ``paper/states`` (seed 1), which ``vnsim learn``
never trains on (it trains from path 10^6), on the compiled engine. Numbers in the tables below
come from these runs only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vnsim.api import load_scenario  # noqa: E402
from vnsim.engine import fast  # noqa: E402
from vnsim.engine.semantics import observation_names  # noqa: E402
from vnsim.learn import evaluate  # noqa: E402
from vnsim.triggers import EventTriggered, Periodic, Policy  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIG = ROOT / "docs" / "figures"
SIGMAS = (0.0001, 0.0005, 0.002, 0.01, 0.02, 0.05, 0.1, 0.1591, 0.3, 0.6)
PERIODS = (0.01, 0.02, 0.04, 0.08, 0.16, 0.32, 0.64)


def row(name, e):
    return {"scheme": name, "rate": e.rate, "error": e.error, "error_ci": e.error_ci, "failed": e.failed,
            "saturations": e.saturations, "paths": e.paths, "error_L": e.extra.get("error_L")}


def run_set(scn, triggers, paths):
    out = []
    for t in triggers:
        t0 = time.perf_counter()
        e = evaluate(scn, t, paths)
        out.append(row(t.name, e))
        print(f"  {t.name}: {e.rate:.2f} tx/s, α error {e.error:.3f} ± {e.error_ci:.3f} deg, failed {e.failed}, "
              f"sat {e.saturations} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return out


def frontier_at(rows, rate):
    """Error of a sweep interpolated (in log rate) at ``rate``; None outside the sweep's range."""
    r = np.array([x["rate"] for x in rows])
    e = np.array([x["error"] for x in rows])
    o = np.argsort(r)
    r, e = r[o], e[o]
    if rate < r[0] or rate > r[-1]:
        return None
    return float(np.interp(np.log(rate), np.log(r), e))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default=str(ROOT / "scenarios" / "learned" / "policy.npz"))
    ap.add_argument("--paths", type=int, default=200)
    args = ap.parse_args()
    paths = np.arange(args.paths)
    scn = load_scenario("paper/states")
    learned = Policy.from_file("learned", args.policy, scn.model)
    res: dict = {"paths": [0, args.paths - 1], "policy": str(Path(args.policy).relative_to(ROOT))}
    print("nominal (alpha_d = 20 deg, p = 8)")
    res["st"] = run_set(scn, [t for t in scn.triggers if t.kind == "self"], paths)
    res["et"] = run_set(scn, [EventTriggered(f"ET σ={s:g}", s) for s in SIGMAS], paths)
    res["periodic"] = run_set(scn, [Periodic(f"periodic {p * 1000:g} ms", p) for p in PERIODS], paths)
    res["learned"] = run_set(scn, [learned], paths)[0]
    lr = res["learned"]["rate"]
    res["et_at_learned_rate"] = frontier_at(res["et"], lr)
    res["periodic_at_learned_rate"] = frontier_at(res["periodic"], lr)
    # robustness: α_d and channel power not seen in training; ET at the paper's σ, periodic at the learned rate
    per = 1.0 / max(lr, 1e-9)
    per = max(scn.dt, round(per / scn.dt) * scn.dt)
    res["robust"] = []
    for key, val in (("vehicle.alphad_deg", 0.0), ("vehicle.alphad_deg", 40.0), ("vehicle.alphad_deg", 50.0),
                     ("channel.power", 6.0), ("channel.power", 12.0)):
        s2 = load_scenario("paper/states", overrides={key: val})
        print(f"{key} = {val}")
        trigs = [learned, EventTriggered("ET σ=0.1591", 0.1591), Periodic(f"periodic {per * 1000:g} ms", per)]
        rows = run_set(s2, trigs, paths)
        res["robust"].append({"key": key, "value": val, "rows": rows})
    (ROOT / "docs" / "learned-results.json").write_text(json.dumps(res, indent=1))
    figures(scn, learned, res, paths)
    write_md(res)


def figures(scn, learned, res, paths):
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for key, style, label in (("et", "o-", "ET (σ sweep)"), ("periodic", "s-", "periodic (period sweep)")):
        rows = sorted(res[key], key=lambda x: x["rate"])
        ax.errorbar([x["rate"] for x in rows], [x["error"] for x in rows], yerr=[x["error_ci"] for x in rows],
                    fmt=style, ms=4, capsize=2, label=label)
        for x in rows:  # errors are over survivors: say how many paths failed
            if x["failed"]:
                ax.annotate(f"{x['failed']} failed", (x["rate"], x["error"]), fontsize=7, xytext=(4, 4),
                            textcoords="offset points")
    for x, m in zip(res["st"], ("^", "v")):
        ax.errorbar([x["rate"]], [x["error"]], yerr=[x["error_ci"]], fmt=m, ms=8, capsize=2, label=x["scheme"])
    L = res["learned"]
    ax.errorbar([L["rate"]], [L["error"]], yerr=[L["error_ci"]], fmt="*", ms=14, color="crimson", capsize=3,
                label="learned (policy.npz)")
    ax.set_xscale("log")
    ax.set_xlabel("transmissions per second (per path)")
    ax.set_ylabel("α tracking error E[(1/T)∫|α − α_d| dt] (deg)")
    ax.set_title(f"paper/states, held-out paths 0–{len(paths) - 1}, 95% CI")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / "learned-tradeoff.png", dpi=130)
    plt.close(fig)

    # what it does: the transmission rate over time, and its decision against U and the last ACK
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    et_sig = min(res["et"], key=lambda x: abs(x["rate"] - res["learned"]["rate"]))["scheme"]
    sig = float(et_sig.split("=")[1])
    for trig in (learned, EventTriggered(et_sig, sig), [t for t in scn.triggers if t.name == "ST-markov"][0]):
        st = fast.run_chunk(scn, trig, paths[:100])
        t, r = st.rate_over_time()
        a1.step(t, r, where="post", label=trig.name)
    a1.set_yscale("log")
    a1.set_xlabel("t (s)")
    a1.set_ylabel("transmissions per second")
    a1.set_title("rate over time (100 paths)")
    a1.legend(fontsize=8)
    names = observation_names(scn.model)
    taus = np.linspace(0.001, 1.0, 200)
    Us = np.geomspace(1e-3, 1.6, 200)
    T, U = np.meshgrid(taus, Us)
    base = {n: 0.0 for n in names}
    base.update(chan_L=4.0, chan_alpha=np.radians(20.0))  # at the set-point, no error
    for R1, c in ((0, "tab:red"), (4, "tab:blue")):
        ob = np.zeros((len(names),) + T.shape)
        for i, n in enumerate(names):
            ob[i] = base[n]
        ob[names.index("tau")] = T
        ob[names.index("U")] = U
        for r in range(4):
            ob[names.index(f"R{r + 1}")] = R1
        s = learned.score(ob.reshape(len(names), -1)).reshape(T.shape)
        a2.contour(T, U, s, levels=[0.0], colors=[c])
        a2.plot([], [], color=c, label=f"last 4 ACKs R = {R1}")
    a2.set_yscale("log")
    a2.set_xlabel("τ, time since the last transmission (s)")
    a2.set_ylabel("U, box half-width (rad)")
    a2.set_title("decision boundary at the set-point\n(transmits right of / above the line)", fontsize=10)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / "learned-behaviour.png", dpi=130)
    plt.close(fig)


def write_md(res):
    def fmt(x):
        return (f"| {x['scheme']} | {x['rate']:.2f} | {x['error']:.3f} ± {x['error_ci']:.3f} | {x['error_L']:.3f} | "
                f"{x['failed']} | {x['saturations']} |")

    head = ("| scheme | tx/s | α error (deg, 95% CI) | L error (m) | failed | saturations |\n"
            "|---|---|---|---|---|---|")
    lines = ["# Learned trigger: results (generated by docs/learned_study.py)", "",
             f"paper/states, held-out paths {res['paths'][0]}–{res['paths'][1]} (training used paths from 10^6), "
             "compiled engine.", "", head]
    lines += [fmt(x) for x in res["st"] + res["et"] + res["periodic"] + [res["learned"]]]
    L = res["learned"]
    lines += ["", f"At the learned rule's rate ({L['rate']:.2f} tx/s) the ET front (interpolated in log rate) gives "
              + (f"{res['et_at_learned_rate']:.3f} deg" if res["et_at_learned_rate"] is not None else "no value "
                 "(outside the σ sweep)")
              + ", the periodic front "
              + (f"{res['periodic_at_learned_rate']:.3f} deg" if res["periodic_at_learned_rate"] is not None
                 else "no value (outside the period sweep)")
              + f"; the learned rule {L['error']:.3f} ± {L['error_ci']:.3f} deg.", "",
              "## Robustness (values not seen in training)", ""]
    for r in res["robust"]:
        lines += [f"### {r['key']} = {r['value']:g}", "", head] + [fmt(x) for x in r["rows"]] + [""]
    (ROOT / "docs" / "learned-results.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
