"""The native batched environment: every stage steps in one call of the jitted loop."""
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..kernels import layout as K
from ..kernels.observe import OBS_BOUND
from .contouring_env import ContouringEnv, action_space, info_metric_keys
from .options import task_for_env
from .render import Renderer


_VECTOR_INTRO = """
    ## Description

    ``num_envs`` stages of ContouringEnv (the same keyword arguments) stepped together: one
    call of the jitted batched loop advances every stage, spread over the cores. Stage i
    behaves exactly as a ContouringEnv reset with seed + i; its scenario draws and noise come
    from its own SeedSequence, so the batch and N single envs give identical trajectories.
    Autoreset is Gymnasium's next-step mode: the step after a stage's episode ends resets it
    (its action is ignored, its reward is 0, terminated and truncated are False). Infos are
    dicts of arrays with Gymnasium's "_key" masks; ``info["metrics"]`` holds the run metrics
    of the stages whose episode ended in this step. Spaces are the single env's, batched.
    Rendering ("rgb_array") returns one frame per stage. The plant defaults to the calibrated
    bench preset; Randomized-v1 draws each stage's plant around it (see Starting State).

    """


class ContouringVectorEnv(VectorEnv):

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: Optional[str] = None, max_episode_steps: Optional[int] = None,
                 **kwargs: Any) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} must be an integer >= 1")
        # an id's time limit (gym.make_vec passes its max_episode_steps here): a stage whose
        # episode reaches it is truncated, as TimeLimit truncates the single env
        if max_episode_steps is not None and (not isinstance(max_episode_steps, (int, np.integer))
                                              or isinstance(max_episode_steps, bool) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps = {max_episode_steps!r} must be None or an integer >= 1")
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self._steps = np.zeros(int(num_envs), dtype=np.int64)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is not one of None, 'rgb_array'")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.task = task_for_env(self.num_envs, render_mode is not None, kwargs)
        self.single_action_space = action_space(self.task)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.task.obs_dim,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._renderer = Renderer(self.task) if render_mode else None
        self._prev_done = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed: Union[int, Sequence[Optional[int]], None] = None,
              options: Optional[Dict] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        listed = seed is not None and not isinstance(seed, (int, np.integer))
        super().reset(seed=(seed[0] if listed else seed))
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(2 ** 63, size=self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed = {seed!r} must be an int or a list of {self.num_envs} seeds")
        infos = [self.task.reset_stage(i, s) for i, s in enumerate(seeds)]
        self._prev_done[:] = False
        self._steps[:] = 0
        self._started = True
        return self.task.obs.copy(), self._stack(infos)

    def restart_stages(self, which: np.ndarray) -> np.ndarray:
        """Reset the stages ``which`` (bool mask) now instead of at the next step (what an SB3 vector
        env does at an episode's end): their pending resets are dropped and their time limit counts
        again from 0. Returns every stage's observation."""
        for i in np.flatnonzero(which):
            self.task.reset_stage(i)
        self._prev_done[:] = False
        self._steps[which] = 0
        return self.task.obs.copy()

    def step(self, actions: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        task = self.task
        task.checked_actions(actions)  # a bad action changes nothing, not even the pending resets
        resetting = self._prev_done.copy()
        reset_infos = {}
        for i in np.flatnonzero(resetting):
            reset_infos[i] = task.reset_stage(i)
        active = ~resetting
        reward, terminated, truncated = task.step(actions, active=active if resetting.any() else None)
        reward = reward.astype(np.float64)
        reward[resetting] = 0.0
        terminated = terminated & active
        truncated = truncated & active
        self._steps[resetting] = 0
        self._steps[active] += 1
        if self.max_episode_steps is not None:
            truncated = truncated | (active & ~terminated & (self._steps >= self.max_episode_steps))
        done = terminated | truncated
        self._prev_done = done
        infos = self._step_infos(active, terminated, done)
        return task.obs.copy(), reward, terminated, truncated, infos

    # ------------------------------------------------------------------ infos
    def _stack(self, per_stage: Sequence[Dict]) -> Dict:
        info: Dict[str, Any] = {}
        for i, d in enumerate(per_stage):
            info = self._add_info(info, d, i)
        return info

    def _step_infos(self, active: np.ndarray, terminated: np.ndarray, done: np.ndarray) -> Dict:
        task = self.task
        info: Dict[str, Any] = dict(task.window_arrays(), diverged=task.diverged & active)
        for key in list(info):
            info["_" + key] = active.copy()
        C = task.batch.C
        info["gains"] = {"gamma": C[:, K.C_GAMMA].copy(), "a": C[:, K.C_A].copy(), "b": C[:, K.C_B].copy(),
                         "kappa": C[:, K.C_KAPPA].copy(), "mu": C[:, K.C_MU].copy()}
        info["_gains"] = active.copy()
        if done.any():
            metrics = {k: np.zeros(self.num_envs) for k in info_metric_keys(task) + ("diverged",)}
            for i in np.flatnonzero(done):
                m = task.episode_metrics(i)
                for k in metrics:
                    metrics[k][i] = m[k]
            info["metrics"] = metrics
            info["_metrics"] = done.copy()
        return info

    def render(self) -> Optional[Tuple[np.ndarray, ...]]:
        if self.render_mode is None:
            return None
        return tuple(self._renderer.frame(i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()


# the card: the vector description, then the single env's sections from the action space on
ContouringVectorEnv.__doc__ = _VECTOR_INTRO + "## Action Space" + ContouringEnv.__doc__.split("## Action Space", 1)[1]
