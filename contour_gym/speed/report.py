"""Speed benchmarks of the closed-loop kernel (``contour-gym speed [--json] [--quick]``, alias ``bench``).

Everything is measured in one run. Each figure is the median of ``REPEATS`` (>= 5)
timed repeats, and every ratio is formed from the medians of this same run. The
samples counted are the ones the kernel really advanced (the change of ``S[:, S_M]``),
never the ones that were asked for. A run in which a stage stops (diverged or
non-finite) is an error, not a figure.

Figures (see benchmarks/README.md for what they mean and how they are measured):

    kernel_samples_per_s   jitted advance_serial, one stage (circle R = 10 mm,
                           omega = pi rad/s, default ControllerConfig, ideal plant)
    python_samples_per_s   the plain-Python twin (kernels/twin.py) on the same case
    ratio                  kernel / python
    batched                advance_parallel over 1 ... 256 stages, summed samples/s
    batched_speedup_2cores best batched samples/s / kernel_samples_per_s
    threads                numba.get_num_threads()
    toolpath_samples_per_s advance_serial, one stage on the shipped gear program (lines, arcs,
                           blends; the planned feed; the contour error against the programmed
                           path), ideal plant, interleaved with the circle at the same counts
    toolpath_vs_circle     toolpath / circle samples/s of those interleaved repeats
    cold_start_s           fresh process, empty NUMBA_CACHE_DIR: import + Batch + advance(100)
    warm_start_s           the same with the cache the cold run wrote
    machine                cpu count, python, numpy, numba versions
"""
import argparse
import json
import os
import platform
import sys
import time
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from .envs import run_env_benchmarks
from .kernel import REPEATS, WARMUP_SAMPLES, _log, measure_batched, measure_kernel_and_twin, measure_start, measure_toolpath

#: the targets: (key, comparison, value)
TARGETS = {
    "kernel_samples_per_s": (">=", 2.0e6),
    "ratio": (">=", 100.0),
    "batched_speedup_2cores": (">=", 1.6),
    "warm_start_s": ("<", 2.0),
    "env_steps_per_s": (">=", 10_000.0),
    "vector_speedup": (">=", 3.0),
    "randomized_vector_speedup": (">=", 3.0),
    "randomized_busy_vector_speedup": (">=", 1.0),
    "memory_1024_stages_mb": ("<", 200.0),
}

#: per-repeat work: normal / quick
SETTINGS = {
    False: {"kernel_samples": 200_000, "python_samples": 2_000, "batched_total_samples": 2_000_000,
            "toolpath_samples": 15_000},
    True: {"kernel_samples": 50_000, "python_samples": 500, "batched_total_samples": 400_000,
           "toolpath_samples": 5_000},
}

def machine_info() -> Dict[str, Any]:
    import numba

    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "cpu_count": os.cpu_count(),
        "cpus_usable": affinity,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "platform": platform.platform(),
        "loadavg_at_start": load,
    }


# ----------------------------------------------------------------------------- driver
def _met(key: str, value: Optional[float]) -> Optional[bool]:
    if value is None:
        return False
    op, target = TARGETS[key]
    return value >= target if op == ">=" else value < target


#: a further section of figures: (what it measures, for the progress line; a function of quick that
#: returns its figures). The training throughput is one, added by agents/ (the library cannot train).
Section = Tuple[str, Callable[[bool], Dict[str, Any]]]


def run_benchmarks(quick: bool = False, progress: bool = False, sections: Sequence[Section] = ()) -> Dict[str, Any]:
    """Measure every figure in this one run, the given further sections last; returns the dict
    ``--json`` prints."""
    cfg = SETTINGS[bool(quick)]
    result: Dict[str, Any] = {"machine": machine_info()}
    t_start = time.perf_counter()
    raw: Dict[str, Any] = {}

    _log(progress, f"single stage: kernel {cfg['kernel_samples']:,} / twin {cfg['python_samples']:,} samples per repeat")
    kt = measure_kernel_and_twin(cfg["kernel_samples"], cfg["python_samples"], REPEATS, progress)
    raw.update(kt.pop("raw"))
    result.update(kt)

    _log(progress, f"batched (advance_parallel), ~{cfg['batched_total_samples']:,} samples per repeat")
    bt = measure_batched(cfg["batched_total_samples"], REPEATS, progress)
    raw.update(bt.pop("raw"))
    result.update(bt)
    best = max(bt["batched"], key=lambda p: p["samples_per_s"])
    result["batched_best_stages"] = best["stages"]
    result["batched_speedup_2cores"] = best["samples_per_s"] / result["kernel_samples_per_s"]

    _log(progress, f"toolpath (the gear program) against the circle, {cfg['toolpath_samples']:,} samples per repeat")
    tp = measure_toolpath(cfg["toolpath_samples"], REPEATS, progress)
    raw.update(tp.pop("raw"))
    result.update(tp)

    _log(progress, "start-up in fresh subprocesses (cold: empty NUMBA_CACHE_DIR, warm: the same dir again)")
    st = measure_start(REPEATS, progress)
    raw.update(st.pop("raw"))
    result.update(st)

    _log(progress, "environments: single env, native vector env against SyncVectorEnv (64 stages), memory")
    result.update(run_env_benchmarks(quick))

    for what, measure in sections:
        _log(progress, what)
        result.update(measure(quick))

    result["targets"] = {k: {"op": op, "value": v} for k, (op, v) in TARGETS.items()}
    result["met"] = {k: _met(k, result.get(k)) for k in TARGETS}
    result["settings"] = dict(cfg, repeats=REPEATS, quick=bool(quick), warmup_samples=WARMUP_SAMPLES,
                              statistic="median", case="circle R=10 mm, omega=pi rad/s, "
                              "default ControllerConfig (MF-ISMC, Newton CEE, N=10), ideal plant")
    result["raw"] = raw
    result["bench_wall_s"] = time.perf_counter() - t_start
    return result


def _fmt_rate(x: Optional[float]) -> str:
    return "n/a" if x is None else f"{x:,.0f} samples/s"


def format_table(r: Dict[str, Any]) -> str:
    def target(key):
        op, v = TARGETS[key]
        unit = {"kernel_samples_per_s": " samples/s", "ratio": "", "batched_speedup_2cores": "",
                "warm_start_s": " s", "env_steps_per_s": " steps/s", "vector_speedup": "",
                "randomized_vector_speedup": "", "randomized_busy_vector_speedup": "",
                "memory_1024_stages_mb": " MB"}[key]
        return f"{op} {v:,.6g}{unit}"

    def met(key):
        return "yes" if r["met"][key] else "NO"

    rows = [
        ("kernel_samples_per_s", _fmt_rate(r["kernel_samples_per_s"]), target("kernel_samples_per_s"),
         met("kernel_samples_per_s")),
        ("python_samples_per_s", _fmt_rate(r["python_samples_per_s"]), "-", "-"),
        ("ratio (kernel / python)", "n/a" if r["ratio"] is None else f"{r['ratio']:,.1f}", target("ratio"),
         met("ratio")),
        (f"batched_speedup_2cores (best: {r['batched_best_stages']} stages)", f"{r['batched_speedup_2cores']:.2f}",
         target("batched_speedup_2cores"), met("batched_speedup_2cores")),
        ("toolpath_samples_per_s (gear program, one stage)", _fmt_rate(r["toolpath_samples_per_s"]), "-", "-"),
        ("toolpath_vs_circle (same repeats, interleaved)", f"{r['toolpath_vs_circle']:.2f}", "-", "-"),
        ("cold_start_s", f"{r['cold_start_s']:.2f} s", "-", "-"),
        ("warm_start_s", f"{r['warm_start_s']:.2f} s", target("warm_start_s"), met("warm_start_s")),
        ("env_steps_per_s (Circle-v1, 10 ms steps)", f"{r['env_steps_per_s']:,.0f} steps/s",
         target("env_steps_per_s"), met("env_steps_per_s")),
        ("vector_env_steps_per_s (64 stages)", f"{r['vector_env_steps_per_s']:,.0f} steps/s", "-", "-"),
        ("sync_vector_env_steps_per_s (64 envs)", f"{r['sync_vector_env_steps_per_s']:,.0f} steps/s", "-", "-"),
        ("vector_speedup (native / SyncVectorEnv)", f"{r['vector_speedup']:.2f}", target("vector_speedup"),
         met("vector_speedup")),
        ("Randomized-v1 as trained on (64 stages, autoresets): native",
         f"{r['randomized_vector_env_steps_per_s']:,.0f} steps/s", "-", "-"),
        ("  SyncVectorEnv (64 envs)", f"{r['randomized_sync_vector_env_steps_per_s']:,.0f} steps/s", "-", "-"),
        (f"  randomized_vector_speedup (parallel kernel in {r['randomized_parallel_share']:.0%} of calls)",
         f"{r['randomized_vector_speedup']:.2f}", target("randomized_vector_speedup"),
         met("randomized_vector_speedup")),
        ("  with one core busy: native", f"{r['randomized_busy_vector_env_steps_per_s']:,.0f} steps/s", "-", "-"),
        ("  with one core busy: SyncVectorEnv", f"{r['randomized_busy_sync_vector_env_steps_per_s']:,.0f} steps/s",
         "-", "-"),
        (f"  randomized_busy_vector_speedup (parallel in {r['randomized_busy_parallel_share']:.0%} of calls)",
         f"{r['randomized_busy_vector_speedup']:.2f}", target("randomized_busy_vector_speedup"),
         met("randomized_busy_vector_speedup")),
        ("memory_1024_stages_mb", f"{r['memory_1024_stages_mb']:.1f} MB", target("memory_1024_stages_mb"),
         met("memory_1024_stages_mb")),
    ]
    for algo in ("ppo", "sac"):
        if f"{algo}_train_env_steps_per_s" in r:
            rows.append((f"{algo.upper()} training, 8 stages (env alone: {r[f'{algo}_env_only_env_steps_per_s']:,.0f})",
                         f"{r[f'{algo}_train_env_steps_per_s']:,.0f} steps/s", "-", "-"))
            rows.append(("  share of training time in the env", f"{r[f'{algo}_env_share']:.0%}", "-", "-"))
    if "training_skipped" in r:
        rows.append(("training throughput", "skipped", "-", "-"))
    w0 = max(len(x[0]) for x in rows)
    w1 = max(len(x[1]) for x in rows)
    w2 = max(len(x[2]) for x in rows)
    m = r["machine"]
    s = r["settings"]
    lines = [
        f"contour-gym speed{' --quick' if s['quick'] else ''}: {s['case']}",
        f"machine: {m['cpu_count']} CPUs ({m['cpus_usable']} usable), Python {m['python']}, numpy {m['numpy']}, "
        f"numba {m['numba']}, {r['threads']} numba threads ({r['threading_layer']}); "
        f"load average at start {', '.join(f'{x:.2f}' for x in m['loadavg_at_start'] or [])}",
        f"every figure: median of {s['repeats']} repeats in this run; ratios from those medians",
        "",
        f"{'figure':<{w0}}  {'value':>{w1}}  {'target':<{w2}}  met",
        f"{'-' * w0}  {'-' * w1}  {'-' * w2}  ---",
    ]
    lines += [f"{a:<{w0}}  {b:>{w1}}  {c:<{w2}}  {d}" for a, b, c, d in rows]
    lines += [
        "",
        f"per repeat: kernel {s['kernel_samples']:,} samples, twin {s['python_samples']:,} samples, "
        f"batched ~{s['batched_total_samples']:,} samples in all",
        f"start-up (fresh process, import + Batch + advance(100)); whole process incl. interpreter: "
        f"cold {r['cold_start_process_s']:.2f} s, warm {r['warm_start_process_s']:.2f} s",
        "",
        "batched (advance_parallel, radii 8-12 mm, samples/s summed over stages):",
        f"  {'stages':>6}  {'samples/stage':>13}  {'samples/s':>14}  {'vs kernel':>9}  {'cpu/wall':>8}",
    ]
    for p in r["batched"]:
        lines.append(f"  {p['stages']:>6}  {p['samples_per_stage']:>13,}  {p['samples_per_s']:>14,.0f}  "
                     f"{p['samples_per_s'] / r['kernel_samples_per_s']:>9.2f}  {p['cpu_per_wall']:>8.2f}")
    lines.append("  (cpu/wall: CPU seconds the process got per wall second over its threads; "
                 f"{r['threads']} means every thread had a core)")
    if r["raw"].get("start_retries"):
        lines.append(f"start-up pairs measured again because the tree changed or the cache was not "
                     f"what it should be: {r['raw']['start_retries']}")
    if r["raw"].get("twin_error"):
        lines.append(f"\ntwin not measured: {r['raw']['twin_error']}")
    lines.append(f"\nbenchmark wall time {r['bench_wall_s']:.0f} s")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None, sections: Sequence[Section] = ()) -> int:
    parser = argparse.ArgumentParser(prog="contour-gym speed",
                                     description="Measure the closed-loop kernel's and the environments' speed.")
    parser.add_argument("--json", action="store_true", help="print only the JSON dict of the figures")
    parser.add_argument("--quick", action="store_true", help="shorter runs (same number of repeats)")
    parser.add_argument("--strict", action="store_true", help="exit with 1 when a target is not met")
    args = parser.parse_args(list(argv) if argv is not None else None)
    result = run_benchmarks(quick=args.quick, progress=not args.json, sections=sections)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(format_table(result))
    if args.strict and not all(result["met"].values()):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
