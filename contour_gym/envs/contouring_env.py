"""The single-stage Gymnasium environment."""
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..kernels import layout as K
from ..kernels.observe import OBS_BOUND
from ..sim.metrics import STOP_METRIC_KEYS
from ..sim.trace_metrics import TRACE_KEYS
from .options import task_for_env
from .render import Renderer

INFO_METRIC_KEYS = ("contour_error_max", "contour_error_ave", "contour_error_true_max", "contour_error_true_ave",
                    "estimation_error_max", "estimation_error_ave", "tracking_rms", "tracking_rms_true", "effort",
                    "chatter", "saturation_fraction", "u_peak")


def info_metric_keys(task: Any) -> Tuple[str, ...]:
    """The keys of info["metrics"]: INFO_METRIC_KEYS, and the trace metrics with ``trace_metrics``."""
    return INFO_METRIC_KEYS + (TRACE_KEYS if task.trace_metrics else ())


def action_space(task: Any) -> spaces.Space:
    """One stage's action space: Discrete(K) with parameter sets, else Box(-1, 1, (n,))."""
    if task.n_sets:
        return spaces.Discrete(task.n_sets)
    return spaces.Box(-1.0, 1.0, (task.action_size,), dtype=np.float32)


class ContouringEnv(gym.Env):
    """
    ## Description

    A two-axis servo stage (Ghaffari and Ulsoy's identified axis models with stick-slip
    friction, simulated at 10 kHz) contours a reference curve under the modified-feedback
    integral sliding mode controller (MF-ISMC) with the Newton contour error estimate. Every
    decision period (default 10 ms, 100 samples) the agent sets the controller's gains:
    the cross-coupling gain gamma and the ISMC gains a, b, kappa, mu. The goal is a small
    contour error (the distance from the measured position to the curve) without giving
    up axis tracking or chattering the drive. Units: mm, s, V.

    ## Action Space

    `Box(-1, 1, (n,), float32)`, one entry per tuned gain (`tuned_gains`, default all five
    for MF-ISMC), log-scaled around the zero action's gains (the paper's by default, or
    those of `controller=` given as a dict): gain = centre * span ** action, with span =
    `gain_span` (default 8). The zero action is exactly the centre's gains. The gains
    follow the action at the reward's rate limit (see Rewards). Why 8: on the bench, the
    fixed-gain tuner's optimum under this reward lies outside v0's x[1/4, 4] box (gamma
    and a) and inside x[1/8, 8], but for kappa, which sits at the lower end (0.52), where
    the objective is flat: kappa 16 times lower gains 0.5 % (`benchmarks/studies/tuned_box_edges.py`),
    so an agent centred on the paper's gains can reach it.

    | entry | gain | paper value | range (span 8) |
    |-------|------|-------------|----------------|
    | gamma | cross-coupling gain | 20 | [2.5, 160] |
    | a | error pole (1/s) | 20 | [2.5, 160] |
    | b | integral pole (1/s) | 20 | [2.5, 160] |
    | kappa | switching gain | 4 | [0.5, 32] |
    | mu | boundary layer (mm/s) | 0.125 | [0.015625, 1] |

    Out-of-range actions are clipped; a non-finite action raises ValueError.

    `action_mode` says what an action means. "target" (the default): where the gains head,
    as above. "increment": a move of the gains from where they are, so the zero action holds
    them. An entry within `hold_band` (default 0.5) of zero holds its gain exactly; beyond
    it the move grows linearly to the full rate limit (`gain_rate_limit` in ln(gain), see
    Rewards) at +-1, and the gains stay in the box above. Why: in target mode a policy holds
    its gains only if its output repeats exactly from one decision to the next, and a network
    whose inputs carry encoder noise dithers them (the shipped v1 agents: 0.013-0.024 ln per
    gain per decision, most of their cost); a band makes holding a region of the action space,
    not a point, as a drive's bumpless gain scheduling holds until asked to move. In target
    mode, `target_deadband` (action units, default 0) does the same: a target within it of
    where the gains are leaves them where they are.

    `preset_gains` (default False; target mode only): the first action of an episode sets
    the gains at once, at no rate cost, and the rate limit holds from the second decision
    on. Why: the rate limit protects a moving axis from a gain schedule that jumps; before
    the program starts the stage is at rest on its start point with every error zero, and a
    drive is configured then with whatever gains the job needs. Without it, a residual
    schedule that wants a case's best fixed gains must glide there at the rate limit, which
    costs 8 to 26 times what those gains win over a 2 s validation run
    (`benchmarks/studies/move_economics.py`), so a reward-maximising agent keeps the tuned gains.

    `gain_line` (default None; needs `preset_gains`): two gain settings `[soft, stiff]`, each
    a dict of the tuned gains inside the box above, and the action becomes `Box(-1, 1, (1,))`:
    -1 is the first setting, +1 the second, and between them every gain is the log-space
    blend (`envs.gain_line`). The rate limit and `target_deadband` act on that coordinate, so
    the gains stay on the line in transit, the gain with the longest way moving at most
    `gain_rate_limit` in ln(gain) per decision. Why: the stable region couples the gains (the
    modified feedback puts gamma in front of a and b: at gamma 19, raising a alone from 28.5
    to 91 1/s puts the validation hypocycloid's command at the rail 38 % of the time), so an
    agent exploring five gains independently keeps falling off the ridge; between two
    settings that both finish every case, it learns one thing, how stiff and when, as a
    drive schedules between two tuned operating points. `task.gain_map` still maps the five
    gains; `task.gain_line` maps the coordinate (`gains(x)`, `action(gains)`).

    `gain_line_levels` (default 0, a continuous line; needs `gain_line`): K in [2, 101] turns
    the line into K gain settings evenly spaced along it, as a drive's parameter sets: the
    target snaps to the nearest (a tie goes to the stiffer), and the gains still glide there
    at the rate limit. K = 2 is the choice "soft or stiff". Why: a Gaussian policy unsure
    between the ends hedges in the interior, and on a cusped program the interior can
    saturate more than either end (9 of 49 cusped training draws at the midpoint,
    `benchmarks/studies/line_levels.py`).

    ## Observation Space

    `Box(-10, 10, (17 + 2 preview + n (+ 3),), float32)` (26 with the defaults), every entry
    clipped to +-10:

    | index | observation | scale |
    |-------|-------------|-------|
    | 0 | CEE magnitude, signed by the side of the reference normal | 10 um |
    | 1 | rate of the CEE along that normal | 1 mm/s |
    | 2, 3 | axis tracking errors r - p | 0.1 mm |
    | 4, 5 | sliding variables sigma | 1 mm/s |
    | 6, 7 | mean and max of the exact contour error over the last window | 10 um |
    | 8, 9 | feedrate and bounded curvature kappa R0 / (1 + abs(kappa) R0), R0 = 10 mm, at the reference point | 100 mm/s, - |
    | 10 .. | feedrate and curvature at each preview point, one decision period apart | as above |
    | next 5 | gains in force: log(g / centre) / log(span) for gamma, a, b, kappa, mu, relative to the controller's gains (the zero action's; the paper's by default), 0 if not tuned | - |
    | next 2 | drive commands | 10 V |
    | last n | where the tuned gains are, in action units (the clipped last action once the rate limit has reached it) | - |
    | last 3, with `program_preview` | the run's peak feedrate, peak bounded curvature and peak normal acceleration v^2 kappa | 100 mm/s, -, 1000 mm/s^2 |

    `program_preview` (default False) adds what a CNC's look-ahead knows of the program before
    it starts: the peaks of its reference over the whole run (`kernels.program_features`,
    read at 2000 evenly spaced times; fixed within an episode). Why: at rest the local
    reference features see only the start ramp, so the first observation tells a fast run
    from a slow one, or a cusped path from a smooth one, barely at all; a `preset_gains`
    policy that must choose its gains there is blind without it. It describes the program,
    never the plant.

    ### MDP v2 (`mdp="v2"`: Contouring-v2, Circle-v2, Astroid-v2, PaperSuite-v2, Randomized-v4, Toolpath-v1, RandomizedPrograms-v2, RandomizedLoads-v2)

    `Box(-10, 10, (14 + 3 preview + n + 2 + m (+ 3),))` (48 with the defaults), every scale
    measured (`benchmarks/calibration/observation_scales.py` writes
    `contour_gym/shipped/observation_scales.json`; each the 99.9 % quantile of the entry on
    Randomized draws with the zero action and random actions, over 5, rounded up to 1-2-5), so
    no entry clips on 1 % of training steps (tests/test_mdp_v2.py measures it):

    | index | observation | scale |
    |-------|-------------|-------|
    | 0 | CEE magnitude, signed by the side of the reference normal | 5 um |
    | 1 | rate of the CEE along that normal | 0.2 mm/s |
    | 2, 3 | axis tracking errors r - p | 50 um |
    | 4, 5 | sliding variables sigma | 10 mm/s |
    | 6, 7 | mean and max of the exact contour error over the last window | 2 um |
    | 8, 9 | feedrate and bounded curvature at the reference point | 50 mm/s, - |
    | 10 | engaged: 1 while the tool cuts (a program's cutting pieces through its feed plan, `envs.engagement_obs`), else 0 | - |
    | 11 | time to go: the run's remaining time | 1 s |
    | 12 .. | per preview point, 25 ms apart (8 by default: 200 ms ahead): feedrate, curvature, engaged | as above |
    | next n | the tuned gains in force, log(g / centre) / log(span), centre the controller's gains | - |
    | next 2 | drive commands | 2 V |
    | next m | only where the action differs from the gains in force: target mode's target (n), increment mode's move (n), a gain line's target coordinate (1); none with parameter sets | - |
    | last 3, with `program_preview` | as above | |

    Episode end: a finished program is `terminated` (a `max_episode_steps` truncates); a crash is
    terminated and charged 5 windows at the clip, once (`envs.mdp.crash_charge_v2` says why
    crashing still does not pay). Reward: v1's terms without the flat price per gain move
    (`gain_rate_weight` 0): a move is priced by what it does, through the chatter, saturation,
    lag and contour-error terms; `step_cost_max` 10. `action_mode="sets"` with
    `parameter_sets` (K in [2, 8] dicts of the tuned gains, inside the box; default the paper's
    gains and the fixed-gain tuner's, `contour_gym/shipped/tuned_gains.json`: the zero action's
    setting and the best fixed one, so the agent can only gain by switching between them) makes
    the action `Discrete(K)`, the set in force; a switch is instant at the decision boundary and
    bumpless: the ISMC's integral state q and disturbance estimate d_hat are re-initialised so
    the command's gain-dependent part is unchanged (`kernels/bumpless.py`), as a drive switches
    parameter sets. The continuous rate-limited modes stay (target, increment, gain line).

    ## Rewards

    Per step, minus the cost of the window just run (the start ramp included), every term
    in units of 10 um of mean contour error (`envs.reward`, where each default's reasoning
    is written out):

    | term | default price |
    |------|---------------|
    | mean eps* | 1 per 10 um |
    | RMS axis tracking error | 0.1 per 0.1 mm |
    | chatter, mean abs(du) per axis-sample | 0.2 per V |
    | share of axis-samples at the rail abs(u) = u_max | 2 per unit share |
    | lag: RMS abs(r - p) beyond 0.1 mm | 1 per 20 um |
    | gain change, sum of abs(change of ln gain) | 0.5 per 0.1 |

    clipped at `step_cost_max` (20) per step. Each gain moves at most `gain_rate_limit`
    (0.1, about 10 %) in ln(gain) per decision toward the action: the action is where the
    gains head, the observation's last-action entries are where they are. A stage that
    diverges is charged `step_cost_max` for every step its episode had left, this one
    included, plus one, so crashing never returns more than finishing. Weights, scales and
    limits: `reward=` (a `RewardConfig` or a dict of its fields), or `tracking_weight`,
    `chatter_weight`. eps* is the exact contour error of the measured position, never the
    CEE's, so fooling the estimator earns nothing. Each step's info carries the window's
    figures (`window_*`, `gain_change`); `RewardConfig.terms(info)` splits the cost.

    ## Starting State

    At rest on the contour's start point with the paper's gains; the reference parameter's
    rate ramps from zero over 0.25 s. `reset(seed=...)` seeds every random part (scenario
    draw, position noise) through one `numpy.random.SeedSequence`. The reset info carries
    the contour, the feed, the plant's physical parameters, the gains and the episode length,
    and the scenario's feasibility (`contour_gym.sim.feasibility`): `peak_feedforward_v`, the
    worst-case drive voltage per axis (V) the true plant needs to follow the reference
    exactly (ramp included; Randomized-v1 screens on a 1 kHz grid, within 0.1 % of the
    10 kHz peak), and `feasible`, True when that stays within 90 % of `u_max` on both axes.

    The plant defaults to the calibrated bench preset (`config.bench_plant()`: the lab
    plant's mismatch, delay, filtered velocity and encoder noise plus the bench effects of
    `config.BENCH_EFFECTS`, such as the drive's current loop, the table's structural mode,
    the CEE's board delay and friction and force ripple, at their calibrated values
    `config.BENCH_CALIBRATION`). Scenarios per id: Contouring-v1 and Circle-v1 run a circle (radius 10
    mm), Astroid-v1 the astroid (A = 40 mm), each on the given plant; PaperSuite-v1 draws
    one of the paper's 13 cases (R_pi, R_2pi, the astroid) per reset on the given plant;
    Randomized-v1 draws per reset a contour (the paper's circles and feedrates, astroids,
    hypocycloids with 3 or 6 cusps, 20-40 mm, 0.5-1 pi rad/s) and a plant around the
    bench preset (k, tau x[0.8, 1.2] per axis, friction levels x[0.7, 1.3], each bench
    effect within its plausible range and [0.5, 1.5] x the bench value; see
    `envs.suites`), redrawing any scenario that is not feasible, so its reset info always
    has `feasible` True. Given `plant=` (a preset name or a `PlantConfig`), Randomized-v1 puts
    every draw on that one plant instead (the contours and feeds are drawn and screened the
    same way): the machine at hand, as the fixed-gain tuner sees it by default
    (`tune-gains --plant bench`). Randomized-v2 is Randomized-v1 with a
    fifth of its draws (`toolpath_share`, 0.2) a pass of the shipped training G-code programs
    on its planned feed (see Toolpath-v0), on a plant drawn the same way; the held-out
    programs never train. Randomized-v3 is Randomized-v2 with a load within the run in 0.3
    of its draws (`load_share`; a third each a load step, intermittent loads, a friction
    change, ranges in `envs.suites`; the scenario's name says which). Toolpath-v0 runs a G-code program
    (`gcode=`, a path or the program's text; `pass_index=` picks its cutting pass) on the
    given plant, or, without one, draws per reset a pass of the shipped training programs
    (`envs.toolpaths`: a pocket outline, a rounded rectangle, a star, lettering, a hexagon
    in inches); the reference follows the pass's corner-blended path (`blend_tolerance`,
    10 um) on its jerk-limited feed profile (`contours.feed`: the programmed F times
    `feedrate_override`, slowed for curvature and corners, from rest to rest), and the
    contour error is measured against the programmed (sharp) path. Its episodes have no
    start ramp: the metrics count from the first sample.

    ## Episode End

    Truncation at the end of the contour run (`revolutions` passes after the ramp; 213 steps
    for the default circle). Termination when the stage diverges (contour error above the
    controller's `error_limit`, 1 mm, or a non-finite state), with `info["diverged"] = True`.
    The last step's `info["metrics"]` holds the run's metrics (mm, V; the ramp excluded):
    `contour_error_max`, `contour_error_ave` (measured position), `contour_error_true_max`,
    `contour_error_true_ave` (true table position), `estimation_error_max`,
    `estimation_error_ave`, `tracking_rms`, `tracking_rms_true`, `effort`, `chatter` (V per
    sample), `saturation_fraction`, `u_peak`, as in `contour_gym.sim.metrics`; a run that ends
    with a stop (`stop_time`) adds `stop_overshoot` (mm), `settle_time` (s) and `settled`. With
    `trace_metrics=True` it also holds what a machinist reads off the whole run
    (`contour_gym.sim.trace_metrics`): `path_deviation_max` and `path_deviation_mean` (mm), the
    two-sided distance between the traced (true table) and the programmed path, so a corner or
    a cusp cut short counts, which eps* (one-sided) does not see; and `oscillation_v`,
    `oscillation_hz` (V peak, Hz, `oscillation_axis` 0 = x), the largest command line between
    50 Hz and 2 kHz over the constant-feed part. Off by default: they need a log of every sample
    and about 0.1-0.5 s of computation at each episode's end, several times an episode's own
    simulation. The stability margins of a gain setting are not a property of a run:
    `contour_gym.sim.margins.axis_margins(controller, plant)` gives them for any setting (the
    gains in force are `info["gains"]`; `env.unwrapped.task.gain_setting(0)` is the setting).

    ## Arguments

    | argument | default | meaning |
    |----------|---------|---------|
    | contour | "circle" | a name (circle, astroid, lemniscate, hypocycloid, spline) or a `contours.make` object |
    | contour_kwargs | None | parameters of a named contour (mm), e.g. {"a": 40.0} |
    | radius, feedrate | 10 mm, 10 pi mm/s | a circle's radius; the contour's top speed (mm/s) |
    | omega | pi | parameter rate (rad/s), instead of feedrate |
    | revolutions | 1 | passes after the ramp |
    | plant | "bench" | "ideal", "lab", "bench" (the calibrated bench preset) or a `PlantConfig`; Randomized: None draws a plant per reset; loads within a run are its fields `disturbance_level`/`_time` (a step), `load_windows` (on/off), `friction_change_factor`/`_time` (reasons, ranges: `sim.loads.LOAD_EFFECTS`) |
    | controller | "mf-ismc" | "mf-ismc", "ismc" or "vg-ccc" (or a `ControllerConfig`) |
    | cee | per controller | "newton", "tangent", "koren", "osculating" |
    | decision_period | 0.01 | seconds between actions (whole samples of 0.1 ms) |
    | tuned_gains | all for mf-ismc | subset of gamma, a, b, kappa, mu (gamma only with mf-ismc) |
    | gain_span | 8 | factor between the centre's gain and an end of the action range |
    | action_mode | "target" | "target" (the gains head for the action), "increment" (the action moves them) or "sets" (Discrete(K): the parameter set in force) |
    | hold_band | 0.5 | increment mode: entries within this of 0 hold their gain, in [0, 0.95] |
    | target_deadband | 0 | target mode: a target within this (action units) of the gains holds them, in [0, 1] |
    | preset_gains | False | target mode: the episode's first action sets the gains at once (the drive configured at rest) |
    | gain_line | None | two gain settings (dicts of the tuned gains); the action is one coordinate between them (needs preset_gains) |
    | gain_line_levels | 0 | with gain_line: 0 a continuous line, K in [2, 101] that many settings along it |
    | program_preview | False | 3 more observation entries: the run's peak feedrate, curvature and normal acceleration |
    | reward, tracking_weight, chatter_weight | see Rewards | |
    | preview | 2 | reference preview points in the observation |
    | gcode, pass_index | None, 0 | Toolpath-v0: a G-code program (path or text) and its pass |
    | toolpath_share | 0 (v2, v3: 0.2) | Randomized: the share of draws that are shipped training programs |
    | load_share | 0 (v3: 0.3) | Randomized: the share of draws with a load within the run (`sim.loads`) |
    | stop_time | 0 | s: end each run of a named contour with a stop (the feed decelerating to rest over it, then 0.25 s at rest); 0 ends at full feed |
    | trace_metrics | False | add path deviation and the command's largest line to the last info["metrics"] |
    | blend_tolerance, feedrate_override | 0.01 mm, 1 | Toolpath-v0: corner blending; scale of the programmed F |
    | cutting_load | None | Toolpath-v0: a load while the tool cuts, a material ("aluminium", "brass", "mild steel", "stainless steel", "wood/mdf", "plastic") or a dict of the force model's parameters (`sim.cutting`; `"spindle": "fixed"` makes the force follow the feed velocity, F ~ v^(1 - m_c), at the pass's programmed feed); the reset's info reports `engaged_share` and `cutting_load` |
    | mdp | "v1" | "v1" or "v2" (see MDP v2); the ids name theirs |
    | parameter_sets | None | action_mode "sets": K in [2, 8] gain settings; None: the paper's and the tuned gains |
    | render_mode | None | "rgb_array" or "human" |

    The nine action arguments, `tuned_gains` to `gain_line_levels` and `parameter_sets`, make one
    `contour_gym.envs.action.ActionConfig`: the env builds it from them, checks them there (a
    bad value is a ValueError naming the argument, its value and the allowed range), and
    `env.unwrapped.task.action` holds it. Its units: gain settings in the gains' own (gamma -,
    a and b 1/s, kappa -, mu mm/s), `gain_span` a factor (-), `hold_band` and
    `target_deadband` in action units (one unit moves ln(gain) by ln(gain_span)).
    `ActionConfig.from_env_kwargs(kwargs)` and `.env_kwargs()` convert between the two.

    ## Vectorized environment

    `gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")` returns
    `ContouringVectorEnv`: all N stages step in one call of the jitted batched loop, with
    Gymnasium's next-step autoreset. `agents.sb3_vec_env.SB3VecEnv` adapts it to
    stable-baselines3.

    ## Version History

    * Disturbances-v1: new, Disturbances-v0's draw plus feed-override changes at random times as
      a fourth change kind (envs/families.DisturbanceOverrideFamily, docs/protocol.md): the feed is
      a planned profile, from rest an S-curve to F and each change an S-curve to F x the knob's
      setting; suites disturbances-v1-val/-test (seeds 2440, 2441). Disturbances-v0 is unchanged
      (its draws and frozen suites bit for bit).
    * MDP v2 (envs/mdp.py): Contouring-v2, Circle-v2, Astroid-v2, PaperSuite-v2, Toolpath-v1 and
      Randomized-v4 are v1's tasks (the same draws) with `mdp="v2"`: the program's end is
      terminated, a crash costs 5 windows at the clip (10), no flat price per gain move, the
      observation above, `action_mode="sets"`. Randomized-v2's draws are renamed
      RandomizedPrograms (v1 = MDP v1, v2 = MDP v2) and Randomized-v3's RandomizedLoads (v1, v2):
      tasks with other draws get other names, so a deprecation warning never points at another
      task (Randomized-v1 points at Randomized-v4, its draws on MDP v2). The ids Randomized-v2 and
      -v3 still work, as the old names of RandomizedPrograms-v1 and RandomizedLoads-v1, without
      Gymnasium's warning (which would name Randomized-v4). Every v1 id is unchanged.

    * Randomized-v3: new, v2's draws with loads (`load_share` 0.3); v1's and v2's draws are
      unchanged. v1 (revised in place, behaviour unchanged by default): `stop_time` added, and
      the plant's load fields (`PlantConfig.load_windows`, `friction_change_factor`, `_time`).
    * v1, Randomized-v2 and Toolpath-v0 (revised in place, behaviour unchanged by default):
      `gain_line` added; without it the action is as before. Then `gain_line_levels`
      (default 0, the continuous line as it was). Then `trace_metrics` (default False: the
      info as it was).
    * Toolpath-v0: new, on v1's task (reward, action, observation). Randomized-v2: v1's
      draws plus the training programs (`toolpath_share` 0.2; v1's draws are unchanged).
    * v1 (revised in place, behaviour unchanged by default): `action_mode`, `hold_band`,
      `target_deadband` and `preset_gains` added; the defaults give v1's original action.
      `program_preview` added; off, the observation is v1's. Randomized-v1 and -v2 accept
      `plant=` (every draw on that plant); without it they draw plants as before.
    * v1: the reward prices chatter, saturation and lag beyond a tolerance; the gains are
      rate-limited in log-gain space and their change costs; a crash is charged every step it
      had left (v0 charged 100 once, so crashing could pay). The action box widens from
      x[1/4, 4] to x[1/8, 8]. The dynamics are those of the calibrated bench (v0's were
      revised in place to it). `divergence_penalty` is gone (see `step_cost_max`).
    * v0: initial version, revised in place before any results were released on it: the
      default plant became the calibrated bench preset (it was lab), `info["metrics"]` gained
      the true-position and smoothness metrics, reset info the peak feedforward.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, render_mode: Optional[str] = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is not one of None, 'rgb_array', 'human'")
        self.render_mode = render_mode
        self._kwargs = dict(kwargs)
        self.task = task_for_env(1, render_mode is not None, kwargs)
        self.action_space = action_space(self.task)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.task.obs_dim,), dtype=np.float32)
        self._renderer = Renderer(self.task) if render_mode else None
        self._needs_reset = True

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and self.task.draw_rngs[0] is None:
            seed = int(self.np_random.integers(2 ** 63))
        info = self.task.reset_stage(0, seed)
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return self.task.obs[0].copy(), info

    def step(self, action: np.ndarray) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step(): the episode has ended or not begun")
        task = self.task
        reward, terminated, truncated = task.step(action)
        term = bool(terminated[0])
        trunc = bool(truncated[0])
        info = task.step_info(0)
        info["diverged"] = bool(task.diverged[0])
        if term or trunc:
            self._needs_reset = True
            metrics = task.episode_metrics(0)
            info["metrics"] = {k: metrics[k] for k in info_metric_keys(task)}
            info["metrics"]["diverged"] = metrics["diverged"]
            info["metrics"].update({k: metrics[k] for k in STOP_METRIC_KEYS if k in metrics})  # a stopping run's
            info["status"] = int(task.batch.S[0, K.S_STATUS])
        if self.render_mode == "human":
            self.render()
        return task.obs[0].copy(), float(reward[0]), term, trunc, info

    def render(self) -> Optional[np.ndarray]:
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode: make the env with render_mode='rgb_array'")
            return None
        frame = self._renderer.frame(0)
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
