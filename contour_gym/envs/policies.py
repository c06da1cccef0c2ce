"""Policies in the environments' action space, with stable-baselines3's predict() signature."""
from typing import Any, Optional, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv


class ConstantPolicy:
    """Always the same action: fixed gains (the zero action is the paper's gains)."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation: np.ndarray, state: Optional[Any] = None, episode_start: Optional[Any] = None,
                deterministic: bool = True) -> Tuple[np.ndarray, Optional[Any]]:
        obs = np.asarray(observation)
        if obs.ndim == 2:  # a batch of observations (a vector env)
            return np.tile(self.action, (obs.shape[0], 1)), state
        return self.action.copy(), state


class ReferencePolicy(ConstantPolicy):
    """The paper's hand-tuned MF-ISMC gains: the zero action of any of the environments."""

    def __init__(self, action_size: int) -> None:
        super().__init__(np.zeros(int(action_size), dtype=np.float32))

    @classmethod
    def for_env(cls, env: Union[gym.Env, VectorEnv]) -> "ReferencePolicy":
        space = getattr(env, "single_action_space", None) or env.action_space
        return cls(space.shape[-1])


class RandomPolicy:
    """Uniform random actions in [-1, 1]^n, from its own seeded generator (a run of the same
    policy on the same case is reproducible): the floor every learning result must clear."""

    def __init__(self, action_size: int, seed: int = 0) -> None:
        self.action_size = int(action_size)
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: np.ndarray, state: Optional[Any] = None, episode_start: Optional[Any] = None,
                deterministic: bool = True) -> Tuple[np.ndarray, Optional[Any]]:
        obs = np.asarray(observation)
        shape = (obs.shape[0], self.action_size) if obs.ndim == 2 else (self.action_size,)
        return self.rng.uniform(-1.0, 1.0, shape).astype(np.float32), state
