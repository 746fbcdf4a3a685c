"""Render ``benchmarks/results.json`` (written by ``bench.py``) as markdown tables for the README.

Usage: ``python benchmarks/table.py [results.json] [--readme]``; with ``--readme`` the table
replaces the block between ``<!-- perf:begin -->`` and ``<!-- perf:end -->`` in README.md, so the
README's performance section is always generated, never typed.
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
    names = [k for k, v in res["fast"]["1"].items() if isinstance(v, dict)]
    lines += ["| scheme | fast 1 thread (ns/sample-step) | fast 2 threads | reference | solve_ivp | "
              "fast vs reference | fast vs solve_ivp | path-s/s (fast, 2 thr) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for n in names:
        f1, f2 = res["fast"]["1"][n], res["fast"]["2"][n]
        r, s = res["reference"][n], res["solve_ivp"][n]
        sp = res["speedup_1_thread"][n]
        lines.append(f"| {n} | {f1['ns_per_sample_step']:.0f} | {f2['ns_per_sample_step']:.0f} | "
                     f"{r['ns_per_sample_step']:.0f} | {s['ns_per_sample_step']:.0f} | "
                     f"{sp['vs_reference']:.0f}x | {sp['vs_solve_ivp']:.0f}x | {f2['path_s_per_s']:.3g} |")
    lines += ["", "ns/sample-step of 2 threads is wall time per sample-step (both cores together).", ""]
    cr = res.get("c_reference")
    if cr:
        chk, var = cr["check"], cr["check_variant"]
        same = all(chk[k] for k in ("transmission_counts_equal", "R_counts_equal", "failures_equal"))
        cpu = cr.get("ratio_c_over_fast_cpu")
        lines += ["| scalar C reference, same paths, same run | C (ns/sample-step) | fast, 1 thread | "
                  "C time / fast time | same, CPU time |", "|---|---:|---:|---:|---:|",
                  f"| {cr['scheme']}, {cr['paths']} paths x {cr['horizon_s']:g} s, best of {cr['rounds']} "
                  f"alternating rounds | {cr['c']['ns_per_sample_step']:.0f} | "
                  f"{cr['fast_1_thread']['ns_per_sample_step']:.0f} | **{cr['ratio_c_over_fast']:.2f}** | "
                  f"{_f(cpu, '.2f')} |", "",
                  f"C reference: `{cr['source']}`, built by the benchmark with `{cr['build']['command']}` "
                  f"({cr['build']['compiler']}). Checked against the fast engine path by path on {chk['paths']} "
                  f"paths: transmission counts, R_k and failures {'equal' if same else '**differ**'}; tracking "
                  f"error max relative difference {chk['max_rel_diff_tracking_error']:.2g}, final state "
                  f"{chk['max_rel_diff_final_state']:.2g}; path 0's transmission times max difference "
                  f"{_f(chk['path0_tx_times_max_abs_diff_s'], '.2g')} s. On a variant with lost-link failures "
                  f"({var['variant']}, {var['paths']} paths): failed {var['failed_c']} (C) / {var['failed_fast']} "
                  f"(fast), transmissions {var['transmissions_c']} / {var['transmissions_fast']}, tracking-error "
                  f"sum relative difference {var['max_rel_diff_tracking_error_sum']:.2g}.", ""]
    lines += ["| target | achieved | goal | met |", "|---|---:|---|---|"]
    for t in res["targets"]:
        met = "—" if t["met"] is None else ("yes" if t["met"] else "**no**")
        lines.append(f"| {t['target']} | {_f(t['achieved'], '.4g')} | {t['goal']} | {met} |")
    c = res["compile"]
    lines += [""]
    if "cold_compile_per_kind_s" in c:
        kinds = c["cold_compile_per_kind_s"]
        lines += ["| compile, trigger kind | " + " | ".join(kinds) + " | import | total |",
                  "|---|" + "---:|" * (len(kinds) + 2),
                  "| cold: empty numba cache (s) | " + " | ".join(f"{v:.1f}" for v in kinds.values())
                  + f" | {c['cold_import_s']:.2f} | {c['cold_import_and_compile_s']:.1f} |",
                  "| cached (s) | " + " | ".join(f"{c['cached_load_per_kind_s'].get(k, float('nan')):.2f}"
                                               for k in kinds)
                  + f" | — | {c['cached_import_and_load_s']:.2f} |", "",
                  f"Compile: {c.get('compile_note', '')}; CPU time (user + system) of the whole process: cold "
                  f"{_f(c.get('cold_process_cpu_s'), '.1f')} s, cached {_f(c.get('cached_process_cpu_s'), '.2f')} s.",
                  ""]
    lines += [f"`vnsim run` cached start-up {_f(c.get('vnsim_run_cached_startup_s'), '.2f')} s "
              f"({c.get('vnsim_run_note', '')}; all: "
              f"{', '.join(f'{w:.2f}' for w in c.get('vnsim_run_cached_startup_walls_s', []))} s; CPU time "
              f"{', '.join(f'{w:.2f}' for w in c.get('vnsim_run_cached_startup_cpu_s', []))} s)."]
    if res.get("memory"):
        lines += ["", "| paths (ST-markov) | horizon (s) | wall (s) | peak RSS (MiB) | ns/sample-step per thread |",
                  "|---:|---:|---:|---:|---:|"]
        for r in res["memory"]:
            lines.append(f"| {r['paths']:.0e} | {r['horizon_s']:g} | {r['wall_s']:.1f} | {r['peak_rss_MiB']:.0f} | "
                         f"{r['ns_per_sample_step_per_thread']:.0f} |")
        if res.get("memory_note"):
            lines.append(f"\n{res['memory_note']}.")
    if res.get("load_average"):
        lines += ["", "Load average (1, 5, 15 min) during the run, on a machine shared with other jobs: "
                  + "; ".join(f"{k} {_load(v)}" for k, v in res["load_average"].items()) + "."]
    if res.get("notes"):
        lines += [""] + [f"- {n}" for n in res["notes"]]
    return "\n".join(lines)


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


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    readme = "--readme" in argv
    argv = [a for a in argv if a != "--readme"]
    path = Path(argv[0]) if argv else Path(__file__).with_name("results.json")
    table = render(json.loads(path.read_text()))
    if readme:
        update_readme(table, Path(__file__).resolve().parents[1] / "README.md")
    else:
        print(table)


if __name__ == "__main__":
    main()
