"""The kernel's and the single env's speed of this checkout against another revision, interleaved in one run.

    python -m benchmarks.speed.speed_between_checkouts --base REV [--repeats 5] [--kernel-samples 200000]
        [--env-steps 2000] [--max-drop 0.10]

The two figures of `contour-gym speed` that issue 21 holds to "no more than 10 % below the previous
commit": ``kernel_samples_per_s`` (the jitted loop ``advance_serial``, one stage, circle R = 10 mm at
omega = pi rad/s, the default controller, the ideal plant, after a 5000-sample warm-up) and
``env_steps_per_s`` (``gym.make("contour_gym/Circle-v1")`` stepping the zero action, resetting at
episode ends, after 50 warm-up steps), each as `contour-gym speed` measures it.

REV is checked out into a temporary git worktree; then timed child processes of the two checkouts
alternate (base, this, base, this, ...), each importing its own package through PYTHONPATH and
printing both figures (each the median of 3 timed runs inside the child; `--clock cpu` times the
stepping thread's CPU time instead of wall time, for a machine other work keeps busy). Prints every repeat,
each checkout's medians, the ratios this / base (and of the best repeats: other work only ever
slows a repeat down), and the load average; exits 1 when a ratio of the medians is below 1 - max_drop. Wall time: other work on the machine slows both checkouts alike, since the
repeats interleave, but a busy machine widens the spread; read the per-repeat figures too.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

from benchmarks.speed.checkouts import checkouts

CHILD = r"""
import json, math, statistics, time
import numpy as np
import gymnasium as gym
import contour_gym
from contour_gym import contours
import os
if os.path.isdir(os.path.join(os.path.dirname(contour_gym.__file__), "sim")):
    from contour_gym.sim.batch import Batch, StageSpec
    from contour_gym.sim.config import ControllerConfig, FeedConfig, PlantConfig
else:  # a checkout from before issue 20's move (an editable install elsewhere may answer contour_gym.sim)
    from contour_gym.simulate import Batch, StageSpec
    from contour_gym.config import ControllerConfig, FeedConfig, PlantConfig
from contour_gym.kernels import layout as K

n, inner = {kernel_samples}, 3
clock = time.{clock}
omega = math.pi
revs = float(math.ceil((5000 + (inner + 1) * n) * K.TAU_S * omega / (2 * math.pi)) + 1)
spec = StageSpec(contours.make("circle", radius=10.0), feed=FeedConfig(omega=omega, revolutions=revs),
                 plant=PlantConfig(), controller=ControllerConfig(), seed=0)
try:
    batch = Batch([spec], parallel=False)
except TypeError:
    batch = Batch([spec])
batch.advance(5000)
kernel = []
for _ in range(inner):
    m0 = batch.S[0, K.S_M]
    t0 = clock()
    batch.advance(n)
    dt = clock() - t0
    if batch.S[0, K.S_STATUS] != 0 or batch.S[0, K.S_M] - m0 != n:
        raise SystemExit("the kernel's stage stopped")
    kernel.append(n / dt)

env = gym.make(next(i for i in ("contour_gym/Circle-v1", "contour_gym/Circle-v0") if i in gym.registry))
env.reset(seed=0)
action = np.zeros(env.action_space.shape, np.float32)
def run(k):
    for _ in range(k):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
run(50)
steps = []
for _ in range(inner):
    t0 = clock()
    run({env_steps})
    steps.append({env_steps} / (clock() - t0))
print(json.dumps({{"kernel_samples_per_s": statistics.median(kernel), "env_steps_per_s": statistics.median(steps),
                  "package": contour_gym.__file__}}))
"""

FIGURES = {"kernel_samples_per_s": "samples/s", "env_steps_per_s": "steps/s"}


def measure(root: str, kernel_samples: int, env_steps: int, clock: str = "perf_counter") -> dict:
    env = dict(os.environ, PYTHONPATH=root)
    code = CHILD.format(kernel_samples=kernel_samples, env_steps=env_steps, clock=clock)
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, check=True, capture_output=True,
                         text=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    if not os.path.realpath(result["package"]).startswith(os.path.realpath(root)):
        raise RuntimeError(f"the child for {root} imported {result['package']}")
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, help="a git revision to compare with (e.g. HEAD~1 or the last release)")
    p.add_argument("--this", default=None, help="a git revision to measure instead of this checkout's working tree")
    p.add_argument("--repeats", type=int, default=5, help="interleaved child processes per checkout")
    p.add_argument("--kernel-samples", type=int, default=200_000, help="samples per timed kernel run")
    p.add_argument("--env-steps", type=int, default=2000, help="steps per timed env run")
    p.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                   help="wall: time.perf_counter, as `contour-gym speed` times; cpu: time.thread_time, the CPU time "
                        "of the stepping thread, which a busy machine distorts less (both figures run on one thread)")
    p.add_argument("--max-drop", type=float, default=0.10, help="exit 1 when a ratio is below 1 - this")
    args = p.parse_args(argv)
    load0 = os.getloadavg()[0]
    with checkouts({"base": args.base, "this": args.this}) as roots:
        runs = {"base": [], "this": []}
        for r in range(args.repeats):
            for name in ("base", "this"):
                runs[name].append(measure(roots[name], args.kernel_samples, args.env_steps,
                                          "perf_counter" if args.clock == "wall" else "thread_time"))
                x = runs[name][-1]
                print(f"repeat {r + 1}: {name:4s} kernel {x['kernel_samples_per_s']:,.0f} samples/s, "
                      f"env {x['env_steps_per_s']:,.0f} steps/s", file=sys.stderr, flush=True)
    print(f"{args.repeats} interleaved repeats, {args.clock} clock, load average {load0:.2f} at the start, {os.getloadavg()[0]:.2f} at the end")
    failed = False
    for key, unit in FIGURES.items():
        med = {k: statistics.median(x[key] for x in v) for k, v in runs.items()}
        best = {k: max(x[key] for x in v) for k, v in runs.items()}
        ratio = med["this"] / med["base"]
        ok = ratio >= 1.0 - args.max_drop
        failed |= not ok
        print(f"  {key}: {args.base} {med['base']:,.0f} {unit}, {args.this or 'this checkout'} {med['this']:,.0f} {unit}, "
              f"ratio {ratio:.3f}{'' if ok else f'  (more than {args.max_drop:.0%} below)'}; best repeats "
              f"{best['base']:,.0f} and {best['this']:,.0f}, ratio {best['this'] / best['base']:.3f}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
