"""Keyword arguments of the environments, validated, turned into a ContouringTask."""
import dataclasses
import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

from .. import contours
from ..sim.config import CEES, CONTROLLERS, ControllerConfig, FeedConfig, PlantConfig, plant_preset
from ..validation import check_choice, check_range
from .action import ActionConfig
from .cutting_load import check_cutting_load, loaded_case, loaded_cases
from .action import default_tuned as action_default_tuned
from .gains import DEFAULT_HOLD_BAND, DEFAULT_SPAN
from .suites import (CaseDraw, FixedDraw, PaperSuiteDraw, RandomizedDraw, heldout_cases, paper_cases,
                     robustness_cases, validation_cases)
from .families import FAMILIES, family_draw
from .family_suites import FAMILY_SUITES
from .mdp import checked_mdp, reward_fields
from .task import PREVIEW_V2, ContouringTask, RewardConfig
from .toolpaths import MAX_RUN_S, check_toolpath_args, heldout_toolpath_cases, program_cases, training_toolpath_cases

SUITES = ("fixed", "paper", "randomized", "validation", "test", "heldout", "paper-cases", "toolpath", "toolpath-test",
          "robustness", "validation-2") + tuple(FAMILIES) + tuple(FAMILY_SUITES)
#: the evaluation suites' cases ("heldout" is another name for "test"; "toolpath-test" holds the
#: held-out G-code programs; "robustness" the test cases unloaded and under loads, each case's
#: fourth entry the plant changes of its load)
EVALUATION_CASES = {"validation": validation_cases, "test": heldout_cases, "heldout": heldout_cases,
                    "toolpath-test": heldout_toolpath_cases, "robustness": robustness_cases,
                    # the old test suite is a second validation suite (docs/protocol.md); the families' suites
                    "validation-2": heldout_cases, **FAMILY_SUITES}
#: the suites whose feeds are constant-rate (FeedConfig), where ``stop_time`` may end each run with a stop
STOP_SUITES = ("fixed", "paper", "validation", "test", "heldout", "paper-cases", "robustness")
#: Toolpath-v0's arguments, which no other suite takes
TOOLPATH_KWARGS = ("gcode", "pass_index", "blend_tolerance", "feedrate_override", "cutting_load")
DEFAULT_SIZES = {"circle": {"radius": 10.0}, "astroid": {"a": 40.0}, "lemniscate": {"a": 30.0},
                 "hypocycloid": {"r": 8.0, "n": 5}}


def make_contour(contour: Union[str, contours.Contour], contour_kwargs: Optional[Mapping],
                 radius: Optional[float]) -> contours.Contour:
    if isinstance(contour, contours.Contour):
        if contour_kwargs or radius is not None:
            raise ValueError("contour_kwargs and radius apply only when contour is a name, not a contour object")
        return contour
    if not isinstance(contour, str):
        raise ValueError(f"contour = {contour!r} must be a name ({', '.join(contours.KNOWN_CONTOURS)}) "
                         "or a contour from contour_gym.contours.make")
    if contour_kwargs is not None and not isinstance(contour_kwargs, Mapping):
        raise ValueError(f"contour_kwargs = {contour_kwargs!r} must be a dict of the contour's parameters (mm), "
                         f"e.g. {{'a': 40.0}}")
    params = dict(DEFAULT_SIZES.get(contour, {}))
    params.update(contour_kwargs or {})
    if radius is not None:
        if contour != "circle":
            raise ValueError(f"radius = {radius!r} applies to a circle only, not to contour = {contour!r}")
        params["radius"] = radius
    return contours.make(contour, **params)


def make_feed(contour: contours.Contour, feedrate: Optional[float], omega: Optional[float],
              revolutions: float, stop_time: float = 0.0) -> FeedConfig:
    """The feed: feedrate (mm/s) is the contour's top speed (a circle's constant speed, (33));
    ``stop_time`` > 0 (s) ends the run with a stop (FeedConfig)."""
    if feedrate is not None and omega is not None:
        raise ValueError(f"feedrate = {feedrate!r} and omega = {omega!r}: give one of them")
    if feedrate is not None:
        feedrate = check_range("feedrate", feedrate, 0.0, 1e4, low_open=True)
        omega = feedrate / contour.max_speed_per_rad()
    if omega is None:
        omega = math.pi
    if not contour.closed:
        revolutions = min(revolutions, 1.0)
    feed = FeedConfig(omega=omega, revolutions=revolutions, stop_time=stop_time)
    if feed.duration > MAX_RUN_S:
        given = f"feedrate = {feedrate!r}" if feedrate is not None else f"omega = {omega!r}"
        raise ValueError(f"{given} makes a run of {feed.duration:.3g} s ({revolutions:g} passes); the allowed run is "
                         f"at most {MAX_RUN_S:g} s: raise the feed or lower revolutions")
    return feed


def make_controller(controller: Union[str, ControllerConfig, Mapping], cee: Optional[str]) -> ControllerConfig:
    """A name, a ControllerConfig, or a dict of ControllerConfig fields (JSON-friendly: the gains an
    agent's zero action stands for, e.g. tuned gains for a residual schedule)."""
    if isinstance(controller, Mapping):
        try:
            controller = ControllerConfig(**dict(controller))
        except TypeError as exc:
            raise ValueError(f"controller = {dict(controller)!r}: {exc}") from None
    if isinstance(controller, ControllerConfig):
        return controller.replace(cee=cee) if cee else controller
    check_choice("controller", controller, CONTROLLERS)
    if cee is not None:
        check_choice("cee", cee, [c for c in CEES if c != "none"])
    return ControllerConfig(kind=controller, cee=cee or "")


def make_reward(reward: Union[None, RewardConfig, Mapping], weights: Dict[str, Any]) -> RewardConfig:
    if isinstance(reward, RewardConfig):
        base = reward.__dict__.copy()
    elif reward is None:
        base = {}
    elif isinstance(reward, Mapping):
        base = dict(reward)
    else:
        raise ValueError(f"reward = {reward!r} must be None, a RewardConfig or a dict of its fields "
                         f"({', '.join(RewardConfig.field_names())})")
    base.update({k: v for k, v in weights.items() if v is not None})
    unknown = sorted(set(base) - set(RewardConfig.field_names()))
    if unknown:
        raise ValueError(f"reward field {unknown[0]!r} is not one of {', '.join(RewardConfig.field_names())}")
    return RewardConfig(**base)


#: env kwargs that choose the scenario, what the episodes run: the suite, a fixed contour and
#: its feed, the plant, a G-code program (gcode, pass_index) and how it is blended and fed
#: (blend_tolerance, feedrate_override), the randomized suite's share of programs
#: (toolpath_share). The rest, TASK_KWARGS (controller, gains, action, reward, decision period,
#: observation), define the task, which an evaluation keeps when it swaps the scenario for a
#: suite (validation_env_kwargs): a policy's actions and observations mean what they meant.
SCENARIO_KWARGS = ("suite", "contour", "contour_kwargs", "radius", "feedrate", "omega", "revolutions", "plant",
                   "gcode", "pass_index", "blend_tolerance", "feedrate_override", "toolpath_share", "load_share",
                   "stop_time", "cutting_load")


def default_tuned(controller: ControllerConfig) -> Sequence[str]:
    return action_default_tuned(controller.kind)


def build_task(
    num_stages: int = 1,
    suite: str = "fixed",
    contour: Union[str, contours.Contour, None] = None,
    contour_kwargs: Optional[Mapping] = None,
    radius: Optional[float] = None,
    feedrate: Optional[float] = None,
    omega: Optional[float] = None,
    revolutions: float = 1.0,
    plant: Union[str, PlantConfig, None] = None,
    controller: Union[str, ControllerConfig] = "mf-ismc",
    cee: Optional[str] = None,
    decision_period: float = 0.01,
    tuned_gains: Optional[Sequence[str]] = None,
    gain_span: float = DEFAULT_SPAN,
    action_mode: str = "target",
    hold_band: float = DEFAULT_HOLD_BAND,
    target_deadband: float = 0.0,
    preset_gains: bool = False,
    program_preview: bool = False,
    gain_line: Optional[Sequence[Mapping]] = None,
    gain_line_levels: int = 0,
    reward: Union[None, RewardConfig, Mapping] = None,
    tracking_weight: Optional[float] = None,
    chatter_weight: Optional[float] = None,
    preview: Optional[int] = None,
    gcode: Optional[str] = None,
    pass_index: int = 0,
    blend_tolerance: float = 0.01,
    feedrate_override: float = 1.0,
    toolpath_share: float = 0.0,
    load_share: float = 0.0,
    stop_time: float = 0.0,
    cutting_load: Union[None, str, Mapping] = None,
    trace_metrics: bool = False,
    parameter_sets: Optional[Sequence[Mapping]] = None,
    mdp: str = "v1",
    log_every: int = 0,
) -> ContouringTask:
    """The task of the env arguments (ContouringEnv's card). ``plant`` None is the calibrated
    bench preset (config.bench_plant); the randomized suite then draws its own plants around
    it, and with a plant puts every draw on that plant."""
    check_choice("suite", suite, SUITES)
    revolutions = check_range("revolutions", revolutions, 0.0, 1e3, low_open=True)
    check_toolpath_args(blend_tolerance, feedrate_override)
    if suite != "fixed":  # every other suite chooses its own contours and feeds: say so, never ignore
        given = {"contour": contour, "contour_kwargs": contour_kwargs, "radius": radius, "feedrate": feedrate,
                 "omega": omega}
        for name, value in given.items():
            if value is not None:
                raise ValueError(f"{name} = {value!r} applies to a fixed contour (Contouring-v1, Circle-v1, "
                                 f"Astroid-v1) only; suite = {suite!r} chooses its own contours and feeds")
    if suite != "toolpath" and (gcode is not None or pass_index != 0):
        raise ValueError(f"gcode and pass_index apply to Toolpath-v0 (suite 'toolpath') only, not suite = {suite!r}")
    if suite != "toolpath" and cutting_load is not None:
        raise ValueError(f"cutting_load = {cutting_load!r} applies to Toolpath-v0 (suite 'toolpath') only, not "
                         f"suite = {suite!r}: the load follows a program's cutting moves")
    if suite != "randomized" and toolpath_share != 0.0:
        raise ValueError(f"toolpath_share = {toolpath_share!r} applies to the randomized suite only, not suite = {suite!r}")
    if suite != "randomized" and load_share != 0.0:
        raise ValueError(f"load_share = {load_share!r} applies to the randomized suite only, not suite = {suite!r}")
    stop_time = check_range("stop_time", stop_time, 0.0, 100.0)
    if suite not in STOP_SUITES and stop_time != 0.0:
        raise ValueError(f"stop_time = {stop_time!r} applies to the constant-feed suites ({', '.join(STOP_SUITES)}) "
                         f"only, not suite = {suite!r} (a toolpath's planned feed ends at rest already)")

    def stopping(feed: FeedConfig) -> FeedConfig:
        return dataclasses.replace(feed, stop_time=stop_time) if stop_time > 0.0 else feed
    ctrl = make_controller(controller, cee)
    cut_model = None
    if suite == "toolpath":
        plant_cfg = plant_preset("bench" if plant is None else plant)
        cut_model = check_cutting_load(cutting_load, plant_cfg)
        if gcode is not None:  # one pass of the user's program
            if not isinstance(gcode, str) or not gcode:
                raise ValueError(f"gcode = {gcode!r} must be a G-code program's path or its text (a str naming a "
                                 "file is that file; see contour_gym.contours.gcode)")
            try:
                name, curve, feed = program_cases(gcode, "program", blend_tolerance, feedrate_override,
                                                  pass_index)[0]
            except ValueError as exc:  # a file's errors name the file; the text's, the argument
                raise ValueError(str(exc) if str(exc).startswith("G-code file") else f"gcode (text): {exc}") from None
            case_plant = plant_cfg
            if cut_model is not None:  # the pass's engagement windows and the load's level on its plant
                case_plant = plant_cfg.replace(**loaded_case((name, curve, feed), plant_cfg, cut_model)[3])
            draw = FixedDraw(name, curve, feed, case_plant)
        else:  # a pass of the shipped training programs per reset
            cases = training_toolpath_cases(blend_tolerance, feedrate_override)
            draw = CaseDraw(cases if cut_model is None else loaded_cases(cases, plant_cfg, cut_model), plant_cfg)
    elif suite in EVALUATION_CASES or suite == "paper-cases":
        # an evaluation suite: stage i always runs case i % n of the suite
        plant_cfg = plant_preset("bench" if plant is None else plant)
        cases = EVALUATION_CASES[suite]() if suite in EVALUATION_CASES else paper_cases(revolutions)
        draw = []
        for i in range(num_stages):  # a case's fourth entry, if any, changes the suite's plant (a load)
            name, curve, feed, *changes = cases[i % len(cases)]
            case_plant = plant_cfg.replace(**changes[0]) if changes and changes[0] else plant_cfg
            draw.append(FixedDraw(name, curve, stopping(feed) if suite in STOP_SUITES else feed, case_plant))
    elif suite in FAMILIES:  # a scenario family's training draw: it draws its own plants (envs/families.py)
        if plant is not None:
            raise ValueError(f"plant = {plant!r}: suite = {suite!r} draws its own plants; leave plant unset")
        draw = family_draw(suite)
    elif suite == "randomized":
        # no plant: each draw's own plant around the bench preset; a preset: every draw on it
        # (the contours and feeds still drawn and screened on it), as the tuner's default
        draw = RandomizedDraw(revolutions, plant=None if plant is None else plant_preset(plant),
                              toolpath_share=toolpath_share, load_share=load_share)
    else:
        plant_cfg = plant_preset("bench" if plant is None else plant)
        if suite == "paper":
            draw = PaperSuiteDraw(plant_cfg, revolutions)
            draw.cases = [(name, curve, stopping(feed)) for name, curve, feed in draw.cases]
        else:
            curve = make_contour("circle" if contour is None else contour, contour_kwargs, radius)
            feed = make_feed(curve, feedrate, omega, revolutions, stop_time)
            draw = FixedDraw(curve.name, curve, feed, plant_cfg)
    mdp = checked_mdp(mdp)
    if preview is None:  # v1: 2 points one decision apart; v2: 8 points 25 ms apart, 200 ms ahead
        preview = 2 if mdp == "v1" else PREVIEW_V2
    if not isinstance(preview, int) or not 0 <= preview <= 10:
        raise ValueError(f"preview = {preview!r} must be an integer in [0, 10]")
    if mdp == "v2" and not isinstance(reward, RewardConfig):  # v2's reward defaults under the given fields
        reward = reward_fields(mdp, reward or {})
    reward_cfg = make_reward(reward, {"tracking_weight": tracking_weight, "chatter_weight": chatter_weight})
    # the action's arguments, validated in one place (envs.action.ActionConfig)
    action = ActionConfig.from_env_kwargs(
        {"tuned_gains": tuned_gains, "gain_span": gain_span, "action_mode": action_mode, "hold_band": hold_band,
         "target_deadband": target_deadband, "preset_gains": preset_gains, "gain_line": gain_line,
         "gain_line_levels": gain_line_levels, "parameter_sets": parameter_sets}, ctrl.kind)
    return ContouringTask(num_stages, draw, ctrl, action, decision_period=decision_period, reward=reward_cfg,
                          n_preview=preview, program_preview=program_preview, log_every=log_every,
                          trace_metrics=trace_metrics, cutting_load=cut_model, mdp=mdp)


#: build_task's arguments that the envs set themselves (the stage count, the render log)
ENV_SET = ("num_stages", "log_every")


def env_kwarg_names() -> Sequence[str]:
    """The keyword arguments an env accepts (build_task's, but those the env sets itself)."""
    import inspect

    return tuple(n for n in inspect.signature(build_task).parameters if n not in ENV_SET)


def task_for_env(num_stages: int, render: bool, kwargs: Mapping[str, Any]) -> ContouringTask:
    """The env's task; an argument the envs do not take is a ValueError naming it."""
    allowed = env_kwarg_names()
    unknown = sorted(k for k in kwargs if k not in allowed)
    if unknown:
        raise ValueError(f"env argument {unknown[0]!r} is not one of: {', '.join(allowed)}")
    return build_task(num_stages=num_stages, log_every=10 if render else 0, **kwargs)


def task_kwarg_names() -> Sequence[str]:
    """The env kwargs that define the task (every env kwarg but SCENARIO_KWARGS)."""
    return tuple(n for n in env_kwarg_names() if n not in SCENARIO_KWARGS)


def split_env_kwargs(env_kwargs: Optional[Mapping[str, Any]]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """(scenario kwargs, task kwargs) of an env's kwargs; a name the envs do not take is a
    ValueError naming it."""
    env_kwargs = dict(env_kwargs or {})
    allowed = env_kwarg_names()
    unknown = sorted(k for k in env_kwargs if k not in allowed)
    if unknown:
        raise ValueError(f"env argument {unknown[0]!r} is not one of: {', '.join(allowed)}")
    return ({k: v for k, v in env_kwargs.items() if k in SCENARIO_KWARGS},
            {k: v for k, v in env_kwargs.items() if k not in SCENARIO_KWARGS})


#: the suites an evaluation env may run (stage i runs case i % n)
EVALUATION_SUITES = tuple(EVALUATION_CASES) + ("paper-cases",)


def validation_env_kwargs(env_kwargs: Optional[Mapping[str, Any]], suite: str = "validation",
                          plant: str = "bench") -> Dict[str, Any]:
    """The kwargs of an evaluation env (by default the validation suite on the bench plant)
    for a training env's kwargs: the training's task kwargs (task_kwarg_names), with ``suite``
    and ``plant``. Its scenario kwargs (SCENARIO_KWARGS: a contour, a program and its blend
    and feed override, toolpath_share, the plant) stay with the training env: the suite's
    cases are its own, each with its own contour, feed and plant."""
    check_choice("suite", suite, EVALUATION_SUITES)
    _, task = split_env_kwargs(env_kwargs)
    return dict(task, suite=suite, plant=plant)


def registered_env_kwargs(env_id: str) -> Dict[str, Any]:
    """The kwargs an env id registers (gymnasium's registry: an MDP v2 or family id fixes ``mdp``,
    its suite, its decision period), which a training's own ``env_kwargs`` then add to."""
    import gymnasium as gym

    from .. import envs  # noqa: F401  (registers the ids)

    return dict(gym.spec(env_id).kwargs or {})


def evaluation_task(env_id: str, env_kwargs: Optional[Mapping[str, Any]]) -> Tuple[str, Dict[str, Any], str]:
    """How a training on ``env_id`` with ``env_kwargs`` is evaluated: (the evaluation env's id, the
    task kwargs as trained: the id's registered ones under ``env_kwargs``, its validation suite). The
    id is Contouring-v2 for an MDP v2 task (else Contouring-v1), so the observation and the reward
    mean what they meant in training; the suite is a family's own validation suite for a family's
    task (docs/protocol.md), else the validation suite of contours."""
    from .family_suites import suite_name

    merged = dict(registered_env_kwargs(env_id), **dict(env_kwargs or {}))
    eval_id = "contour_gym/Contouring-v2" if merged.get("mdp") == "v2" else "contour_gym/Contouring-v1"
    suite = merged.get("suite")
    validation = suite_name(suite, "validation") if suite in FAMILIES else "validation"
    return eval_id, merged, validation
