"""Speed of the closed-loop kernel: the jitted loop against its plain-Python twin, batched stages,
the shipped toolpath against a circle, and start-up (cold and warm numba cache). Each figure is the
median of ``REPEATS`` repeats; `report.run_benchmarks` runs them all in one run."""
import inspect
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

REPEATS = 5  # timed repeats per figure (the median is reported)
STAGE_COUNTS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
WARMUP_SAMPLES = 5000  # past the 0.25 s feed ramp (2500 samples): steady tracking

#: the checkout (or site-packages) folder that holds contour_gym/
_REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _log(progress: bool, msg: str) -> None:
    if progress:
        print(msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- cases
def _benchmark_batch(radii: Sequence[float], samples_needed: int, parallel: Optional[bool] = None):
    """A Batch of circles (mm) at omega = pi rad/s with the default controller and the ideal plant.

    The feed has enough passes of the circle that no stage reaches the end of its run
    (S_M_END) within ``samples_needed`` samples.
    """
    from .. import contours
    from ..sim.config import ControllerConfig, FeedConfig, PlantConfig
    from ..kernels import layout as K
    from ..sim.batch import Batch, StageSpec

    omega = math.pi
    revolutions = float(math.ceil(samples_needed * K.TAU_S * omega / (2.0 * math.pi)) + 1)
    feed = FeedConfig(omega=omega, revolutions=revolutions)
    specs = [
        StageSpec(contours.make("circle", radius=float(r)), feed=feed,
                  plant=PlantConfig(), controller=ControllerConfig(), seed=i)
        for i, r in enumerate(radii)
    ]
    return Batch(specs, parallel=parallel)


def _check_case(batch) -> None:
    """The benchmark case really is MF-ISMC with the Newton CEE, N = 10, on the ideal plant."""
    from ..sim.config import ControllerConfig, ideal_plant
    from ..kernels import layout as K

    c = ControllerConfig()
    if not (c.kind == "mf-ismc" and c.cee == "newton" and c.newton.iterations == 10):
        raise RuntimeError(f"the default ControllerConfig changed: {c.kind}/{c.cee}/N={c.newton.iterations}")
    if not np.array_equal(batch.P[0], ideal_plant().pack()):
        raise RuntimeError("the benchmark plant is not the ideal plant")
    if int(batch.C[0, K.C_CEE]) != K.CEE_NEWTON or int(batch.C[0, K.C_N]) != 10:
        raise RuntimeError("the packed controller row is not the Newton CEE with N = 10")


def _kernel_args(kernel: Callable, batch) -> tuple:
    """The arguments after n of ``kernel`` (jitted or the twin) for ``batch``, no log.

    Taken by name from the kernel's signature (G, GL, F, P, C, S, A, rng, L, log_every ...)
    so that the benchmark follows the kernel when it gains an array the Batch holds.
    """
    fn = getattr(kernel, "py_func", kernel)
    names = list(inspect.signature(fn).parameters)[1:]
    special = {"L": batch._no_log, "log_every": 0}
    return tuple(special[k] if k in special else getattr(batch, k) for k in names)


def _timed_advance(kernel: Callable, n: int, batch) -> Dict[str, float]:
    """Time one kernel call of n samples; count the samples every stage really advanced."""
    from ..kernels import layout as K

    m0 = batch.S[:, K.S_M].copy()
    c0 = time.process_time()
    t0 = time.perf_counter()
    kernel(int(n), *_kernel_args(kernel, batch))
    dt = time.perf_counter() - t0
    cpu = time.process_time() - c0
    done = batch.S[:, K.S_M] - m0
    status = batch.S[:, K.S_STATUS]
    if np.any(status != K.STATUS_RUNNING) or np.any(done != n):
        bad = np.flatnonzero((status != K.STATUS_RUNNING) | (done != n))
        raise RuntimeError(
            f"{getattr(kernel, '__name__', kernel)}: stages {bad.tolist()} stopped "
            f"(status {status[bad].tolist()}, advanced {done[bad].tolist()} of {n} samples)"
        )
    return {"seconds": dt, "samples": float(done.sum()), "samples_per_s": float(done.sum()) / dt,
            "cpu_per_wall": cpu / dt}


def _median(values: List[float]) -> float:
    return float(statistics.median(values))


# ----------------------------------------------------------------------------- measurements
def measure_kernel_and_twin(kernel_samples: int, python_samples: int, repeats: int,
                            progress: bool = False) -> Dict[str, Any]:
    """kernel_samples_per_s, python_samples_per_s and ratio; the repeats interleave the two."""
    from ..kernels.loop import advance_serial

    try:
        from ..kernels.twin import advance_twin
    except ImportError as exc:  # the twin is written by someone else; say so instead of failing
        advance_twin = None
        twin_error = f"{type(exc).__name__}: {exc}"
    else:
        twin_error = None

    needed = WARMUP_SAMPLES + repeats * max(kernel_samples, python_samples)
    kb = _benchmark_batch([10.0], needed, parallel=False)
    _check_case(kb)
    t0 = time.perf_counter()
    advance_serial(WARMUP_SAMPLES, *_kernel_args(advance_serial, kb))  # compiles (or loads the cache) and runs the ramp
    warmup_s = time.perf_counter() - t0
    tb = _benchmark_batch([10.0], needed, parallel=False)
    for name in ("S", "A", "rng"):  # the twin starts from the same steady state
        getattr(tb, name)[...] = getattr(kb, name)

    kernel_runs, twin_runs = [], []
    for r in range(repeats):
        kernel_runs.append(_timed_advance(advance_serial, kernel_samples, kb))
        if advance_twin is not None:
            twin_runs.append(_timed_advance(advance_twin, python_samples, tb))
        _log(progress, f"  repeat {r + 1}/{repeats}: kernel {kernel_runs[-1]['samples_per_s']:,.0f}/s"
             + (f", twin {twin_runs[-1]['samples_per_s']:,.0f}/s" if twin_runs else ""))
    kernel = _median([x["samples_per_s"] for x in kernel_runs])
    python = _median([x["samples_per_s"] for x in twin_runs]) if twin_runs else None
    return {
        "kernel_samples_per_s": kernel,
        "python_samples_per_s": python,
        "ratio": kernel / python if python else None,
        "raw": {
            "kernel_samples_per_s": [x["samples_per_s"] for x in kernel_runs],
            "python_samples_per_s": [x["samples_per_s"] for x in twin_runs],
            "kernel_cpu_per_wall": [x["cpu_per_wall"] for x in kernel_runs],
            "kernel_first_call_s": warmup_s,
            "twin_error": twin_error,
        },
    }


def measure_toolpath(samples: int, repeats: int, progress: bool = False) -> Dict[str, Any]:
    """toolpath_samples_per_s and toolpath_vs_circle: the gear program against the circle,
    one stage each on the ideal plant, repeats interleaved (the program's run, 8.8 s, holds
    the warm-up and every repeat: no stage reaches its end)."""
    from ..sim.config import ControllerConfig, PlantConfig
    from ..contours.feed import plan_feed
    from ..envs.toolpaths import program_path
    from ..kernels.loop import advance_serial
    from ..sim.batch import Batch, StageSpec
    from .. import contours

    gear = contours.from_gcode(program_path("gear"))
    feed = plan_feed(gear)
    if WARMUP_SAMPLES + repeats * samples >= feed.n_samples:
        raise RuntimeError(f"the gear program's {feed.n_samples} samples cannot hold {repeats} repeats of {samples}")
    tb = Batch([StageSpec(gear, feed, PlantConfig(), ControllerConfig(), 0)], parallel=False)
    cb = _benchmark_batch([10.0], WARMUP_SAMPLES + repeats * samples, parallel=False)
    for b in (tb, cb):
        advance_serial(WARMUP_SAMPLES, *_kernel_args(advance_serial, b))
    tool, circle = [], []
    for r in range(repeats):
        tool.append(_timed_advance(advance_serial, samples, tb)["samples_per_s"])
        circle.append(_timed_advance(advance_serial, samples, cb)["samples_per_s"])
        _log(progress, f"  repeat {r + 1}/{repeats}: toolpath {tool[-1]:,.0f}/s, circle {circle[-1]:,.0f}/s")
    return {"toolpath_samples_per_s": _median(tool), "toolpath_circle_samples_per_s": _median(circle),
            "toolpath_vs_circle": _median(tool) / _median(circle),
            "raw": {"toolpath_samples_per_s": tool, "toolpath_circle_samples_per_s": circle}}


def measure_batched(total_samples: int, repeats: int, progress: bool = False) -> Dict[str, Any]:
    """advance_parallel over STAGE_COUNTS stages, stages * n ~ total_samples per repeat."""
    import numba

    from ..kernels.loop import advance_parallel

    points, raw = [], {}
    for stages in STAGE_COUNTS:
        # radii 8 ... 12 mm spread over the batch (one stage: 10 mm), all at omega = pi rad/s
        radii = [10.0] if stages == 1 else list(np.linspace(8.0, 12.0, stages))
        n = max(1, int(round(total_samples / stages)))
        batch = _benchmark_batch(radii, WARMUP_SAMPLES + repeats * n, parallel=True)
        advance_parallel(WARMUP_SAMPLES, *_kernel_args(advance_parallel, batch))  # compile/load once, then past the ramp
        runs = [_timed_advance(advance_parallel, n, batch) for _ in range(repeats)]
        sps = _median([x["samples_per_s"] for x in runs])
        # CPU seconds this process got per wall second (all threads): ~threads when the cores
        # were free, lower when other processes took them
        cpu = _median([x["cpu_per_wall"] for x in runs])
        points.append({"stages": stages, "samples_per_stage": n, "samples_per_s": sps, "cpu_per_wall": cpu})
        raw[str(stages)] = [x["samples_per_s"] for x in runs]
        _log(progress, f"  {stages:4d} stages x {n:8d} samples: {sps:,.0f} samples/s (cpu/wall {cpu:.2f})")
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = None
    return {"batched": points, "threads": int(numba.get_num_threads()), "threading_layer": layer,
            "raw": {"batched_samples_per_s": raw}}


_START_SCRIPT = r"""
import json, time
t0 = time.perf_counter()
import contour_gym.sim.batch as simulate
from contour_gym import contours
batch = simulate.Batch([simulate.StageSpec(contours.make("circle", radius=10.0))])
batch.advance(100)
dt = time.perf_counter() - t0
from contour_gym.kernels.loop import advance_serial
st = advance_serial.stats
print("BENCH_START " + json.dumps({"seconds": dt, "status": int(batch.status[0]),
      "cache_hits": int(sum(st.cache_hits.values())), "cache_misses": int(sum(st.cache_misses.values()))}))
"""


def _start_once(cache_dir: str) -> Dict[str, Any]:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = cache_dir
    env["PYTHONPATH"] = _REPO_ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _START_SCRIPT], env=env, cwd=cache_dir,
                          capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    line = [x for x in proc.stdout.splitlines() if x.startswith("BENCH_START ")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"start-up subprocess failed (rc {proc.returncode}):\n{proc.stderr[-2000:]}")
    out = json.loads(line[-1][len("BENCH_START "):])
    out["process_wall_s"] = wall
    return out


def _source_stamp() -> Dict[str, float]:
    """Modification times of the package's sources (numba's cache index is keyed on them)."""
    out = {}
    for root, _, files in os.walk(os.path.join(_REPO_ROOT, "contour_gym")):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(root, f)
                try:
                    out[path] = os.stat(path).st_mtime
                except OSError:
                    pass
    return out


def measure_start(repeats: int, progress: bool = False, max_retries: int = 3) -> Dict[str, Any]:
    """cold_start_s / warm_start_s: each repeat is a new empty cache dir, used cold then warm.

    A pair is measured again (at most ``max_retries`` times per repeat) when a source file
    of the package changed between its cold and warm run, or when the warm run compiled
    advance_serial or the cold run found it cached: then the pair did not measure what
    it says (this happens while someone edits the tree); the number of such retries is
    reported in raw["start_retries"].
    """
    cold, warm, retries = [], [], 0
    for r in range(repeats):
        for attempt in range(max_retries + 1):
            cache_dir = tempfile.mkdtemp(prefix="contour_gym_bench_cache_")
            try:
                stamp = _source_stamp()
                c = _start_once(cache_dir)
                w = _start_once(cache_dir)
                changed = _source_stamp() != stamp
            finally:
                shutil.rmtree(cache_dir, ignore_errors=True)
            for name, x in (("cold", c), ("warm", w)):
                if x["status"] != 0:
                    raise RuntimeError(f"{name} start: the stage stopped with status {x['status']}")
            valid = not changed and c["cache_hits"] == 0 and w["cache_hits"] > 0 and w["cache_misses"] == 0
            if valid:
                break
            retries += 1
            why = "the sources changed" if changed else f"cache hits/misses cold {c['cache_hits']}/{c['cache_misses']}, " \
                f"warm {w['cache_hits']}/{w['cache_misses']}"
            _log(progress, f"  repeat {r + 1}: pair not valid ({why}); measuring it again")
        else:
            raise RuntimeError(f"start-up repeat {r + 1}: no valid cold/warm pair in {max_retries + 1} attempts")
        cold.append(c)
        warm.append(w)
        _log(progress, f"  repeat {r + 1}/{repeats}: cold {c['seconds']:.2f} s, warm {w['seconds']:.2f} s")
    return {
        "cold_start_s": _median([x["seconds"] for x in cold]),
        "warm_start_s": _median([x["seconds"] for x in warm]),
        "cold_start_process_s": _median([x["process_wall_s"] for x in cold]),
        "warm_start_process_s": _median([x["process_wall_s"] for x in warm]),
        "raw": {"cold_start_s": [x["seconds"] for x in cold], "warm_start_s": [x["seconds"] for x in warm],
                "warm_cache_hits": [x["cache_hits"] for x in warm], "start_retries": retries},
    }
