"""Tuned fixed gains: an Optuna search over constant gamma, a, b, kappa, mu on training scenarios.

The objective is the agents' own, priced for what a machinist would refuse: the environments'
reward (envs.reward: contour error, tracking, chatter, saturation, lag; a crash charged every
step it had left), as the mean cost per decision of MF-ISMC run with the trial's gains fixed
from the first sample (the zero action of an env centred on them, so no gain moves and no rate
cost arises), plus ``machinist_charge``: a limit cycle (a command line of 0.15 V or more between
50 Hz and 2 kHz) and a corner or cusp cut short (the two-sided path deviation beyond eps*_max),
which the reward cannot see. It is averaged over a fixed sample of training scenarios: the
contours and feeds of Randomized-v1 draws, half of them with a load within the run (TUNE_LOAD_SHARE:
a step, on/off windows or a friction change, so gains that are fragile under a load lose), on
the calibrated bench preset by default (``plant``: "bench", "lab"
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
import re
from typing import Dict, List, Optional

import numpy as np

from contour_gym.envs.gains import DEFAULT_SPAN, GAIN_NAMES, PAPER_GAINS, GainMap
from contour_gym.envs.reward import RewardConfig
from contour_gym.envs.suites import FixedDraw, RandomizedDraw
from contour_gym.envs.task import ContouringTask
from contour_gym.sim.config import ControllerConfig, plant_preset
from contour_gym.output_folder import write_file_whole
from contour_gym.validation import check_choice

from .tune_storage import (JOURNAL, WORKER_ATTR, JournalWriteError, fail_dead_trials, join_study, local_storage, open_database, read_study,
                           redact, worker_identity, worker_seed)

DEFAULT_SCENARIOS = 16
#: the share of the tuner's scenarios that carry a load within the run (a step, on/off windows or
#: a friction change: sim/loads.random_load): gains that only shine unloaded must not win
TUNE_LOAD_SHARE = 0.5
#: a command line this large (V, 50 Hz-2 kHz, sim/spectrum.py) is a limit cycle (docs/bench.md)
LIMIT_CYCLE_V = 0.15
#: per decision, a run whose loop sings pays this per LIMIT_CYCLE_V of its line (at the threshold,
#: as much as 20 um of mean contour error: more than any quiet run's whole cost)
LIMIT_CYCLE_CHARGE = 2.0
#: per decision, per 100 um by which the two-sided path deviation exceeds eps*_max at the true
#: position: the corner or cusp cut short that eps* cannot see
CUT_CORNER_CHARGE_PER_100_UM = 1.0
SPAN = DEFAULT_SPAN
#: the tuner's plant choices: a preset for every scenario, or Randomized-v1's own plant draws
TUNE_PLANTS = ("bench", "lab", "ideal", "randomized")


def training_scenarios(n: int = DEFAULT_SCENARIOS, seed: int = 2024, plant: str = "bench",
                       load_share: float = TUNE_LOAD_SHARE, family: Optional[str] = None) -> List:
    """n fixed draws of the training distribution (Randomized-v1's contours and feeds, a
    ``load_share`` of them with a load within the run), each feasible; ``plant`` a preset name
    puts every scenario on that preset (a contour and feed infeasible on it is redrawn),
    "randomized" keeps Randomized-v1's own plant draws. ``family`` (a scenario family's name,
    envs.families: its plants drawn around the bench, so ``plant`` must be "bench") draws the
    family's training scenarios instead: gains tuned on the family they are compared on."""
    check_choice("plant", plant, TUNE_PLANTS)
    if family is not None:
        from contour_gym.envs.families import FAMILIES, family_draw

        check_choice("family", family, tuple(FAMILIES))
        if plant != "bench":
            raise ValueError(f"plant = {plant!r}: family = {family!r} draws its plants around the bench; the allowed "
                             "plant is 'bench'")
        draw = family_draw(family)
        rng = np.random.default_rng(seed)
        return [draw(rng) for _ in range(n)]
    plant_kw = {} if plant == "randomized" else {"plant": plant_preset(plant)}
    draw = RandomizedDraw(load_share=load_share, **plant_kw)
    rng = np.random.default_rng(seed)
    return [draw(rng) for _ in range(n)]


def machinist_charge(metrics: Dict[str, float]) -> float:
    """What a run pays per decision beyond the env reward for what the reward cannot see: a limit
    cycle (LIMIT_CYCLE_CHARGE per LIMIT_CYCLE_V of the command's line, once it reaches it) and a
    corner cut short (CUT_CORNER_CHARGE_PER_100_UM per 100 um of two-sided path deviation beyond
    eps*_max at the true position). Metrics in mm and V, as the core's."""
    charge = 0.0
    line = metrics.get("oscillation_v", float("nan"))
    if np.isfinite(line) and line >= LIMIT_CYCLE_V:
        charge += LIMIT_CYCLE_CHARGE * line / LIMIT_CYCLE_V
    cut = metrics.get("path_deviation_max", float("nan")) - metrics["contour_error_true_max"]
    if np.isfinite(cut) and cut > 0.0:
        charge += CUT_CORNER_CHARGE_PER_100_UM * cut / 0.1
    return charge


class FixedGainObjective:
    """Mean cost per decision of fixed gains over the scenarios, all in one batch: the env
    reward's cost (positive) plus machinist_charge (a limit cycle, a corner cut short);
    ``last`` keeps the per-scenario figures of the latest call."""

    def __init__(self, scenarios: List, seed: int = 0, reward: RewardConfig = RewardConfig()) -> None:
        self.scenarios = scenarios
        self.seed = seed
        draws = [FixedDraw(s.name, s.contour, s.feed, s.plant) for s in scenarios]
        self.task = ContouringTask(len(draws), draws, ControllerConfig(), GAIN_NAMES, reward=reward,
                                   trace_metrics=True)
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
            m = task.episode_metrics(i)
            reward_cost = float(cost[i] / task.episode_steps(i))
            # a crashed run already pays the most a run can (envs.reward); a charge on top tells nothing
            charge = 0.0 if m["diverged"] else machinist_charge(m)
            self.last.append({"cost_per_step": reward_cost + charge, "reward_cost_per_step": reward_cost,
                              "machinist_charge": charge, "contour_error_ave_um": 1e3 * m["contour_error_ave"],
                              "contour_error_max_um": 1e3 * m["contour_error_max"],
                              "path_deviation_max_um": 1e3 * m["path_deviation_max"],
                              "oscillation_v": m["oscillation_v"],
                              "chatter_v_per_sample": m["chatter"], "saturation_fraction": m["saturation_fraction"],
                              "tracking_rms_um": 1e3 * m["tracking_rms"], "diverged": bool(m["diverged"])})
        return float(np.mean([r["cost_per_step"] for r in self.last]))


def trials_for_budget(agent_timesteps: int, trial_seconds: float, decision_period: float = 0.01) -> int:
    """Trials whose simulated time equals an agent's training budget."""
    return max(1, int(agent_timesteps * decision_period // trial_seconds))


#: the study name whose result is tuned_gains.json; any other study's is tuned_gains_<study>.json
DEFAULT_STUDY = "contour-gym-fixed-gains"
STUDY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
#: the seeds of the objective: the training scenarios' draw and the stages' noise
SCENARIO_SEED = 2024
NOISE_SEED = 0


def result_file(study_name: str) -> str:
    """The result's file name in --out: tuned_gains.json for the default study, else
    tuned_gains_<study>.json, so one folder holds several studies' results side by side."""
    return "tuned_gains.json" if study_name == DEFAULT_STUDY else f"tuned_gains_{study_name}.json"


def objective_record(plant: str, n_scenarios: int, family: Optional[str] = None) -> Dict:
    """What a study's trials measure, recorded in the study when it is created: two workers
    whose records differ are not running one study (tune_storage.check_objective)."""
    from dataclasses import asdict

    from contour_gym import __version__

    record = {
        "objective": "mean cost per decision of the env reward plus the machinist's charge (a limit cycle, a "
                     "corner cut short), MF-ISMC with the gains fixed from the first sample",
        "plant": plant,
        "load_share": TUNE_LOAD_SHARE,
        "charges": {"limit_cycle_v": LIMIT_CYCLE_V, "limit_cycle_charge": LIMIT_CYCLE_CHARGE,
                    "cut_corner_charge_per_100_um": CUT_CORNER_CHARGE_PER_100_UM},
        "scenarios": n_scenarios,
        "scenario_seed": SCENARIO_SEED,
        "noise_seed": NOISE_SEED,
        "version": __version__,
        "reward": asdict(RewardConfig()),
        "search_box": {"gains": list(GAIN_NAMES), "span": SPAN, "centre": dict(PAPER_GAINS), "action": [-1.0, 1.0]},
    }
    if family is not None:  # only then: the studies recorded before families keep their record
        record["family"] = family
    return json.loads(json.dumps(record))  # as the storage gives it back (lists, floats)


def _storage_kind(label: str) -> str:
    return "journal" if label.startswith("journal:") else label


def _check_result_file(path: str, study_name: str, storage_label: str) -> None:
    """Refuse to write over a result file of another study (another name, or the same name in
    another storage); a journal label is the --out folder's own journal, wherever it moved."""
    if not os.path.exists(path):
        return
    try:
        with open(path) as fh:
            old = json.load(fh)
        old_study, old_storage = old["study_name"], redact(str(old["storage"]))  # an earlier version wrote it whole
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} exists and is not a tune-gains result ({type(exc).__name__}: {exc}); move it "
                         f"aside or give another --out") from None
    if old_study != study_name or _storage_kind(old_storage) != _storage_kind(storage_label):
        raise ValueError(f"{path} holds the result of study {old_study!r} in {old_storage}, not of study "
                         f"{study_name!r} in {storage_label}: another study's result is never replaced; give "
                         f"another --out (or --study)")


def tune(trials: int, storage: Optional[str] = None, study_name: str = DEFAULT_STUDY,
         out_dir: str = "tune_out", n_scenarios: int = DEFAULT_SCENARIOS, seed: int = 0,
         show_progress: bool = False, plant: str = "bench", family: Optional[str] = None) -> Dict:
    """Run (or continue) the study for ``trials`` more trials; write its result in out_dir
    (``result_file``: tuned_gains.json for the default study name).

    ``plant``: the training scenarios' plant, "bench" (default), "lab", "ideal" or
    "randomized" (see the module docstring). A study records its objective (plant, scenarios,
    seeds, version, reward, search box) when it is created; a worker or reader with another
    is refused, the differing fields named."""
    import optuna

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 0:
        raise ValueError(f"trials = {trials!r} must be an integer >= 0 (0: read the study's best back only)")
    if isinstance(n_scenarios, bool) or not isinstance(n_scenarios, int) or not 1 <= n_scenarios <= 1000:
        raise ValueError(f"scenarios = {n_scenarios!r} must be an integer in [1, 1000]")
    check_choice("plant", plant, TUNE_PLANTS)
    if family is not None:
        training_scenarios(0, plant=plant, family=family)  # the family and its plant checked before any write
    if not isinstance(study_name, str) or not STUDY_NAME.fullmatch(study_name):
        raise ValueError(f"study = {study_name!r} must be 1 to 100 characters of letters, digits, '.', '_' and '-', "
                         f"starting with a letter or digit (it names the result file {result_file('NAME')})")
    if storage is None and trials == 0 and not os.path.exists(os.path.join(out_dir, JOURNAL)):
        raise ValueError(f"trials = 0 reads a study back, but {os.path.join(out_dir, JOURNAL)} does not exist: "
                         "give the study's --out or --storage")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ValueError(f"out = {out_dir!r} is a file; name a folder")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage is not None:  # the database opened (and a study to read back found) before anything is written
        backend, storage_label = open_database(storage), redact(storage)
    else:
        backend, storage_label = None, f"journal:{os.path.join(os.path.abspath(out_dir), JOURNAL)}"
    out_path = os.path.join(out_dir, result_file(study_name))
    _check_result_file(out_path, study_name, storage_label)
    record = objective_record(plant, n_scenarios, family)
    if backend is None:  # the journal lives in --out; a torn last line is repaired, with a message
        os.makedirs(out_dir, exist_ok=True)
        backend = local_storage(out_dir)
    # constant liar: a worker's running trials count as bad guesses for the others, so workers
    # sharing one study spread out instead of all sampling near the same best
    sampler = optuna.samplers.TPESampler(seed=worker_seed(seed), constant_liar=True)
    if trials == 0:
        study = read_study(backend, study_name, record)
    else:  # the paper's gains first; another objective refused, dead workers' trials failed
        study = join_study(backend, study_name, sampler, {g: 0.0 for g in GAIN_NAMES}, record)
    os.makedirs(out_dir, exist_ok=True)  # a database study: --out made only once the study is joined
    objective = FixedGainObjective(training_scenarios(n_scenarios, seed=SCENARIO_SEED, plant=plant, family=family),
                                   seed=NOISE_SEED)
    box = GainMap(GAIN_NAMES, SPAN, paper=PAPER_GAINS)
    me = worker_identity()

    def run(trial) -> float:
        trial.set_user_attr(WORKER_ATTR, me)  # so that a worker finding it RUNNING after this one died fails it
        fail_dead_trials(study)
        action = np.array([trial.suggest_float(g, -1.0, 1.0) for g in GAIN_NAMES])
        return objective(box.gains(action))

    if trials:
        try:
            study.optimize(run, n_trials=trials, show_progress_bar=show_progress)
        except AssertionError as exc:
            # a journal write that fails while Optuna records a trial's result leaves the trial
            # RUNNING, and Optuna's clean-up then asserts: the write's own message is the one to give
            failed = _journal_write_error(exc)
            if failed is None:
                raise
            raise failed from None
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
        "objective": "mean cost per decision of the env reward (envs.reward.RewardConfig defaults) plus "
                     "machinist_charge (a limit cycle, a corner cut short)",
        "objective_cost_per_step": float(study.best_value),
        "first_trial_cost_per_step": _paper_trial_value(study),
        "best": scenario_means(best),
        "paper": scenario_means(paper),
        "trials": len(study.trials),
        "trials_complete": sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials),
        "study_name": study_name,
        "storage": storage_label,
        "scenarios": n_scenarios,
        "plant": plant,
        "family": family,
        "study_objective": record,
        "simulated_seconds_per_trial": objective.trial_seconds,
        "simulated_seconds_total": objective.trial_seconds * len(study.trials),
    }
    _check_result_file(out_path, study_name, storage_label)  # again: another study may have written it meanwhile
    # written whole (a temporary file, then renamed): workers sharing --out never leave half a file
    write_file_whole(out_path, json.dumps(result, indent=1))
    return result


def _journal_write_error(exc: BaseException) -> Optional[BaseException]:
    """The JournalWriteError an exception was raised while handling, if any."""
    seen = exc.__context__
    while seen is not None:
        if isinstance(seen, JournalWriteError):
            return seen
        seen = seen.__context__
    return None


def _paper_trial_value(study) -> Optional[float]:
    """The cost of the study's trial of the paper's gains (all-zero action), None if it has not finished."""
    for t in study.trials:
        if t.value is not None and t.params and all(v == 0.0 for v in t.params.values()):
            return float(t.value)
    return None


def scenario_means(rows: List[Dict]) -> Dict:
    """Mean over scenarios of each figure of FixedGainObjective.last (of the finite values: a
    spectrum window too short reads NaN; None when no scenario has the figure)."""
    out = {}
    for k in rows[0]:
        v = np.array([r[k] for r in rows], dtype=float)
        v = v[np.isfinite(v)]
        out[k] = float(v.mean()) if v.size else None
    return out
