"""The normalised reward's spread under VecNormalize (SB3), MDP v1 against v2.

Steps Randomized training draws (Randomized-v1's draws: v1 on MDP v1, Randomized-v4 on v2) with
the zero action and with uniform random actions through SB3's VecNormalize (norm_reward, gamma
0.99, its defaults) and prints, per MDP and policy, the raw step cost's median, the return std
VecNormalize divides by at the end, and the normalised reward's median and 5-95 % range, and the
crash share. Writes DIR/reward_scale.json, report.txt and meta.json (the figures quoted are in
benchmarks/results/reward_scale).

    python -m benchmarks.studies.reward_scale --out DIR [--force] [--steps 4000]
"""
import argparse
import sys

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

import contour_gym  # noqa: F401
from agents.sb3_vec_env import SB3VecEnv
from baselines.study_record import add_out_arguments, open_record

IDS = {"v1": "contour_gym/Randomized-v1", "v2": "contour_gym/Randomized-v4"}


def spread(env_id: str, policy: str, steps: int, seed: int) -> dict:
    venv = SB3VecEnv(gym.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point"))
    venv.seed(seed)
    norm = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=0.99)
    norm.reset()
    rng = np.random.default_rng(seed)
    raw, scaled, crashes, ends = [], [], 0, 0
    for _ in range(steps // 8):
        act = np.zeros((8, 5), np.float32) if policy == "zero" else rng.uniform(-1, 1, (8, 5)).astype(np.float32)
        _, r, done, infos = norm.step(act)
        raw.append(norm.get_original_reward())
        scaled.append(r)
        ends += int(done.sum())
        crashes += sum(bool(i.get("diverged")) for i, d in zip(infos, done) if d)
    raw, scaled = np.concatenate(raw), np.concatenate(scaled)
    p5, p50, p95 = np.quantile(scaled, [0.05, 0.5, 0.95])
    return {"raw_cost_median": float(-np.median(raw)), "return_std": float(np.sqrt(norm.ret_rms.var)),
            "normalised_median": float(p50), "normalised_p5": float(p5), "normalised_p95": float(p95),
            "episodes_ended": ends, "crashes": crashes, "steps": int(raw.size)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="env steps per MDP and policy, in [80, 10**6]")
    parser.add_argument("--seed", type=int, default=11)
    add_out_arguments(parser)
    args = parser.parse_args(argv)
    if not 80 <= args.steps <= 10 ** 6:
        parser.error(f"--steps = {args.steps!r} must be in [80, 10**6]")
    record = open_record(parser, args, module="benchmarks.studies.reward_scale", argv=argv, seeds={"seed": args.seed})
    out = {}
    for mdp, env_id in IDS.items():
        for policy in ("zero", "random"):
            r = out[f"{mdp}_{policy}"] = spread(env_id, policy, args.steps, args.seed)
            record.print(f"MDP {mdp} {policy:6s}: raw cost median {r['raw_cost_median']:.3f}, return std "
                         f"{r['return_std']:.2f}, normalised median {r['normalised_median']:.4f} "
                         f"(5-95 %: {r['normalised_p5']:.4f} .. {r['normalised_p95']:.4f}), "
                         f"{r['crashes']} crashes in {r['episodes_ended']} runs")
    record.add_json("reward_scale.json", {"steps": args.steps, "seed": args.seed, "ids": IDS, "results": out})
    record.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
