"""Tuned fixed gains: an Optuna search over constant gamma, a, b, kappa, mu on training scenarios.

The objective is the mean eps*_ave (um) of MF-ISMC with the trial's constant gains over a
fixed sample of training scenarios: the contours and feeds of Randomized-v0 draws, on the
calibrated bench preset by default (``plant``: "bench", "lab" or "ideal" for that preset,
every scenario screened for feasibility on it; "randomized" for Randomized-v0's own plants,
drawn around the bench preset, as the agents train on); a diverged run counts as
DIVERGED_UM. The first trial is the paper's gains.
Any Optuna storage URL works (the default is a local SQLite file), and a study of the same
name resumes where it stopped, so several machines can share one study.

Budget: a trial simulates every scenario once, ``trial_seconds`` of simulated time; an
agent trained for T steps of 10 ms gets T / 100 s. ``trials_for_budget`` converts.
"""
import json
import os
from typing import Dict, List, Optional

import numpy as np

from contour_gym.envs.gains import GAIN_NAMES, PAPER_GAINS, GainMap
from contour_gym.envs.suites import FixedDraw, RandomizedDraw
from contour_gym.envs.task import ContouringTask
from contour_gym.config import ControllerConfig, plant_preset
from contour_gym.validation import check_choice

DIVERGED_UM = 1000.0
DEFAULT_SCENARIOS = 16
SPAN = 4.0
#: the tuner's plant choices: a preset for every scenario, or Randomized-v0's own plant draws
TUNE_PLANTS = ("bench", "lab", "ideal", "randomized")


def training_scenarios(n: int = DEFAULT_SCENARIOS, seed: int = 2024, plant: str = "bench") -> List:
    """n fixed draws of the training distribution (Randomized-v0's contours and feeds), each
    feasible; ``plant`` a preset name puts every scenario on that preset (a contour and feed
    infeasible on it is redrawn), "randomized" keeps Randomized-v0's own plant draws."""
    check_choice("plant", plant, TUNE_PLANTS)
    draw = RandomizedDraw() if plant == "randomized" else RandomizedDraw(plant=plant_preset(plant))
    rng = np.random.default_rng(seed)
    return [draw(rng) for _ in range(n)]


class FixedGainObjective:
    """Mean eps*_ave (um) of constant gains over the scenarios, all in one batch."""

    def __init__(self, scenarios: List, seed: int = 0) -> None:
        self.scenarios = scenarios
        self.seed = seed
        draws = [FixedDraw(s.name, s.contour, s.feed, s.plant) for s in scenarios]
        self.task = ContouringTask(len(draws), draws, ControllerConfig(), GAIN_NAMES)
        self.trial_seconds = float(sum(s.feed.duration for s in scenarios))

    def __call__(self, action: np.ndarray) -> float:
        task = self.task
        n = task.num_stages
        for i in range(n):
            task.reset_stage(i, self.seed + i)
        actions = np.tile(np.asarray(action, dtype=np.float64), (n, 1))
        done = np.zeros(n, dtype=bool)
        while not done.all():
            _, term, trunc = task.step(actions, active=~done)
            done |= term | trunc
        values = []
        for i in range(n):
            m = task.run_metrics(i)
            values.append(DIVERGED_UM if m["diverged"] else 1e3 * m["contour_error_ave"])
        return float(np.mean(values))


def trials_for_budget(agent_timesteps: int, trial_seconds: float, decision_period: float = 0.01) -> int:
    """Trials whose simulated time equals an agent's training budget."""
    return max(1, int(agent_timesteps * decision_period // trial_seconds))


def tune(trials: int, storage: Optional[str] = None, study_name: str = "contour-gym-fixed-gains",
         out_dir: str = "tune_out", n_scenarios: int = DEFAULT_SCENARIOS, seed: int = 0,
         show_progress: bool = False, plant: str = "bench") -> Dict:
    """Run (or continue) the study for ``trials`` more trials; write out_dir/tuned_gains.json.

    ``plant``: the training scenarios' plant, "bench" (default), "lab", "ideal" or
    "randomized" (see the module docstring). A resumed study should keep its plant."""
    import optuna

    if not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials = {trials!r} must be an integer >= 1")
    check_choice("plant", plant, TUNE_PLANTS)
    os.makedirs(out_dir, exist_ok=True)
    storage = storage or f"sqlite:///{os.path.abspath(os.path.join(out_dir, 'tune.db'))}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=study_name, storage=storage, direction="minimize", load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=seed + len_trials(storage, study_name)))
    if len(study.trials) == 0:
        study.enqueue_trial({g: 0.0 for g in GAIN_NAMES})  # the paper's gains first
    objective = FixedGainObjective(training_scenarios(n_scenarios, plant=plant))

    def run(trial) -> float:
        action = np.array([trial.suggest_float(g, -1.0, 1.0) for g in GAIN_NAMES])
        return objective(action)

    study.optimize(run, n_trials=trials, show_progress_bar=show_progress)
    best_action = np.array([study.best_params[g] for g in GAIN_NAMES])
    gains = GainMap(GAIN_NAMES, SPAN, paper=PAPER_GAINS).gains(best_action)
    result = {
        "gains": {g: float(v) for g, v in zip(GAIN_NAMES, gains)},
        "action": {g: float(a) for g, a in zip(GAIN_NAMES, best_action)},
        "objective_contour_error_ave_um": float(study.best_value),
        "first_trial_um": float(study.trials[0].value),
        "trials": len(study.trials),
        "study_name": study_name,
        "storage": storage,
        "scenarios": n_scenarios,
        "plant": plant,
        "simulated_seconds_per_trial": objective.trial_seconds,
        "simulated_seconds_total": objective.trial_seconds * len(study.trials),
    }
    with open(os.path.join(out_dir, "tuned_gains.json"), "w") as fh:
        json.dump(result, fh, indent=1)
    return result


def len_trials(storage: str, study_name: str) -> int:
    """Trials already in the study (0 if none): a resumed study reseeds its sampler past them."""
    import optuna

    try:
        return len(optuna.load_study(study_name=study_name, storage=storage).trials)
    except KeyError:
        return 0
