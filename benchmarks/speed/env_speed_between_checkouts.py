"""Randomized vector-env speed of this checkout against another revision, interleaved in one run.

    python -m benchmarks.speed.env_speed_between_checkouts --base REV [--repeats 5] [--num-envs 8] [--steps 2000]
        [--actions random|zero] [--env-id ID]

Checks REV out into a temporary git worktree, then alternates timed child processes of the
two checkouts (each imports its own package through PYTHONPATH, warms up, then steps the
Randomized vector env with uniform random actions, or the zero action, autoresets included,
and prints env-steps per second). Random actions are what training does, but the two
versions may end episodes at different rates (a v0 gain jump can crash a stage, and a reset
costs more than a step); the zero action runs the same episodes on both. --env-id times another registered id (e.g. contour_gym/Machining-v0, whose resets plan a
program's feed and engagement: the family's training distribution). Prints each checkout's median and the ratio of the medians. Wall time: other
work on the machine slows both checkouts alike, since the repeats interleave.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

from benchmarks.speed.checkouts import checkouts

CHILD = r"""
import json, time, numpy as np, gymnasium as gym, contour_gym
env_id = "{env_id}" or next(i for i in ("contour_gym/Randomized-v1", "contour_gym/Randomized-v0") if i in gym.registry)
venv = gym.make_vec(env_id, num_envs={n}, vectorization_mode="vector_entry_point")
rng = np.random.default_rng(0)
venv.reset(seed=0)
shape = (venv.num_envs, venv.single_action_space.shape[0])
act = (lambda: rng.uniform(-1, 1, shape).astype(np.float32)) if "{actions}" == "random" else (lambda: np.zeros(shape, np.float32))
for _ in range(300):
    venv.step(act())
t = time.perf_counter()
for _ in range({steps}):
    venv.step(act())
print(json.dumps({{"env_id": env_id, "steps_per_s": {steps} * venv.num_envs / (time.perf_counter() - t)}}))
"""


def measure(root: str, n: int, steps: int, actions: str, env_id: str = "") -> float:
    env = dict(os.environ, PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", CHILD.format(n=n, steps=steps, actions=actions, env_id=env_id)], env=env, cwd=root, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["steps_per_s"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, help="a git revision to compare with")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--actions", choices=["random", "zero"], default="random")
    p.add_argument("--env-id", default="", help="a registered env id (default: Randomized-v1)")
    args = p.parse_args(argv)
    if args.env_id:
        import gymnasium as gym

        import contour_gym  # noqa: F401  (registers the ids)
        if args.env_id not in gym.registry:
            p.error(f"--env-id {args.env_id!r} is not a registered id")
    with checkouts({"base": args.base, "this": None}) as roots:
        times = {"base": [], "this": []}
        for r in range(args.repeats):
            for name in ("base", "this"):
                times[name].append(measure(roots[name], args.num_envs, args.steps, args.actions, args.env_id))
                print(f"repeat {r + 1}: {name} {times[name][-1]:,.0f} env-steps/s", file=sys.stderr)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{args.env_id or 'Randomized'}: {args.num_envs} stages, {args.actions} actions, {args.repeats} interleaved repeats, load average at the end "
          f"{os.getloadavg()[0]:.2f}")
    print(f"  {args.base}: median {med['base']:,.0f} env-steps/s")
    print(f"  this checkout: median {med['this']:,.0f} env-steps/s")
    print(f"  ratio this / base: {med['this'] / med['base']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
