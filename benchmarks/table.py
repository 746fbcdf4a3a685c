"""Render ``benchmarks/results.json`` (written by ``bench.py``) as markdown tables for docs/benchmarks.md.

Usage: ``python benchmarks/table.py [results.json] [--readme]``; with ``--readme`` the table
replaces the block between ``<!-- perf:begin -->`` and ``<!-- perf:end -->`` in docs/benchmarks.md
(the documentation site's benchmark page; it was the README's section, hence the flag's name), so
the performance section is always generated, never typed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _f(v, spec=".3g"):
    return "—" if v is None else format(v, spec)


def render(res: dict) -> str:
    m = res["machine"]
    load = m.get("load_average_at_start")
    lines = [f"Benchmark ({res['mode']} mode, {res['scenario']}; {m['cpu']}, {m['cores']} cores, load average "
             f"{_load(load)} at the start; numba {m['numba']} ({m.get('numba_num_threads', '?')} threads), "
             f"numpy {m['numpy']}, scipy {m['scipy']}; {res['date']}{_sources(res.get('sources'))})", ""]
    before = res.get("before") or {}
    if res.get("headline"):
        lines += [f"| measure | before ({before.get('commit', '—')}) | now | goal | met |", "|---|---:|---:|---|---|"]
        for r in res["headline"]:
            met = "—" if r["met"] is None else ("yes" if r["met"] else "**no**")
            note = f" ({r['note']})" if r.get("note") else ""
            lines.append(f"| {r['metric']}{note} | {_f(r['before'], '.4g')} | {_f(r['now'], '.4g')} | "
                         f"{r['goal'] or '—'} | {met} |")
        lines += ["", f"Before: `benchmarks/results_{before.get('commit', '')}.json` ({before.get('mode', '?')} "
                      f"mode, {before.get('date', '?')}), the last full run before the lane engine and vnsim's own "
                      "elementary functions; — where it did not measure the same thing.", ""]
    names = [k for k, v in res["fast"]["1"].items() if isinstance(v, dict)]
    runs = res["fast"]["1"][names[0]]["paths"] if names else "?"
    lines += [f"| scheme ({runs} paths x 10 s) | fast 1 thread (ns/sample-step) | fast 2 threads | reference | "
              "solve_ivp | fast vs reference | fast vs solve_ivp | path-s/s (fast, 2 thr) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for n in names:
        f1, f2 = res["fast"]["1"][n], res["fast"]["2"][n]
        r, s = res["reference"][n], res["solve_ivp"][n]
        sp = res["speedup_1_thread"][n]
        lines.append(f"| {n} | {f1['ns_per_sample_step']:.1f} | {f2['ns_per_sample_step']:.1f} | "
                     f"{r['ns_per_sample_step']:.0f} | {s['ns_per_sample_step']:.0f} | "
                     f"{sp['vs_reference']:.0f}x | {sp['vs_solve_ivp']:.0f}x | {f2['path_s_per_s']:.3g} |")
    lines += ["", "ns/sample-step of 2 threads is wall time per sample-step (both cores together).", ""]
    cr = res.get("c_reference")
    if cr and "timing" in cr:  # an older results.json (one C scheme, no timing table) has none
        lines += _c_reference(cr)
    c = res["compile"]
    lines += [f"Cold compile {_f(c.get('cold_vnsim_run_s'), '.1f')} s "
              f"(CPU {_f(c.get('cold_vnsim_run_cpu_s'), '.1f')} s; "
              f"{c.get('cold_note', '')}; kernel cache indexes written: {len(c.get('kernel_cache_indexes', []))}). "
              f"`vnsim run` cached start-up {_f(c.get('vnsim_run_cached_startup_s'), '.2f')} s "
              f"({c.get('vnsim_run_note', '')}; all: "
              f"{', '.join(f'{w:.2f}' for w in c.get('vnsim_run_cached_startup_walls_s', []))} s; CPU time "
              f"{', '.join(f'{w:.2f}' for w in c.get('vnsim_run_cached_startup_cpu_s', []))} s)."]
    if res.get("memory"):
        lines += ["", "| paths (ST-markov) | horizon (s) | threads | wall (s) | peak RSS (MiB) | "
                      "ns/sample-step per thread |", "|---:|---:|---:|---:|---:|---:|"]
        for r in res["memory"]:
            lines.append(f"| {r['paths']:.0e} | {r['horizon_s']:g} | {r['threads']} | {r['wall_s']:.1f} | "
                         f"{r['peak_rss_MiB']:.0f} | {r['ns_per_sample_step_per_thread']:.1f} |")
        if res.get("memory_note"):
            lines.append(f"\n{res['memory_note']}.")
    cp = res.get("compile_profile")
    if cp:
        top = ", ".join(f"{f['function']} {f['exclusive_s']:.1f}" for f in cp["functions"][:8])
        lines += ["", f"Where a cold compile of fig:states' kernel goes ({cp['wall_s']:.1f} s of numba's time in "
                      f"one process, empty cache; seconds per function, exclusive of what it compiles on the "
                      f"way): {top}."]
    bd = res.get("bound")
    if bd and bd.get("loops"):
        lines += ["", f"| lane loop (α–L, {bd['clock_ghz'] or 0:.2f} GHz, {bd['fp_pipes']} SIMD FP pipes: "
                      f"{bd['fp_pipes_note']}) | vector lane-ops per lane-step | of them FMA | bound (ns/lane-step) | "
                      "measured (ns/lane-step) | measured / bound |", "|---|---:|---:|---:|---:|---:|"]
        for name, r in bd["loops"].items():
            if not r.get("ops_per_lane"):
                lines.append(f"| {name} | not vectorised | — | — | {_f(r.get('measured_ns_per_lane_step'), '.2f')} | — |")
                continue
            lines.append(f"| {name} | {r['ops_per_lane']:.0f} | {r['fma_per_lane']:.0f} | "
                         f"{_f(r.get('bound_ns_per_lane_step'), '.2f')} | {_f(r.get('measured_ns_per_lane_step'), '.2f')} | "
                         f"{_f(r.get('measured_over_bound'), '.2f')} |")
        lines.append("\nOperations counted in the optimised LLVM IR of each loop's vector body (`bench.loop_ops`); "
                     "the bound is one vector operation per pipe per cycle (selects, compares and logic included; "
                     "divisions take several cycles, so the bound is optimistic where there are any). The "
                     "transmissions are scalar code and not bounded here: their measured share is in the profile.")
    acc = res.get("accuracy")
    if acc:
        lines += ["", "| elementary function (vnsim.kernel) | arguments | max ulp | mean ulp | domain |",
                  "|---|---:|---:|---:|---|"]
        for name, r in acc["functions"].items():
            lines.append(f"| {name} | {_f(r.get('n'), '.0e')} | {_f(r.get('max_ulp'), '.3f')} | "
                         f"{_f(r.get('mean_ulp'), '.3f')} | {r.get('domain') or 'all'} |")
        lines.append(f"\nAgainst mpmath, from `benchmarks/{'`, `benchmarks/'.join(acc['files'])}`.")
    if res.get("load_average"):
        lines += ["", "Load average (1, 5, 15 min) during the run, on a machine shared with other jobs: "
                  + "; ".join(f"{k} {_load(v)}" for k, v in res["load_average"].items()) + "."]
    if res.get("notes"):
        lines += [""] + [f"- {n}" for n in res["notes"]]
    return "\n".join(lines)


def _c_reference(cr: dict) -> list[str]:
    """The C reference's check, its timing against the fast engine and the `vnsim run` comparison."""
    tm, cli = cr["timing"], cr["cli"]
    builds = cr["time_builds"]
    lines = ["| scalar C reference, same paths, same run | fast, 1 thread (ns/sample-step) | "
             + " | ".join(f"C {b} | C time / fast time | same, CPU time" for b in builds) + " |",
             "|---|---:|" + "---:|---:|---:|" * len(builds)]
    for s in cr["schemes"]:
        r = tm[s]
        lines.append(f"| {s}, {tm['paths']} paths x {tm['horizon_s']:g} s, best of {tm['rounds']} alternating "
                     f"rounds | {r['fast_1_thread']['ns_per_sample_step']:.1f} | "
                     + " | ".join(f"{r[b]['ns_per_sample_step']:.1f} | **{r[b]['ratio_c_over_fast']:.2f}** | "
                                  f"{r[b]['ratio_c_over_fast_cpu']:.2f}" for b in builds) + " |")
    cmds = "; ".join(f"{b}: `{cr['builds'][b]['command']}`" for b in cr["builds"])
    lines += ["", f"C reference: `{cr['source']}` ({next(iter(cr['builds'].values()))['compiler']}), built by the "
                  f"benchmark: {cmds}. The libm builds are timed ({tm['note']})."]
    for s in cr["schemes"]:
        chk, var = cr["check"][s], cr["check_variant"][s]
        per = "; ".join(f"{b}: " + ("equal to the bit" if not v["paths_differing"] else
                                    f"**paths {v['paths_differing']} differ** (tracking error max rel. diff "
                                    f"{v['max_rel_diff_tracking_error']:.2g}, final state "
                                    f"{v['max_rel_diff_final_state']:.2g})") for b, v in chk["builds"].items())
        pv = "; ".join(f"{b}: failed {v['failed_c']} / {var['failed_fast']} (C / fast), transmissions "
                       f"{v['transmissions_c']} / {var['transmissions_fast']}, "
                       + ("equal to the bit" if v["equal"] else "**differ**") for b, v in var["builds"].items())
        lines += ["", f"{s}: the builds with vnsim's elementary functions against the fast engine, path by path on "
                      f"{chk['paths']} paths ({chk['transmissions_engine']} transmissions: every time, R_k, U and "
                      f"saturation; R_k counts, failures, tracking errors, final states): {per}. Variant "
                      f"({var['variant']}, {var['paths']} paths, totals): {pv}."]
    lines += ["", f"As a user runs it ({cli['note']}; {cli['pinned'] or 'not pinned'}): "
                  + ", ".join(f"{k} {v:.1f} ns/path-step" for k, v in cli["ns_per_path_step"].items())
                  + "; C time / `vnsim run` time "
                  + ", ".join(f"{b} **{v:.2f}**" for b, v in cli["ratio_c_over_vnsim_run"].items()) + ".", ""]
    return lines


def _sources(src):
    if not src:
        return ""
    changed = "; **the sources changed during the run**" if src.get("changed_during_run") else ""
    return f"; commit {src.get('git_head')}, sources {src.get('sources_sha256')}{changed}"


def _load(v):
    return "—" if not v else "/".join(f"{x:.2f}" for x in v)


BEGIN, END = "<!-- perf:begin -->", "<!-- perf:end -->"


def update_readme(table: str, readme: Path) -> None:
    """Replace the generated block of ``readme`` with ``table``."""
    text = readme.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{BEGIN}\n{table}\n{END}{tail}")


def render_profile(prof: dict) -> str:
    """``profile.json`` (``profile_kernel.py``): where a path-step of the fast engine goes."""
    lines = ["", f"Where a path-step goes (`benchmarks/profile_kernel.py`, one core, groups of {prof['lanes']} lanes, "
             f"{prof['paths']} paths, load {prof['load_average'][0]:.1f}; each lane loop timed alone as the kernel "
             "compiles it; one transmission (periodic trigger) = partial RK4 step + transmission sequence + booking + log; the schedule column adds what ST's (TI) and G cost at each of its transmissions; "
             f"{prof['ns_per_transmission']:.0f} ns):", ""]
    names = []
    for r in prof["schemes"].values():
        names += [k for k in r["parts_ns_per_path_step"] if k not in names]
    lines.append("| scheme | total ns/path-step | transmissions/path-step | " + " | ".join(names) + " |")
    lines.append("|---|---|---|" + "---|" * len(names))
    for scheme, r in prof["schemes"].items():
        parts = r["parts_ns_per_path_step"]
        lines.append(f"| {scheme} | {r['total_ns_per_path_step']:.1f} | {r['transmissions_per_path_step']:.4f} | "
                     + " | ".join(_f(parts[k], ".1f") if k in parts else "" for k in names) + " |")
    return "\n".join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    readme = "--readme" in argv
    argv = [a for a in argv if a != "--readme"]
    path = Path(argv[0]) if argv else Path(__file__).with_name("results.json")
    table = render(json.loads(path.read_text()))
    prof = path.with_name("profile.json")
    if prof.exists():
        table += "\n" + render_profile(json.loads(prof.read_text()))
    if readme:
        update_readme(table, Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md")
    else:
        print(table)


if __name__ == "__main__":
    main()
