"""The callbacks of a training run: the validation-suite evaluation (with the contour metrics a
control engineer reads), the observation statistics saved with each new best model, the
evaluation history carried over a resume, and the wall-clock limit."""
import os
from typing import Any, Dict

import numpy as np

from contour_gym.envs.suites import validation_cases

#: one evaluation episode per case of the validation suite
N_EVAL = len(validation_cases())


def restore_eval_history(callback: Any, run_dir: str, status: Dict[str, Any]) -> None:
    """Give a new EvalCallback the run's earlier evaluations and best reward, so a resume neither
    forgets them (evaluations.npz is rewritten whole) nor saves a worse model as the best."""
    path = os.path.join(run_dir, "eval", "evaluations.npz")
    if os.path.isfile(path):
        data = np.load(path)
        callback.evaluations_timesteps = [int(x) for x in data["timesteps"]]
        callback.evaluations_results = [list(r) for r in data["results"]]
        callback.evaluations_length = [list(r) for r in data["ep_lengths"]]
    if status.get("best_mean_reward") is not None:
        callback.best_mean_reward = float(status["best_mean_reward"])


def save_best_statistics(out: str) -> Any:
    """A callback for EvalCallback's new best: the observation statistics that go with best_model.zip."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveStatistics(BaseCallback):
        def _on_step(self) -> bool:
            vecnorm = self.model.get_vec_normalize_env()
            if vecnorm is not None:
                vecnorm.save(os.path.join(out, "best_vecnormalize.pkl"))
                from agents.safe_agent import save_safe_agent
                save_safe_agent(out, self.model, vecnorm, which="best")
            return True

    return SaveStatistics()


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
            go_on = super()._on_step()
            if evaluating and self._episode_metrics:
                ms = self._episode_metrics
                means = {name: float(np.mean([m[key] for m in ms])) * scale for name, key, scale in (
                    ("contour_error_ave_um", "contour_error_ave", 1e3),
                    ("contour_error_max_um", "contour_error_max", 1e3),
                    ("contour_error_true_ave_um", "contour_error_true_ave", 1e3),
                    ("tracking_rms_um", "tracking_rms", 1e3), ("chatter_v", "chatter", 1.0),
                    ("saturation_fraction", "saturation_fraction", 1.0))}
                for name, value in means.items():
                    self.logger.record(f"eval/{name}", value)
                self.last_metrics = means
                print(f"Eval num_timesteps={self.num_timesteps}: eps*_ave {means['contour_error_ave_um']:.3g} um "
                      f"(true {means['contour_error_true_ave_um']:.3g} um), "
                      f"eps*_max {means['contour_error_max_um']:.3g} um, "
                      f"tracking RMS {means['tracking_rms_um']:.3g} um, chatter {means['chatter_v']:.3g} V, "
                      f"saturation {100 * means['saturation_fraction']:.2g} %")
            return go_on

    callback = ContourEvalCallback(eval_env, n_eval_episodes=N_EVAL, eval_freq=max(eval_freq // n_envs, 1),
                                   best_model_save_path=out, log_path=os.path.join(out, "eval"), deterministic=True,
                                   callback_on_new_best=save_best_statistics(out))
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
