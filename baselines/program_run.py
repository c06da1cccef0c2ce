"""`contour-gym run`: simulate a G-code program on the stage under a policy and write its
metrics, trajectory and plots (mm, s, V; errors in um).

Precedence: ``run``'s own program and feed arguments (RUN_ARGUMENTS: the program, its
pass, blend tolerance, feedrate override and plant) always take precedence over those an
agent was trained with; of the agent's recorded env kwargs only the task kwargs
(envs.options.task_kwarg_names: controller, gains, action, reward, decision period,
observation) are kept, so its actions mean what they meant, and any of run's own names among
them is dropped (policy_task_kwargs).

Everything is validated (the program parsed and planned, the policy loaded, the plant
known, the output folder new or ``force``) before anything is written; the outputs are
written into a temporary folder beside DIR and moved into place whole.
"""
import csv
import json
import os
from typing import TYPE_CHECKING, Dict, Optional, Tuple

import numpy as np

from contour_gym.kernels import layout as K
from contour_gym.sim.metrics import report_metrics
from contour_gym.output_folder import write_whole

if TYPE_CHECKING:  # for the hints only: the task and the feed come from calls that import them when run
    from contour_gym.contours.feed import FeedProfile
    from contour_gym.contours.toolpath import Toolpath
    from contour_gym.envs.task import ContouringTask

LOG_EVERY = 10  # samples between trajectory rows: 1 kHz
TRAJECTORY_COLUMNS = ("t_s", "x_ref_mm", "y_ref_mm", "x_mm", "y_mm", "x_true_mm", "y_true_mm",
                      "contour_error_um", "contour_error_true_um", "u_x_v", "u_y_v", "path_length_mm")


def plan_report(path: "Toolpath", profile: "FeedProfile", feedrate_override: float = 1.0) -> Dict[str, float]:
    """The planned feed as the stage runs it: peak XY speed, acceleration and jerk at every sample
    (mm/s, mm/s^2, mm/s^3) beside the stated limits, the time against the programmed feeds',
    the stops and the blends' largest deviation (contours.plan_check)."""
    from contour_gym.contours.plan_check import plan_kinematics

    return plan_kinematics(path, profile, feedrate_override)


#: the task arguments run sets itself: a policy's recorded value of any of them is dropped
RUN_ARGUMENTS = ("num_stages", "suite", "gcode", "pass_index", "blend_tolerance", "feedrate_override", "plant",
                 "controller", "tuned_gains", "log_every", "cutting_load")


def policy_task_kwargs(task_kwargs: Dict) -> Dict:
    """A policy's task kwargs without run's own arguments (RUN_ARGUMENTS take precedence)."""
    return {k: v for k, v in (task_kwargs or {}).items() if k not in RUN_ARGUMENTS}


def simulate_program(gcode: str, policy: str = "reference", plant: str = "bench", pass_index: int = 0,
                     blend_tolerance: float = 0.01, feedrate_override: float = 1.0, seed: int = 0,
                     log_every: int = LOG_EVERY, cutting_load: Optional[str] = None
                     ) -> Tuple[Dict, np.ndarray, "ContouringTask"]:
    """Run one pass of a program under a named policy; returns (result dict, trajectory rows, task).
    ``cutting_load`` (a material of sim/cutting.MATERIALS) loads the drive while the tool cuts."""
    from baselines.evaluation import GAIN_COLUMNS, deterministic_actions, run_margins
    from baselines.policies import make_policy
    from contour_gym.contours.gcode import program_notes
    from contour_gym.envs.options import build_task
    from contour_gym.validation import check_choice

    check_choice("plant", plant, ("ideal", "lab", "bench"))
    if isinstance(log_every, bool) or not isinstance(log_every, int) or not 1 <= log_every <= 1000:
        raise ValueError(f"log_every = {log_every!r} must be an integer in [1, 1000] (samples per row)")
    if not isinstance(gcode, (str, os.PathLike)) or not os.path.isfile(gcode):
        raise ValueError(f"program {gcode!r} is not a file")
    gcode = os.fspath(gcode)  # a path, read as one (a str naming a file is that file, contours.gcode)
    named = make_policy(policy)
    # every sample is logged for the trace metrics; the trajectory keeps one row in log_every
    task = build_task(num_stages=1, suite="toolpath", gcode=gcode, pass_index=pass_index,
                      blend_tolerance=blend_tolerance, feedrate_override=feedrate_override, plant=plant,
                      controller=named.controller, tuned_gains=named.tuned_gains, cutting_load=cutting_load,
                      **dict(policy_task_kwargs(named.task_kwargs), trace_metrics=True))
    info = task.reset_stage(0, seed)
    settings = []
    # the run from its start: an agent's memory (LSTM state, history window) carried through it
    task.run_to_end(deterministic_actions(named, 1),
                    lambda active: settings.append(task.batch.C[0, GAIN_COLUMNS].copy()))
    scenario = task.scenarios[0]
    log = every_nth_of_each_step(task.trajectory(0), task.samples_per_step, log_every)
    metrics = report_metrics(dict(task.episode_metrics(0), **run_margins(task, 0, settings)))
    result = {
        "program": os.path.abspath(gcode), "pass_index": pass_index, "policy": policy, "plant": plant,
        "blend_tolerance_mm": blend_tolerance, "feedrate_override": feedrate_override, "noise_seed": info["noise_seed"],
        "metrics": metrics,
        "contour_error_against": "the programmed (sharp) path; the reference follows the corner-blended path",
        "feed_profile": plan_report(scenario.contour, scenario.feed, feedrate_override),
        "peak_feedforward_v": info["peak_feedforward_v"], "feasible": info["feasible"],
        "samples_logged_every": log_every,
        # what the reader ignored or assumed (M8, S, G54, ...), once per kind: never silently
        "notes": program_notes(path=gcode),
    }
    if cutting_load is not None:  # the share of the run's time the tool cuts, the load's model and level (V)
        result["engaged_share"] = info["engaged_share"]
        result["cutting_load"] = info["cutting_load"]
    return result, trajectory_rows(log, scenario.feed), task


def every_nth_of_each_step(log: np.ndarray, samples_per_step: int, every: int) -> np.ndarray:
    """The rows a log of one row every ``every`` samples would hold (the kernel counts them from
    each step's first sample), out of a log of every sample."""
    m = np.rint(log[:, K.LOG_T] / K.TAU_S).astype(np.int64)
    return log[(m % samples_per_step) % every == 0]


def trajectory_rows(log: np.ndarray, profile: "FeedProfile") -> np.ndarray:
    """The trajectory table (TRAJECTORY_COLUMNS) from the loop's log rows."""
    return np.column_stack([
        log[:, K.LOG_T], log[:, K.LOG_XR], log[:, K.LOG_YR], log[:, K.LOG_X], log[:, K.LOG_Y],
        log[:, K.LOG_XT], log[:, K.LOG_YT], 1e3 * log[:, K.LOG_ESTAR], 1e3 * log[:, K.LOG_ESTAR_TRUE],
        log[:, K.LOG_U1], log[:, K.LOG_U2], profile.speed_per_rad * log[:, K.LOG_THETA_REF],
    ])


def write_csv(path: str, rows: np.ndarray) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TRAJECTORY_COLUMNS)
        w.writerows(np.round(rows, 9).tolist())


def plot_error_and_feed_of_run(png: str, rows: np.ndarray, profile: "FeedProfile", title: str) -> None:
    """error_and_feed.png of a run: eps* and the planned and measured feed against the reference's path length."""
    from contour_gym.viz.toolpath import plot_error_and_feed, speed_from_positions

    t = rows[:, 0]
    plot_error_and_feed(png, rows[:, 11], rows[:, 7], profile.state(t)[:, 1], speed_from_positions(t, rows[:, 3:5]),
                        title)


def run_program(gcode: str, out: str, policy: str = "reference", plant: str = "bench", pass_index: int = 0,
                blend_tolerance: float = 0.01, feedrate_override: float = 1.0, seed: int = 0, force: bool = False,
                command: Optional[str] = None, log_every: int = LOG_EVERY, cutting_load: Optional[str] = None) -> Dict:
    """Simulate and write DIR/run.json, DIR/trajectory.csv, DIR/path_error.png and
    DIR/error_and_feed.png (see the module docstring); the folder is checked and locked against a
    second writer before the simulation runs (contour_gym.output_folder)."""
    from contour_gym.output_folder import claimed_out_dir

    from .policies import policy_inputs

    with claimed_out_dir(out, force, "run", inputs=(gcode, *policy_inputs([policy]))):
        return _run_program(gcode, out, policy, plant, pass_index, blend_tolerance, feedrate_override, seed, force,
                            command, log_every, cutting_load)


def _run_program(gcode: str, out: str, policy: str, plant: str, pass_index: int, blend_tolerance: float,
                 feedrate_override: float, seed: int, force: bool, command: Optional[str], log_every: int,
                 cutting_load: Optional[str] = None) -> Dict:
    out = os.path.abspath(out)  # checked and locked by run_program
    result, rows, task = simulate_program(gcode, policy, plant, pass_index, blend_tolerance, feedrate_override, seed,
                                          log_every, cutting_load)
    if command:
        result["command"] = command
    from contour_gym.viz.toolpath import plot_toolpath_error

    scenario = task.scenarios[0]
    title = f"{os.path.basename(gcode)} pass {pass_index}, {policy}, {plant}"
    programmed = scenario.contour.programmed

    def write_json(path):
        with open(path, "w") as fh:
            json.dump(result, fh, indent=1)

    write_whole(out, command="run", files={
        "run.json": write_json,
        "trajectory.csv": lambda p: write_csv(p, rows),
        "path_error.png": lambda p: plot_toolpath_error(p, programmed, rows[:, 3:5], title),
        "error_and_feed.png": lambda p: plot_error_and_feed_of_run(p, rows, scenario.feed, title),
    })
    return result


METRIC_ROWS = (
    ("contour error eps* ave / max (measured position)", "contour_error_ave_um", "contour_error_max_um", "um"),
    ("contour error eps* ave / max (true position)", "contour_error_true_ave_um", "contour_error_true_max_um", "um"),
    ("tracking RMS (measured / true)", "tracking_rms_um", "tracking_rms_true_um", "um"),
)


def metrics_table(metrics: Dict, feed: Optional[Dict] = None) -> str:
    """The metrics as an aligned text table (the core's names, um and V)."""
    lines = []

    def row(label, value):
        lines.append(f"  {label:<52s} {value}")

    for label, a, b, unit in METRIC_ROWS:
        if a in metrics and b in metrics:
            row(label, f"{metrics[a]:.4g} / {metrics[b]:.4g} {unit}")
    if "path_deviation_max_um" in metrics:
        row("path deviation max / mean (two-sided, true position)",
            f"{metrics['path_deviation_max_um']:.4g} / {metrics['path_deviation_mean_um']:.4g} um")
    if metrics.get("oscillation_v") is not None:
        row("largest command line, 50 Hz - 2 kHz", f"{metrics['oscillation_v']:.4g} V at {metrics['oscillation_hz']:.4g} Hz")
    if "phase_margin_deg" in metrics:
        gm, pm, fc = (metrics.get(k) for k in ("gain_margin_db", "phase_margin_deg", "crossover_hz"))
        row("margins of the worst axis loop: gain / phase (crossover)",
            f"{'-' if gm is None else format(gm, '.3g')} dB / {'-' if pm is None else format(pm, '.3g')} deg "
            f"({'-' if fc is None else format(fc, '.4g')} Hz)")
    for label, key, unit in (("chatter, mean |du| per axis-sample", "chatter_v_per_sample", "V/sample"),
                             ("saturation share", "saturation_fraction", ""),
                             ("peak command", "u_peak_v", "V"), ("diverged", "diverged", "")):
        if key in metrics:
            row(label, f"{metrics[key]:.4g} {unit}".rstrip())
    if feed:
        row("plan: peak XY speed / accel / jerk", f"{feed['peak_xy_speed_mm_s']:.4g} mm/s / "
            f"{feed['peak_xy_accel_mm_s2']:.4g} mm/s^2 / {feed['peak_xy_jerk_mm_s3']:.4g} mm/s^3")
        row("plan: limits accel / jerk", f"{feed['accel_limit_mm_s2']:.4g} mm/s^2 / {feed['jerk_limit_mm_s3']:.4g} mm/s^3")
        row("plan: duration (at the programmed feeds), length", f"{feed['duration_s']:.4g} s "
            f"({feed['time_at_programmed_feed_s']:.4g} s), {feed['length_mm']:.4g} mm")
        row("plan: joins / blends / stops (reversals)", f"{feed['joins']} / {feed['blends']} / {feed['stops']} "
            f"({feed['reversals']}), largest blend deviation {1e3 * feed['max_blend_deviation_mm']:.3g} um")
        if feed.get("time_note"):
            row("plan: why it is slow", feed["time_note"])
    return "\n".join(lines)
