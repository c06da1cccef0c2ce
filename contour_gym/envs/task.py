"""The task over a batch of stages: actions to gains, observations, reward, episode ends, metrics.

The physics lives in the kernel (simulate.Batch); this module is the dm_control-style
Task on top of it, shared by the single env (one stage) and the vector env (many), so
both step through exactly the same code.
"""
import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..sim.config import ControllerConfig, PlantConfig
from ..kernels import layout as K
from ..kernels.env_step import NI, after_step, before_step, step_stages
from ..kernels.bumpless import bumpless_switch
from ..kernels.observe import observe
from ..kernels.observe_v2 import observe_v2
from ..kernels.program_features import N_PROGRAM_FEATURES, PROGRAM_FEATURE_NAMES, program_features
from ..sim.metrics import metrics_from_accumulators
from ..sim.batch import Batch, StageSpec, metric_contour
from ..sim.trace_metrics import trace_metrics as metrics_of_trace
from ..validation import check_range
from ..sim.cutting import CuttingModel
from .action import ActionConfig, as_action, check_sets_in_box
from .engagement_obs import engagement_windows_of
from .mdp import checked_mdp, crash_charge_v2
from .observation_scales import observation_scales
from .cutting_load import cutting_info
from .gains import GAIN_NAMES
from .reward import RewardConfig
from .suites import Draw, Scenario, with_feasibility

PARKED = -1.0  # a status the kernel skips: a stage reset in this step does not advance


PROGRAM_POINTS = 2000  # times at which the run's reference is read for its peaks (1-3 ms apart)


PREVIEW_DT_V2 = 0.025  # s between MDP v2's preview points (8 of them by default: 200 ms ahead)
PREVIEW_V2 = 8


def extra_names(action: ActionConfig) -> List[str]:
    """MDP v2's last-action entries, only where the action differs from the gains in force: the
    target of target mode (the gains glide to it at the rate limit), the move asked in increment
    mode, the line coordinate's target on a gain line; none with parameter sets."""
    if action.action_mode == "sets":
        return []
    if action.gain_line is not None:
        return ["target_line"]
    prefix = "target_" if action.action_mode == "target" else "move_"
    return [prefix + g for g in action.tuned_gains]


def observation_names_v2(action: ActionConfig, n_preview: int, with_program: bool = False) -> List[str]:
    """The names of MDP v2's observation entries (kernels/observe_v2.py's columns)."""
    names = ["cee_signed", "cee_rate", "track_err_x", "track_err_y", "sigma_x", "sigma_y",
             "window_contour_err_mean", "window_contour_err_max", "feedrate", "curvature", "engaged", "time_to_go"]
    for k in range(n_preview):
        names += [f"feedrate_ahead_{k + 1}", f"curvature_ahead_{k + 1}", f"engaged_ahead_{k + 1}"]
    names += [f"gain_{g}" for g in action.tuned_gains] + ["command_x", "command_y"] + extra_names(action)
    return names + (list(PROGRAM_FEATURE_NAMES) if with_program else [])


def observation_names(tuned: Sequence[str], n_preview: int, with_program: bool = False) -> List[str]:
    names = ["cee_signed", "cee_rate", "track_err_x", "track_err_y", "sigma_x", "sigma_y",
             "window_contour_err_mean", "window_contour_err_max", "feedrate", "curvature"]
    for k in range(n_preview):
        names += [f"feedrate_ahead_{k + 1}", f"curvature_ahead_{k + 1}"]
    names += [f"gain_{g}" for g in GAIN_NAMES] + ["command_x", "command_y"]
    names += [f"last_action_{g}" for g in tuned]
    return names + (list(PROGRAM_FEATURE_NAMES) if with_program else [])


_PLANT_DICTS: Dict[int, Tuple[PlantConfig, Dict]] = {}


def _immutable(value: object) -> bool:
    return isinstance(value, (bool, int, float, str)) or (isinstance(value, tuple) and all(map(_immutable, value)))


def plant_dict(plant: PlantConfig) -> Dict:
    """plant.as_dict(), a new dict each call; remembered for that very object when every value is
    immutable (a fixed env resets onto the same plant each episode; dataclasses.asdict's deep copy
    costs about 0.1 ms)."""
    entry = _PLANT_DICTS.get(id(plant))
    if entry is None or entry[0] is not plant:  # the entry holds its plant, so its id is not reused
        d = plant.as_dict()
        if not all(map(_immutable, d.values())):
            return d
        if len(_PLANT_DICTS) > 256:
            _PLANT_DICTS.clear()
        entry = _PLANT_DICTS[id(plant)] = (plant, d)
    return dict(entry[1])


def _not_finite(actions) -> ValueError:
    """The error for an action with a NaN or an infinity (built only when one is raised)."""
    return ValueError(f"action = {np.asarray(actions)!r} must be finite; the allowed range is [-1, 1]")


class ContouringTask:
    """B stages with their own scenario, gains and random streams.

    ``action`` is the action's parameterisation (an ActionConfig; a list of gain names is
    ActionConfig(tuned_gains=names)); the gain map is centred on ``controller``'s gains."""

    def __init__(self, num_stages: int, draw: Union[Draw, Sequence[Draw]], controller: ControllerConfig,
                 action: Union[ActionConfig, Sequence[str]], decision_period: float = 0.01,
                 reward: RewardConfig = RewardConfig(), n_preview: int = 2, program_preview: bool = False,
                 log_every: int = 0, trace_metrics: bool = False, cutting_load: Optional[CuttingModel] = None,
                 mdp: str = "v1") -> None:
        check_range("decision_period", decision_period, K.TAU_S, 10.0)
        self.samples_per_step = int(round(decision_period / K.TAU_S))
        if abs(self.samples_per_step * K.TAU_S - decision_period) > 1e-9:
            raise ValueError(f"decision_period = {decision_period!r} must be a whole number of 0.1 ms samples")
        self.action = as_action(action)
        self.action.check_controller(controller.kind)
        self.decision_period = self.samples_per_step * K.TAU_S
        self.num_stages = int(num_stages)
        self.cutting_load = cutting_load  # Toolpath-v0's cutting-load model (envs/cutting_load.py), reported per reset
        # one draw for every stage, or one per stage (an evaluation suite: stage i runs case i)
        self.draws = list(draw) if isinstance(draw, (list, tuple)) else [draw] * int(num_stages)
        if len(self.draws) != int(num_stages):
            raise ValueError(f"{len(self.draws)} draws for num_stages = {num_stages}: give one, or one per stage")
        self.controller = controller
        base = {"gamma": controller.gamma, "a": controller.a[0], "b": controller.b[0],
                "kappa": controller.kappa[0], "mu": controller.mu[0]}
        self.gain_map = self.action.gain_map(base)
        self.reward_config = reward
        self.n_preview = int(n_preview)
        if not isinstance(trace_metrics, bool):
            raise ValueError(f"trace_metrics = {trace_metrics!r} must be True or False")
        # the trace metrics (sim/trace_metrics.py) read a log of every sample
        self.trace_metrics = trace_metrics
        self.log_every = 1 if trace_metrics else int(log_every)
        if not isinstance(program_preview, bool):
            raise ValueError(f"program_preview = {program_preview!r} must be True or False")
        self.program_preview = program_preview
        self.mdp = checked_mdp(mdp)
        if self.mdp == "v1":
            self.obs_names = observation_names(self.gain_map.tuned, self.n_preview, program_preview)
        else:
            self.obs_names = observation_names_v2(self.action, self.n_preview, program_preview)
            self.obs_scales = observation_scales()
            self._extra = np.zeros((num_stages, len(extra_names(self.action))))
            self._windows = np.zeros((num_stages, 1, 2))
            self._n_windows = np.zeros(num_stages, dtype=np.int64)
        self.n_sets = self.action.n_sets
        self.set_index = np.zeros(num_stages, dtype=np.int64)  # each stage's parameter set in force
        self.switch_residual = np.zeros(num_stages)  # the command jump a switch's projection left (V)
        self.obs_dim = len(self.obs_names)
        self._tuned_gain_index = np.array([GAIN_NAMES.index(g) for g in self.gain_map.tuned], dtype=np.int64)
        self._reward_cfg = reward.row()
        self._episode_steps = np.ones(num_stages, dtype=np.int64)
        # the gain-rate limit in action units: ln(gain) moves by log_span per unit of action
        self._max_move = self.action.max_move(reward.gain_rate_limit)
        # before_step's action row (kernels/env_step AC_*); the centre stays gain_map.base
        self._action_row = self.action.packed(reward.gain_rate_limit)
        # with a gain line the action is one coordinate along it (envs.gain_line)
        self.gain_line = self.action.line(self.gain_map, reward.gain_rate_limit)
        # with parameter sets the action is the index of one (K, n tuned: the sets in action units)
        self.set_actions = (None if self.action.parameter_sets is None
                            else check_sets_in_box(self.action.parameter_sets, self.gain_map))
        self.action_size = self.gain_map.size if self.gain_line is None else self.gain_line.size
        # the shapes an action may have: (B, n), and (n,) for one stage
        self._action_shapes = ((self.num_stages, self.action_size),) + (((self.action_size,),) if self.num_stages == 1 else ())
        if self.set_actions is not None:  # Discrete(K): (B,) indices, () for one stage
            self._action_shapes += ((self.num_stages,),) + (((),) if self.num_stages == 1 else ())
        self.line_x = np.zeros(self.num_stages)  # each stage's place on the gain line (action units of x)
        self._gain_change = np.zeros(num_stages)
        self._reward = np.zeros(num_stages)
        self._terminated = np.zeros(num_stages, dtype=bool)
        self._truncated = np.zeros(num_stages, dtype=bool)
        self._all_active = np.ones(num_stages, dtype=bool)
        self._info_rows = np.zeros((num_stages, NI))  # each stage's info row of its last step (env_step NI)
        self._info_fresh = False  # whether the last step wrote the rows
        first: Dict[int, Scenario] = {}  # placeholders: one draw per distinct draw object
        for d in self.draws:
            if id(d) not in first:
                first[id(d)] = d(np.random.default_rng(0))
        self.scenarios: List[Scenario] = [first[id(d)] for d in self.draws]
        self.batch = Batch([self._spec(s, 0) for s in self.scenarios])  # auto: thread_choice
        self.draw_rngs: List[Optional[np.random.Generator]] = [None] * self.num_stages
        self.noise_rngs: List[Optional[np.random.Generator]] = [None] * self.num_stages
        self.last_action = np.zeros((self.num_stages, self.gain_map.size))
        self.obs = np.zeros((self.num_stages, self.obs_dim), dtype=np.float32)
        # the v1 observation the whole-step kernel writes: the observation itself under v1, a
        # scratch row under v2 (whose observation observe_v2 writes after the step)
        self._obs_v1 = self.obs if self.mdp == "v1" else np.zeros(
            (self.num_stages, len(observation_names(self.gain_map.tuned, self.n_preview, program_preview))),
            dtype=np.float32)
        if program_preview:
            for i in range(self.num_stages):
                self._read_program(i)
        self.logs: List[List[np.ndarray]] = [[] for _ in range(self.num_stages)]
        self.steps = np.zeros(self.num_stages, dtype=np.int64)
        self._no_preset = np.zeros(self.num_stages, dtype=np.bool_)

    def _spec(self, scenario: Scenario, noise_seed: int) -> StageSpec:
        return StageSpec(scenario.contour, scenario.feed, scenario.plant, self.controller, noise_seed)

    # ------------------------------------------------------------------ reset
    def reset_stage(self, index: int, seed: Optional[int] = None) -> Dict:
        """Draw stage ``index``'s next scenario and put it at rest on its contour.

        A seed starts the stage's random parts anew from one SeedSequence (one child for
        the scenario draw, one for the position noise); without one they continue."""
        if seed is not None or self.draw_rngs[index] is None:
            draw_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
            self.draw_rngs[index] = np.random.default_rng(draw_seq)
            self.noise_rngs[index] = np.random.default_rng(noise_seq)
        scenario = with_feasibility(self.draws[index](self.draw_rngs[index]))
        noise_seed = int(self.noise_rngs[index].integers(2 ** 63))
        self.scenarios[index] = scenario
        self.batch.set_stage(index, self._spec(scenario, noise_seed))
        if self.program_preview:
            self._read_program(index)
        self.last_action[index] = 0.0
        self.line_x[index] = 0.0
        self.set_index[index] = -1  # the controller's gains until the first action picks a set
        self.switch_residual[index] = 0.0
        if self.mdp == "v2":
            self._extra[index] = 0.0
            self._set_windows(index, engagement_windows_of(scenario))
        self.steps[index] = 0
        self._episode_steps[index] = self.episode_steps(index)
        self.logs[index] = []
        self._observe()
        return self.reset_info(index)

    def reset_info(self, index: int) -> Dict:
        s = self.scenarios[index] = with_feasibility(self.scenarios[index])
        info = {
            "scenario": s.name,
            "contour": s.contour.describe(),
            "feed": {"omega": s.feed.omega, "ramp_time": s.feed.ramp_time, "revolutions": s.feed.revolutions,
                     "duration": s.feed.duration, "stop_time": getattr(s.feed, "stop_time", 0.0)},
            "plant": plant_dict(s.plant),
            # the worst-case drive voltage the true plant needs to follow this reference (V, per
            # axis) and whether it stays within 90 % of u_max on both axes (contour_gym.sim.feasibility)
            "peak_feedforward_v": list(s.feasibility["peak_feedforward_v"]),
            "feasible": bool(s.feasibility["feasible"]),
            "controller": self.controller.kind,
            "gains": self.gains_in_force(index),
            "decision_period": self.decision_period,
            "episode_steps": self.episode_steps(index),
            "noise_seed": self.batch.specs[index].seed,  # rebuilds this run with simulate.StageSpec
        }
        if self.cutting_load is not None:  # the share of the run the tool cuts, and the load's figures
            cut = cutting_info(self.cutting_load, s.plant, s.feed.duration)
            info["engaged_share"] = cut["engaged_share"]
            info["cutting_load"] = cut
        return info

    def episode_steps(self, index: int) -> int:
        return -(-self.scenarios[index].feed.n_samples // self.samples_per_step)

    def gains_in_force(self, index: int) -> Dict[str, float]:
        C = self.batch.C[index].tolist()
        return {"gamma": C[K.C_GAMMA], "a": C[K.C_A], "b": C[K.C_B], "kappa": C[K.C_KAPPA], "mu": C[K.C_MU]}

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray,
             active: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply actions (B, n_tuned), advance the active stages one decision period.

        Returns (reward, terminated, truncated) arrays; the observation is in self.obs."""
        a = self.checked_actions(actions)
        preset = (self.steps == 0) if self.action.preset_gains else self._no_preset
        moving = self._all_active if active is None else active
        raw = a
        if self.set_actions is not None:  # the sets' gains, switched at once and bumplessly
            a = self._switch_sets(a, moving)
        if self.mdp == "v2":
            return self._finish_v2(self._step_v1(a, actions, raw, moving, preset, active), raw, moving)
        return self._step_v1(a, actions, raw, moving, preset, active)

    def _switch_sets(self, index: np.ndarray, moving: np.ndarray) -> np.ndarray:
        """The action units of each stage's chosen set (B, n); a running stage that changes its set
        has its ISMC's integral states re-initialised first (kernels/bumpless.py), so its command
        does not jump; at rest (step 0) every error is zero and the switch is plain."""
        a = self.set_actions[index]
        cols, source = self.action.columns()
        C = self.batch.C
        for b in np.flatnonzero(moving & (index != self.set_index)):
            if self.steps[b] > 0:
                row = C[b].copy()
                row[cols] = self.gain_map.base[source] * np.exp(self.gain_map.log_span * a[b, source])
                self.switch_residual[b] = bumpless_switch(C[b], row, self.batch.S[b], self.batch.P[b])
            self.set_index[b] = index[b]
        return a

    def _finish_v2(self, out: Tuple[np.ndarray, np.ndarray, np.ndarray], raw: np.ndarray,
                   moving: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """MDP v2's episode end, crash charge and observation on the v1 step's results (envs/mdp.py):
        the program's end terminates, a crash is charged CRASH_WINDOWS windows at the clip."""
        reward, terminated, truncated = out
        crashed = self.diverged
        reward[crashed] = crash_charge_v2(self.reward_config.step_cost_max)
        terminated[:] = crashed | truncated
        truncated[:] = False
        if self._extra.shape[1]:  # where the action differs from the gains: its target (or move)
            self._extra[moving] = np.clip(raw[moving], -1.0, 1.0)
        self._observe()
        return reward, terminated, truncated

    @property
    def diverged(self) -> np.ndarray:
        """Each stage: its run stopped by divergence (the 1 mm limit) or a non-finite state."""
        return self.batch.S[:, K.S_STATUS] != K.STATUS_RUNNING

    def _step_v1(self, a: np.ndarray, actions: np.ndarray, raw: np.ndarray, moving: np.ndarray,
                 preset: np.ndarray, active: Optional[np.ndarray]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        batch = self.batch
        gm = self.gain_map
        if self.gain_line is not None:
            if not np.isfinite(a).all():  # before x moves: a bad action changes nothing
                raise _not_finite(actions)
            # the rate limit and deadband act on x; the kernel (its row's deadband 0) then moves
            # every gain exactly there
            self.gain_line.move(self.line_x, a[:, 0], preset, moving, self.action.target_deadband)
            a = self.gain_line.actions(self.line_x[:, None])
        reward, terminated, truncated = self._reward, self._terminated, self._truncated
        if batch.serial:  # the whole step in one call into the kernels (the arguments of the path below)
            log = batch.log_array(self.samples_per_step, self.log_every)
            # the centre is read each step: the tuner (baselines.tune) sets gain_map.base in place
            if not step_stages(a, moving, preset, self.last_action, self._action_row, gm.base, self._gain_change,
                               self.samples_per_step, batch.G, batch.GL, batch.F, batch.P, batch.C, batch.S, batch.A,
                               batch.rng, log, self.log_every, self._reward_cfg, self.steps, self._episode_steps,
                               reward, terminated, truncated, self.decision_period, self.n_preview,
                               self._tuned_gain_index, self._obs_v1, self._info_rows):
                raise _not_finite(actions)
            if self.log_every > 0:
                self._keep_log(log, active)
            self._info_fresh = True
            return reward, terminated, truncated
        if not before_step(a, moving, preset, self.last_action, batch.C, batch.A, self._action_row, gm.base,
                           self._gain_change):
            raise _not_finite(actions)
        if active is not None and not active.all():
            status = batch.S[:, K.S_STATUS].copy()
            batch.S[~active, K.S_STATUS] = PARKED
        log = batch.advance(self.samples_per_step, self.log_every)
        if active is not None and not active.all():
            batch.S[~active, K.S_STATUS] = status[~active]
        if log is not None:
            self._keep_log(log, active)
        self.steps += 1 if active is None else active
        after_step(batch.S, batch.A, self._reward_cfg, self._gain_change, self.steps, self._episode_steps, reward,
                   terminated, truncated)
        self._observe()
        self._info_fresh = False  # step_info then reads the twins: the vector env never asks for the rows
        return reward, terminated, truncated

    def _keep_log(self, log: np.ndarray, active: Optional[np.ndarray]) -> None:
        """The written rows of a step's log onto each active stage's trajectory."""
        for i in range(self.num_stages) if active is None else np.flatnonzero(active):
            self.logs[i].append(log[i][np.isfinite(log[i, :, K.LOG_T])])

    def run_to_end(self, act: Callable[[np.ndarray], np.ndarray],
                   each_step: Optional[Callable[[np.ndarray], None]] = None) -> np.ndarray:
        """Step every stage from where it is until each run has ended (a stage that has ended
        waits, parked, for the others); ``act(obs)`` gives the (B, n) actions, ``each_step(active)``
        sees the task after each step. Returns each stage's summed cost (minus its return)."""
        done = np.zeros(self.num_stages, dtype=bool)
        cost = np.zeros(self.num_stages)
        while not done.all():
            active = ~done
            reward, terminated, truncated = self.step(act(self.obs), active=active)
            cost[active] -= reward[active]
            if each_step is not None:
                each_step(active)
            done |= terminated | truncated
        return cost

    def checked_actions(self, actions: np.ndarray) -> np.ndarray:
        """The actions as a (B, n) float64 array: real numbers shaped (B, n), or (n,) or (1, n)
        for one stage; anything else is a ValueError naming the shape or the type. With parameter
        sets: (B,) int64 set indices from (B,) or (B, 1), or () for one stage."""
        raw = np.asarray(actions)
        if self.set_actions is not None and raw.shape in self._action_shapes:
            index = raw.reshape(self.num_stages)
            if raw.dtype.kind not in "iuf" or not np.all(np.isfinite(index)) or np.any(index != np.round(index)) \
                    or np.any(index < 0) or np.any(index >= self.n_sets):
                raise ValueError(f"action = {raw!r} must be set indices, integers in [0, {self.n_sets - 1}]")
            return index.astype(np.int64)
        if raw.dtype.kind not in "iuf":
            raise ValueError(f"action of dtype {raw.dtype} must be real numbers in [-1, 1] (a complex action "
                             f"is not cut to its real part)")
        if raw.shape not in self._action_shapes:
            n, B = self.action_size, self.num_stages
            allowed = [(B, n)] + ([(n,)] if B == 1 else [])
            entries = "the gain line coordinate" if self.gain_line is not None else "one per tuned gain"
            raise ValueError(f"action of shape {raw.shape} must have shape {' or '.join(map(str, allowed))}: "
                             f"{n} entries ({entries}) for each of {B} stage{'s' if B > 1 else ''}")
        return np.array(raw, dtype=np.float64, ndmin=2)  # (n,) becomes (1, n)

    def _read_program(self, index: int) -> None:
        """The program preview into the last columns of stage index's observation, once per
        episode: the observe kernel leaves those columns alone."""
        b = self.batch
        peaks = np.zeros(N_PROGRAM_FEATURES)
        program_features(b.G[index], b.F[index], self.scenarios[index].feed.n_samples, PROGRAM_POINTS, peaks)
        self.obs[index, -N_PROGRAM_FEATURES:] = peaks

    def _set_windows(self, index: int, windows: Sequence[Tuple[float, float]]) -> None:
        """Stage ``index``'s engagement windows (s) for MDP v2's observation."""
        if len(windows) > self._windows.shape[1]:
            grown = np.zeros((self.num_stages, len(windows), 2))
            grown[:, :self._windows.shape[1]] = self._windows
            self._windows = grown
        self._n_windows[index] = len(windows)
        if len(windows):
            self._windows[index, :len(windows)] = np.asarray(windows, dtype=np.float64)

    def _observe(self) -> None:
        b = self.batch
        if self.mdp == "v2":
            observe_v2(b.G, b.F, b.S, b.A, self.obs_scales, PREVIEW_DT_V2, self.n_preview, self._windows,
                       self._n_windows, self.last_action, self._extra, self.obs)
            return
        observe(b.G, b.F, b.S, b.A, self.decision_period, self.n_preview, self.last_action,
                self._tuned_gain_index, self.obs)

    # ------------------------------------------------------------------ reporting
    # the action's settings, as the task had them before there was an ActionConfig (read only)
    @property
    def action_mode(self) -> str:
        return self.action.action_mode

    @property
    def hold_band(self) -> float:
        return self.action.hold_band

    @property
    def target_deadband(self) -> float:
        return self.action.target_deadband

    @property
    def preset_gains(self) -> bool:
        return self.action.preset_gains

    @property
    def gain_change(self) -> np.ndarray:
        """Each stage's sum of |change of ln gain| in the last decision (read only)."""
        view = self._gain_change.view()
        view.flags.writeable = False
        return view

    def window_arrays(self) -> Dict[str, np.ndarray]:
        """Every stage's figures of the last window (mm, V; the reward's inputs), as arrays."""
        A = self.batch.A
        count = np.maximum(A[:, K.A_WIN_COUNT], 1.0)
        return {
            "window_contour_error_ave": A[:, K.A_WIN_ESTAR_SUM] / count,
            "window_contour_error_max": A[:, K.A_WIN_ESTAR_MAX].copy(),
            "window_estimation_error_max": A[:, K.A_WIN_DELTA_MAX].copy(),
            "window_tracking_rms": np.sqrt(A[:, K.A_WIN_TRK_SQ] / (2.0 * count)),
            "window_effort": A[:, K.A_WIN_ABSU_SUM] / (2.0 * count),
            "window_chatter": A[:, K.A_WIN_TV_U] / (2.0 * count),  # mean |du| per axis-sample (V)
            "window_saturation_fraction": A[:, K.A_WIN_SAT] / (2.0 * count),
            "window_lag_rms": np.sqrt(A[:, K.A_WIN_TRK_SQ] / count),  # RMS of |r - p| (mm)
            "gain_change": self._gain_change.copy(),  # sum of |change of ln gain| this decision
        }

    def window_info(self, index: int) -> Dict[str, float]:
        """Stage ``index``'s figures of the last window (window_arrays), as floats.

        The same IEEE operations as window_arrays on the one row, in Python floats: the single
        env calls it every step, and ten numpy operations on whole columns cost more than the
        rest of its Python step (math.sqrt and numpy's sqrt are both correctly rounded)."""
        row = self.batch.A[index].tolist()
        count = max(row[K.A_WIN_COUNT], 1.0)
        trk = row[K.A_WIN_TRK_SQ]
        return {
            "window_contour_error_ave": row[K.A_WIN_ESTAR_SUM] / count,
            "window_contour_error_max": row[K.A_WIN_ESTAR_MAX],
            "window_estimation_error_max": row[K.A_WIN_DELTA_MAX],
            "window_tracking_rms": math.sqrt(trk / (2.0 * count)),
            "window_effort": row[K.A_WIN_ABSU_SUM] / (2.0 * count),
            "window_chatter": row[K.A_WIN_TV_U] / (2.0 * count),
            "window_saturation_fraction": row[K.A_WIN_SAT] / (2.0 * count),
            "window_lag_rms": math.sqrt(trk / count),
            "gain_change": float(self._gain_change[index]),
        }

    def step_info(self, index: int) -> Dict[str, object]:
        """Stage ``index``'s window_info of its last step, with its gains in force under "gains", from
        the row the step's kernel wrote (kernels/env_step.window_row; window_info and gains_in_force
        are its twins): one conversion of a row instead of a numpy read per figure."""
        if not self._info_fresh:  # the last step took the separate calls, which write no rows
            info: Dict[str, object] = self.window_info(index)
            info["gains"] = self.gains_in_force(index)
            return info
        # a literal dict builds in a third of dict(zip(...))'s time; the keys and their order are
        # WINDOW_INFO_KEYS and GAIN_INFO_KEYS (tests/test_envs.py checks them against the twins)
        r = self._info_rows[index].tolist()
        return {"window_contour_error_ave": r[0], "window_contour_error_max": r[1],
                "window_estimation_error_max": r[2], "window_tracking_rms": r[3], "window_effort": r[4],
                "window_chatter": r[5], "window_saturation_fraction": r[6], "window_lag_rms": r[7],
                "gain_change": r[8], "gains": {"gamma": r[9], "a": r[10], "b": r[11], "kappa": r[12], "mu": r[13]}}

    def run_metrics(self, index: int) -> Dict[str, float]:
        """The whole run's metrics (mm, V), as the core computes them (metrics.py)."""
        return metrics_from_accumulators(self.batch.A[index], self.batch.S[index])

    def episode_metrics(self, index: int) -> Dict[str, float]:
        """run_metrics, and with ``trace_metrics`` the path deviation and the command's largest
        line of the run (sim/trace_metrics.py, computed now from the stage's log of every sample)."""
        m = self.run_metrics(index)
        if self.trace_metrics:
            scenario = self.scenarios[index]
            m.update(metrics_of_trace(self.trajectory(index), metric_contour(scenario.contour), scenario.feed))
        return m

    def gain_setting(self, index: int) -> ControllerConfig:
        """The controller with the gains in force on stage ``index`` (both axes, from its kernel row),
        e.g. for the margins of its linearised loops (sim.margins.axis_margins)."""
        C = self.batch.C[index]
        pair = lambda col: (float(C[col]), float(C[col + 1]))  # noqa: E731
        return self.controller.replace(gamma=float(C[K.C_GAMMA]) if self.controller.kind == "mf-ismc"
                                       else self.controller.gamma, a=pair(K.C_A), b=pair(K.C_B),
                                       kappa=pair(K.C_KAPPA), mu=pair(K.C_MU))

    def trajectory(self, index: int) -> np.ndarray:
        """The logged rows (LOG_* columns) of stage ``index`` since its reset."""
        rows = self.logs[index]
        return np.concatenate(rows) if rows else np.zeros((0, K.NL))

