"""A thin stable-baselines3 VecEnv over a Gymnasium VectorEnv with next-step autoreset.

SB3 expects same-step autoreset: when an episode ends, the returned observation is
already the next episode's first one and the last one goes in
``infos[i]["terminal_observation"]``. The native ContouringVectorEnv resets on the
step after; this adapter performs that reset step itself, right away, so the
trajectories are the same and SB3 sees its own convention.

With ``history`` K > 1 it shows SB3 the window of each stage's last K observations
(agents/history.py: oldest first, zeros before the run's start). The stacking is done here, not
by a gymnasium wrapper, because the stages reset one by one inside this adapter: each ended
stage's window is zeroed as it restarts, and its ``terminal_observation`` is its last window.
"""
from typing import Any, List, Optional, Sequence, Type

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from agents.history import HistoryWindow, check_history, history_space


def _unstack(info: dict, index: int, n: int) -> dict:
    out = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        if mask is not None and not mask[index]:
            continue
        if isinstance(value, dict):
            out[key] = _unstack(value, index, n)
        elif isinstance(value, np.ndarray) and value.shape[:1] == (n,):
            out[key] = value[index].item() if value.ndim == 1 else value[index]
        else:
            out[key] = value
    return out


class SB3VecEnv(VecEnv):
    """stable-baselines3 view of a Gymnasium VectorEnv (e.g. ContouringVectorEnv); with
    ``history`` K > 1, of the windows of its last K observations."""

    def __init__(self, vector_env, history: int = 1) -> None:
        self.venv = vector_env
        self.history = check_history(history)
        single = vector_env.single_observation_space
        super().__init__(vector_env.num_envs, history_space(single, self.history) if self.history > 1 else single,
                         vector_env.single_action_space)
        self._window = (HistoryWindow(self.num_envs, single.shape[0], self.history, single.dtype)
                        if self.history > 1 else None)
        self._actions: Optional[np.ndarray] = None
        self._seeds: List[Optional[int]] = [None] * self.num_envs

    # -- SB3 API
    def reset(self) -> np.ndarray:
        seed = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seed)
        self._seeds = [None] * self.num_envs
        if self._window is not None:
            self._window.start(np.ones(self.num_envs, dtype=bool), obs)
            return self._window.windows.copy()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        n = self.num_envs
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        done = terminated | truncated
        infos = [_unstack(info, i, n) for i in range(n)]
        for i in range(n):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if self._window is not None:  # every stage moves on, an ended one by its last observation
            obs = self._window.push(obs)
        if done.any():
            terminal = obs.copy()
            # the next-step reset, done now: the ended stages restart, the others stand still
            # (they are parked for this call, so no sample of theirs is simulated)
            obs = self._reset_done(done)
            if self._window is not None:  # the restarted stages' windows: zeros, then their first observation
                self._window.start(done, obs)
                obs = self._window.windows.copy()
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = terminal[i]
        return obs, reward.astype(np.float32), done, infos

    def _reset_done(self, done: np.ndarray) -> np.ndarray:
        # the ended stages' time limits restart too (they kept counting: every episode after a
        # stage's first max_episode_steps was truncated after one step)
        return self.venv.restart_stages(done)

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> List[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> List[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: Type[gym.Wrapper], indices: VecEnvIndices = None) -> List[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs
