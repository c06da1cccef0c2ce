"""The callbacks of a training run: the validation-suite evaluation (with the contour metrics a
control engineer reads), the observation statistics saved with each new best model, the
evaluation history carried over a resume, and the wall-clock limit."""
import os
import time
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

from contour_gym.envs.suites import validation_cases
from contour_gym.output_folder import replace_file_whole

#: one evaluation episode per case of the validation suite
N_EVAL = len(validation_cases())


EVAL_FILE = os.path.join("eval", "evaluations.npz")


def _history_of_status(status: Dict[str, Any]) -> Tuple[List[int], List[List[float]], List[List[int]]]:
    saved = status.get("evaluations") or {}
    return ([int(x) for x in saved.get("timesteps", [])], [list(map(float, r)) for r in saved.get("results", [])],
            [list(map(int, r)) for r in saved.get("ep_lengths", [])])


def restore_eval_history(callback: Any, run_dir: str, status: Dict[str, Any]) -> List[str]:
    """Give a new EvalCallback the run's earlier evaluations and best reward, so a resume neither
    forgets them (evaluations.npz is rewritten whole) nor saves a worse model as the best.

    The history and the best reward come from eval/evaluations.npz (written at every evaluation,
    so it is current after any interruption), and the best is at least status.json's. A damaged
    evaluations.npz (a write cut short by an older version) is set aside beside itself and the
    history is rebuilt from the copy status.json keeps. Returns the messages to print."""
    notes = []
    path = os.path.join(run_dir, EVAL_FILE)
    history = _history_of_status(status)
    if os.path.isfile(path):
        try:
            with np.load(path) as data:
                loaded = ([int(x) for x in data["timesteps"]], [list(map(float, r)) for r in data["results"]],
                          [list(map(int, r)) for r in data["ep_lengths"]])
            if not len(loaded[0]) == len(loaded[1]) == len(loaded[2]):
                raise ValueError("its arrays differ in length")
            history = loaded
        except Exception as exc:  # BadZipFile, a truncated member, a missing array, ...
            aside = f"{path}.damaged-{int(time.time())}"
            os.replace(path, aside)
            notes.append(f"{path} cannot be read ({type(exc).__name__}: {exc}); set aside as "
                         f"{os.path.basename(aside)}, the evaluation history rebuilt from status.json "
                         f"({len(history[0])} evaluations)")
    callback.evaluations_timesteps, callback.evaluations_results, callback.evaluations_length = (
        list(history[0]), list(history[1]), list(history[2]))
    best = max((float(np.mean(r)) for r in history[1] if len(r)), default=-np.inf)
    if status.get("best_mean_reward") is not None:
        best = max(best, float(status["best_mean_reward"]))
    callback.best_mean_reward = best
    return notes


def evaluation_callback(eval_env: Any, n_envs: int, eval_freq: int, out: str) -> Any:
    """SB3's EvalCallback that also records what a control engineer reads: eps*_ave and eps*_max in
    um (measured and true position), the tracking RMS, chatter and saturation of each evaluation,
    from the env's end-of-episode metrics, in TensorBoard (eval/...) and in the printed line."""
    from stable_baselines3.common.callbacks import EvalCallback

    class ContourEvalCallback(EvalCallback):
        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            metrics = locals_["info"].get("metrics") if locals_["done"] else None
            if metrics is not None:
                self._episode_metrics.append(metrics)

        def _on_step(self) -> bool:
            evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            self._episode_metrics = []
            best_before = self.best_mean_reward
            partial = self.log_path + ".npz"
            try:
                go_on = super()._on_step()
                if evaluating:
                    # SB3 wrote the history to a temporary file: it replaces the old one whole
                    with open(partial, "rb+") as fh:
                        os.fsync(fh.fileno())
                    os.replace(partial, os.path.join(out, EVAL_FILE))
            except BaseException:  # a full disk, an interrupt: the old history stands, no partial file
                if os.path.exists(partial):
                    os.remove(partial)
                raise
            if evaluating and self.best_mean_reward > best_before:
                # the best model and its observation statistics, each replaced whole
                replace_file_whole(os.path.join(out, "best_model.zip"), self.model.save)
                vecnorm = self.model.get_vec_normalize_env()
                if vecnorm is not None:
                    replace_file_whole(os.path.join(out, "best_vecnormalize.pkl"), vecnorm.save)
                    # the same best model without pickle, what agent:PATH loads (agents/safe_agent.py)
                    from agents.safe_agent import save_safe_agent

                    save_safe_agent(out, self.model, vecnorm, which="best")
            if evaluating and self._episode_metrics:
                ms = self._episode_metrics
                means = {name: float(np.mean([m[key] for m in ms])) * scale for name, key, scale in (
                    ("contour_error_ave_um", "contour_error_ave", 1e3),
                    ("contour_error_max_um", "contour_error_max", 1e3),
                    ("contour_error_true_ave_um", "contour_error_true_ave", 1e3),
                    ("tracking_rms_um", "tracking_rms", 1e3), ("chatter_v_per_sample", "chatter", 1.0),
                    ("saturation_fraction", "saturation_fraction", 1.0))}
                for name, value in means.items():
                    self.logger.record(f"eval/{name}", value)
                self.last_metrics = means
                print(f"Eval num_timesteps={self.num_timesteps}: eps*_ave {means['contour_error_ave_um']:.3g} um "
                      f"(true {means['contour_error_true_ave_um']:.3g} um), "
                      f"eps*_max {means['contour_error_max_um']:.3g} um, "
                      f"tracking RMS {means['tracking_rms_um']:.3g} um, chatter {means['chatter_v_per_sample']:.3g} V/sample, "
                      f"saturation {100 * means['saturation_fraction']:.2g} %")
            return go_on

    callback = ContourEvalCallback(eval_env, n_eval_episodes=N_EVAL, eval_freq=max(eval_freq // n_envs, 1),
                                   best_model_save_path=None, log_path=os.path.join(out, "eval"), deterministic=True)
    callback.log_path = os.path.join(out, "eval", f"evaluations.{os.getpid()}.part")  # np.savez adds .npz
    callback._episode_metrics = []
    callback.last_metrics = None
    return callback


def stop_after(minutes: float) -> Any:
    """A callback that ends training once the wall-clock budget is spent (checked every step)."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    class StopAfter(BaseCallback):
        def _on_training_start(self) -> None:
            self.deadline = time.monotonic() + 60.0 * minutes

        def _on_step(self) -> bool:
            return time.monotonic() < self.deadline

    return StopAfter()


def stop_on_request(requested: List[int]) -> Any:
    """A callback that ends training at the next step once ``requested`` holds a signal (SIGINT or
    SIGTERM caught by `train`), so the run stops between steps and saves as at a normal end."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StopOnRequest(BaseCallback):
        def _on_step(self) -> bool:
            return not requested

    return StopOnRequest()


def status_callback(write_status: Callable[[], None], every: List[int]) -> Any:
    """A callback that writes status.json (``write_status``) after every step that ran an
    evaluation or a checkpoint (``every``: their periods in calls), placed after them."""
    from stable_baselines3.common.callbacks import BaseCallback

    class WriteStatus(BaseCallback):
        def _on_step(self) -> bool:
            if any(n > 0 and self.n_calls % n == 0 for n in every):
                write_status()
            return True

    return WriteStatus()
