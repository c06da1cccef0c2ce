"""Tuned fixed gains: an Optuna search over constant gamma, a, b, kappa, mu on training scenarios.

The objective is the agents' own: the environments' reward (envs.reward: contour error,
tracking, chatter, saturation, lag; a crash charged every step it had left), as the mean
cost per decision of MF-ISMC run with the trial's gains fixed from the first sample (the
zero action of an env centred on them, so no gain moves and no rate cost arises),
averaged over a fixed sample of training scenarios: the contours and feeds of
Randomized-v1 draws, on the calibrated bench preset by default (``plant``: "bench", "lab"
or "ideal" for that preset, every scenario screened for feasibility on it; "randomized"
for Randomized-v1's own plants, drawn around the bench preset, as the agents train on).
The search box is the agents' action box, x[1/span, span] around the paper's gains
(span = DEFAULT_SPAN, the envs' default). The first trial is the paper's gains. The
result also gives the mean eps*_ave (um) and the smoothness figures of the best gains.
Any Optuna storage URL works (a database such as PostgreSQL, for workers on several
machines); the default is Optuna's journal file `tune.journal` in the output folder, which
several processes on one machine share safely. A study of the same name resumes where it
stopped; each worker's sampler has a seed of its own, and the paper's gains are enqueued once.

Budget: a trial simulates every scenario once, ``trial_seconds`` of simulated time; an
agent trained for T steps of 10 ms gets T / 100 s. ``trials_for_budget`` converts.
"""
import json
import os
from typing import Dict, List, Optional

import numpy as np

from contour_gym.envs.gains import DEFAULT_SPAN, GAIN_NAMES, PAPER_GAINS, GainMap
from contour_gym.envs.reward import RewardConfig
from contour_gym.envs.suites import FixedDraw, RandomizedDraw
from contour_gym.envs.task import ContouringTask
from contour_gym.sim.config import ControllerConfig, plant_preset
from contour_gym.output_folder import write_file_whole
from contour_gym.validation import check_choice

from .tune_storage import JOURNAL, join_study, local_storage, open_database, read_study, worker_seed

DEFAULT_SCENARIOS = 16
SPAN = DEFAULT_SPAN
#: the tuner's plant choices: a preset for every scenario, or Randomized-v1's own plant draws
TUNE_PLANTS = ("bench", "lab", "ideal", "randomized")


def training_scenarios(n: int = DEFAULT_SCENARIOS, seed: int = 2024, plant: str = "bench") -> List:
    """n fixed draws of the training distribution (Randomized-v1's contours and feeds), each
    feasible; ``plant`` a preset name puts every scenario on that preset (a contour and feed
    infeasible on it is redrawn), "randomized" keeps Randomized-v1's own plant draws."""
    check_choice("plant", plant, TUNE_PLANTS)
    draw = RandomizedDraw() if plant == "randomized" else RandomizedDraw(plant=plant_preset(plant))
    rng = np.random.default_rng(seed)
    return [draw(rng) for _ in range(n)]


class FixedGainObjective:
    """Mean cost per decision (the env reward's, positive) of fixed gains over the scenarios,
    all in one batch; ``last`` keeps the per-scenario figures of the latest call."""

    def __init__(self, scenarios: List, seed: int = 0, reward: RewardConfig = RewardConfig()) -> None:
        self.scenarios = scenarios
        self.seed = seed
        draws = [FixedDraw(s.name, s.contour, s.feed, s.plant) for s in scenarios]
        self.task = ContouringTask(len(draws), draws, ControllerConfig(), GAIN_NAMES, reward=reward)
        self.trial_seconds = float(sum(s.feed.duration for s in scenarios))
        self.last: List[Dict] = []

    def __call__(self, gains: np.ndarray) -> float:
        task = self.task
        n = task.num_stages
        # the gains of the zero action: fixed from the first sample, as a drive configured with them
        task.gain_map.base[:] = np.asarray(gains, dtype=np.float64)
        for i in range(n):
            task.reset_stage(i, self.seed + i)
        actions = np.zeros((n, task.gain_map.size))
        cost = task.run_to_end(lambda obs: actions)
        self.last = []
        for i in range(n):
            m = task.run_metrics(i)
            self.last.append({"cost_per_step": float(cost[i] / task.episode_steps(i)),
                              "contour_error_ave_um": 1e3 * m["contour_error_ave"],
                              "chatter_v": m["chatter"], "saturation_fraction": m["saturation_fraction"],
                              "tracking_rms_um": 1e3 * m["tracking_rms"], "diverged": bool(m["diverged"])})
        return float(np.mean([r["cost_per_step"] for r in self.last]))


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

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 0:
        raise ValueError(f"trials = {trials!r} must be an integer >= 0 (0: read the study's best back only)")
    if isinstance(n_scenarios, bool) or not isinstance(n_scenarios, int) or not 1 <= n_scenarios <= 1000:
        raise ValueError(f"scenarios = {n_scenarios!r} must be an integer in [1, 1000]")
    check_choice("plant", plant, TUNE_PLANTS)
    if storage is None and trials == 0 and not os.path.exists(os.path.join(out_dir, JOURNAL)):
        raise ValueError(f"trials = 0 reads a study back, but {os.path.join(out_dir, JOURNAL)} does not exist: "
                         "give the study's --out or --storage")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage is not None:  # the database opened (and a study to read back found) before anything is written
        backend, storage_label = open_database(storage), storage
    else:
        backend, storage_label = None, f"journal:{os.path.join(os.path.abspath(out_dir), JOURNAL)}"
    study = read_study(backend, study_name) if trials == 0 and backend is not None else None
    os.makedirs(out_dir, exist_ok=True)
    if backend is None:
        backend = local_storage(out_dir)
    # constant liar: a worker's running trials count as bad guesses for the others, so workers
    # sharing one study spread out instead of all sampling near the same best
    sampler = optuna.samplers.TPESampler(seed=worker_seed(seed), constant_liar=True)
    if trials == 0:
        study = study or read_study(backend, study_name)
    else:
        study = join_study(backend, study_name, sampler, {g: 0.0 for g in GAIN_NAMES})  # the paper's gains first
    objective = FixedGainObjective(training_scenarios(n_scenarios, plant=plant))
    box = GainMap(GAIN_NAMES, SPAN, paper=PAPER_GAINS)

    def run(trial) -> float:
        action = np.array([trial.suggest_float(g, -1.0, 1.0) for g in GAIN_NAMES])
        return objective(box.gains(action))

    if trials:
        study.optimize(run, n_trials=trials, show_progress_bar=show_progress)
    best_action = np.array([study.best_params[g] for g in GAIN_NAMES])
    gains = box.gains(best_action)
    objective(gains)  # the best gains' per-scenario figures
    best = objective.last
    objective(box.gains(np.zeros(len(GAIN_NAMES))))
    paper = objective.last
    result = {
        "gains": {g: float(v) for g, v in zip(GAIN_NAMES, gains)},
        "action": {g: float(a) for g, a in zip(GAIN_NAMES, best_action)},
        "span": SPAN,
        "objective": "mean cost per decision of the env reward (envs.reward.RewardConfig defaults)",
        "objective_cost_per_step": float(study.best_value),
        "first_trial_cost_per_step": _paper_trial_value(study),
        "best": scenario_means(best),
        "paper": scenario_means(paper),
        "trials": len(study.trials),
        "study_name": study_name,
        "storage": storage_label,
        "scenarios": n_scenarios,
        "plant": plant,
        "simulated_seconds_per_trial": objective.trial_seconds,
        "simulated_seconds_total": objective.trial_seconds * len(study.trials),
    }
    # written whole (a temporary file, then renamed): workers sharing --out never leave half a file
    write_file_whole(os.path.join(out_dir, "tuned_gains.json"), json.dumps(result, indent=1))
    return result


def _paper_trial_value(study) -> Optional[float]:
    """The cost of the study's trial of the paper's gains (all-zero action), None if it has not finished."""
    for t in study.trials:
        if t.value is not None and t.params and all(v == 0.0 for v in t.params.values()):
            return float(t.value)
    return None


def scenario_means(rows: List[Dict]) -> Dict:
    """Mean over scenarios of each figure of FixedGainObjective.last."""
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
