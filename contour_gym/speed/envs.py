"""Environment speed, measured in one run: single env, native vector env against SyncVectorEnv, memory.

Figures (JSON keys):
    env_steps_per_s           gym.make("contour_gym/Circle-v1") with the default 10 ms decision
                              period (100 samples a step), zero actions; median of repeats
    vector_env_steps_per_s    the native ContouringVectorEnv with 64 stages, env-steps/s summed
    sync_vector_env_steps_per_s  Gymnasium's SyncVectorEnv over 64 single envs, same actions
    vector_speedup            their ratio (target >= 3)
    randomized_*              the same as training uses it: Randomized-v1, random actions,
                              autoresets (a new scenario per episode), repeats interleaved;
                              randomized_busy_* with another process keeping one core busy
                              (targets: >= 3 quiet, >= 1 busy); *_parallel_share: the share
                              of calls the native env ran on both cores (thread_choice)
    memory_1024_stages_mb     peak RSS growth building and stepping 1024 batched stages, in a
                              fresh subprocess (target < 200 MB)
"""
import json
import statistics
import subprocess
import sys
import time
from typing import Dict, List, Optional

import numpy as np

STAGES = 64


def _median_rate(step_once, steps: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        step_once(steps)
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def single_env_rate(steps: int, repeats: int) -> float:
    import gymnasium as gym

    import contour_gym  # noqa: F401

    env = gym.make("contour_gym/Circle-v1")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)

    def run(n):
        for _ in range(n):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()

    run(50)  # compile or load the cache
    return _median_rate(run, steps, repeats)


def vector_rates(steps: int, repeats: int) -> Dict[str, float]:
    import gymnasium as gym

    import contour_gym  # noqa: F401

    native = gym.make_vec("contour_gym/Circle-v1", num_envs=STAGES, vectorization_mode="vector_entry_point")
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("contour_gym/Circle-v1") for _ in range(STAGES)])
    actions = np.zeros((STAGES,) + native.single_action_space.shape, np.float32)
    out = {}
    for name, venv in (("vector_env_steps_per_s", native), ("sync_vector_env_steps_per_s", sync)):
        venv.reset(seed=0)

        def run(n, venv=venv):
            for _ in range(n):
                venv.step(actions)

        run(5)
        out[name] = STAGES * _median_rate(run, steps, repeats)
        venv.close()
    out["vector_speedup"] = out["vector_env_steps_per_s"] / out["sync_vector_env_steps_per_s"]
    return out


BUSY_LOOP = "while True:\n    pass\n"


def _busy_core():
    """A process that keeps one core busy (a pure-Python loop) until killed."""
    return subprocess.Popen([sys.executable, "-c", BUSY_LOOP])


def training_vector_rates(steps: int, repeats: int) -> Dict[str, float]:
    """The vector env as training uses it: Randomized-v1 (a new random scenario at every
    episode end, autoresets included), random actions, 64 stages, native against
    SyncVectorEnv, repeats interleaved, on a quiet machine and with a busy core beside it."""
    import gymnasium as gym

    import contour_gym  # noqa: F401

    env_id = "contour_gym/Randomized-v1"
    native = gym.make_vec(env_id, num_envs=STAGES, vectorization_mode="vector_entry_point")
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(STAGES)])
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, STAGES) + native.single_action_space.shape).astype(np.float32)
    envs = {"native": native, "sync": sync}
    for venv in envs.values():
        venv.reset(seed=0)
        for k in range(5):  # compile, load, and fill the caches
            venv.step(actions[k])
    step_count = {"n": 0}

    def run(venv, n):
        for _ in range(n):
            venv.step(actions[step_count["n"] % len(actions)])
            step_count["n"] += 1

    out: Dict[str, float] = {}
    choice = native.unwrapped.task.batch.thread_choice
    for load in ("quiet", "busy"):
        busy = _busy_core() if load == "busy" else None
        try:
            time.sleep(0.2)
            before = dict(choice.chosen)
            rates = {name: [] for name in envs}
            for _ in range(repeats):  # interleaved, so a change of load hits both alike
                for name, venv in envs.items():
                    t0 = time.perf_counter()
                    run(venv, steps)
                    rates[name].append(STAGES * steps / (time.perf_counter() - t0))
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
        key = "randomized" if load == "quiet" else "randomized_busy"
        out[f"{key}_vector_env_steps_per_s"] = statistics.median(rates["native"])
        out[f"{key}_sync_vector_env_steps_per_s"] = statistics.median(rates["sync"])
        out[f"{key}_vector_speedup"] = out[f"{key}_vector_env_steps_per_s"] / out[f"{key}_sync_vector_env_steps_per_s"]
        calls = {mode: choice.chosen[mode] - before[mode] for mode in (True, False)}
        out[f"{key}_parallel_share"] = calls[True] / max(calls[True] + calls[False], 1)
    for venv in envs.values():
        venv.close()
    return out


_MEMORY_PROBE = """
import json
def peak_kb():  # VmHWM: the peak resident set of this process image (reset by exec, unlike ru_maxrss)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
before = peak_kb()
import numpy as np, gymnasium as gym, contour_gym
from contour_gym.envs import ContouringVectorEnv
small = ContouringVectorEnv(num_envs=1, suite="randomized")  # compile / load every kernel first
small.reset(seed=0)
small.step(np.zeros((1,) + small.single_action_space.shape, np.float32))
imported = peak_kb()
venv = gym.make_vec("contour_gym/Randomized-v1", num_envs=1024, vectorization_mode="vector_entry_point")
venv.reset(seed=0)
a = np.zeros((1024,) + venv.single_action_space.shape, np.float32)
for _ in range(20):
    venv.step(a)
after = peak_kb()
print(json.dumps({"import_kb": imported - before, "stages_kb": after - imported}))
"""


def memory_1024_stages_mb() -> Dict[str, float]:
    """Peak RSS growth (MB) of 1024 batched stages beyond the imports and compiled kernels, in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE], capture_output=True, text=True, check=True)
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    return {"memory_1024_stages_mb": probe["stages_kb"] / 1024.0, "memory_imports_mb": probe["import_kb"] / 1024.0}


def run_env_benchmarks(quick: bool = False) -> Dict[str, float]:
    repeats = 3 if quick else 5
    result = {"env_steps_per_s": single_env_rate(500 if quick else 2000, repeats)}
    result.update(vector_rates(10 if quick else 40, repeats))
    result.update(training_vector_rates(10 if quick else 30, repeats))
    result.update(memory_1024_stages_mb())
    return result


TARGETS = {
    "env_steps_per_s": (">=", 10_000.0),
    "vector_speedup": (">=", 3.0),
    "randomized_vector_speedup": (">=", 3.0),
    "randomized_busy_vector_speedup": (">=", 1.0),
    "memory_1024_stages_mb": ("<", 200.0),
}


def main(argv: Optional[List[str]] = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    result = run_env_benchmarks(args.quick)
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    for key, value in result.items():
        target = TARGETS.get(key)
        if target:
            op, bound = target
            met = value >= bound if op == ">=" else value < bound
            print(f"{key:32s} {value:14,.1f}   target {op} {bound:g}: {'met' if met else 'NOT met'}")
        else:
            print(f"{key:32s} {value:14,.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
