"""Train stable-baselines3 agents on the native vector env (`contour-gym train`), and load a
trained agent back.

An interrupted run resumes from its newest readable checkpoint (`--resume DIR`), so at most one
checkpoint interval of work is lost; its configuration is never rewritten, its step target is
kept unless a new one is given, and its evaluation history and best reward carry on. A folder
that already holds a run is refused unless ``resume`` or ``force`` says what to do with it,
and every argument (the env and its kwargs included) is checked before anything is written.
What a run folder holds: agents/run_folder.py. The .zip and .pkl files are pickles that can run
code when loaded: load only your own.

The parts, one idea each: agents/configs.py (training configurations and hyperparameter files),
agents/models.py (the SB3 algorithms and the env they train on), agents/run_folder.py (a run's
files, checkpoints and record), agents/callbacks.py (evaluation, best-model statistics, time
limit). Their public names used by baselines, benchmarks and tests are re-exported here.
"""
import contextlib
import datetime
import json
import os
import shlex
import shutil
import socket
import sys
import time
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from agents.callbacks import (
    N_EVAL,
    evaluation_callback,
    restore_eval_history,
    status_callback,
    stop_after,
    stop_on_request,
)
from agents.configs import CONFIGS_DIR, HYPERPARAMS_DIR, OPTIONS, load_hyperparams, resolve_config
from agents.history import check_history
from agents.models import ALGOS, ON_POLICY, build_model, check_env_id, make_vec_env, model_class, validation_env_kwargs
from agents.run_folder import (
    RUN_DIRS,
    RUN_FILES,
    checkpoints,
    git_commit,
    kernel_threads,
    load_checkpoint,
    run_artefacts,
    save_checkpoint,
    versions,
)
from contour_gym.envs.options import evaluation_task
from contour_gym.sim.metrics import upgrade_report_keys
from contour_gym.output_folder import (
    check_out_dir,
    claimed_out_dir,
    marker_of,
    out_dir_lock,
    write_file_whole,
    write_marker,
)

__all__ = ["train", "load_agent", "make_vec_env", "load_hyperparams", "versions", "run_artefacts", "build_model",
           "ALGOS", "CONFIGS_DIR", "HYPERPARAMS_DIR", "N_EVAL", "RUN_FILES", "RUN_DIRS"]

# the old private names (contour_gym/bench_training.py imports _build_model until it moves to agents/)
_build_model = build_model
_model_class = model_class
_checkpoints = checkpoints


def _default_command(config_record: Optional[Dict[str, Any]], summary: Dict[str, Any], out: str) -> str:
    """The command line that trains this run, for a run started from Python (not the command line)."""
    s = summary
    if config_record is None:
        window = f"--history {s['history']} " if s.get("history") is not None else ""
        return (f"contour-gym train --algo {s['algo']} --env {s['env_id']} {window}--timesteps {s['timesteps']} "
                f"--seed {s['seed']} --n-envs {s['n_envs']} --out {out}")
    words = ["contour-gym", "train", "--config", config_record["name"], "--seed", str(s["seed"])]
    overridden = [k for k in config_record["overrides"] if not k.startswith("env_kwargs.")]
    for key in overridden:
        words += [OPTIONS[key], f"{s[key]:g}" if isinstance(s[key], float) else str(s[key])]
    changed = [k.split(".", 1)[1] for k in config_record["overrides"] if k.startswith("env_kwargs.")]
    if changed:
        words += ["--env-kwargs", json.dumps({k: s["env_kwargs"][k] for k in changed})]
    return shlex.join(words + ["--out", out])


#: what a resume keeps from config.json: the option of each, refused when it would change the run
#: (checkpoint_freq and eval_freq too: config.json records them once, and the resumed callbacks run them)
RESUME_FIXED = {"algo": "--algo", "env_id": "--env", "history": "--history", "n_envs": "--n-envs",
                "env_kwargs": "--env-kwargs",
                "seed": "--seed", "checkpoint_freq": "--checkpoint-freq", "eval_freq": "--eval-freq"}


def _set_aside(path: str, exc: Exception) -> str:
    """Rename a damaged file beside itself; the message saying so."""
    aside = f"{path}.damaged-{int(time.time())}"
    os.replace(path, aside)
    return f"{path} cannot be read ({type(exc).__name__}: {exc}); set aside as {os.path.basename(aside)}"


def _check_resume(resume: str, given: Dict[str, Any], out: Optional[str], config: Optional[str],
                  force: bool) -> Dict[str, Any]:
    """The saved configuration of the run to resume, after refusing what would change it."""
    if force:
        raise ValueError(f"--resume {resume} continues a run and --force replaces one: give one of them")
    if config is not None:
        raise ValueError(f"--resume {resume}: --config cannot be given; a resume runs the run's own configuration "
                         "(its config.json)")
    if out is not None and os.path.realpath(out) != os.path.realpath(resume):
        raise ValueError(f"--resume {resume}: --out {out} is another folder; a resume writes into the run it continues")
    cfg_path = os.path.join(resume, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"resume = {resume!r} holds no config.json: not a `contour-gym train` run folder")
    try:
        with open(cfg_path) as fh:
            saved = json.load(fh)
        [saved[k] for k in ("algo", "env_id", "seed", "n_envs", "hyperparams", "timesteps", "checkpoint_freq",
                            "eval_freq")]
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"resume = {resume!r}: {cfg_path} is not a run's configuration ({type(exc).__name__}: "
                         f"{exc})") from None
    changed = []
    for key, option in RESUME_FIXED.items():
        value = given.get(key)
        if value is None:
            continue
        ours = json.loads(json.dumps(value)) if key == "env_kwargs" else value
        if key == "env_kwargs" and not ours and not saved.get(key):
            continue
        if key == "history" and check_history(value) == check_history(saved.get(key)):
            continue  # 1 is no window, as a run without the key
        if ours != saved.get(key):
            changed.append(f"{option} {json.dumps(value) if key == 'env_kwargs' else value} "
                           f"(the run's: {json.dumps(saved.get(key))})")
    if changed:
        raise ValueError(f"--resume {resume}: {'; '.join(changed)} would change the run, whose configuration "
                         "config.json keeps; a resume takes --timesteps (a new step target) and --max-minutes "
                         "(this session's time limit) only; start another run for another configuration")
    if not checkpoints(resume):
        raise ValueError(f"resume = {resume!r}: the run has no checkpoint yet, so there is nothing to resume; "
                         "start it anew with --force")
    if not os.access(resume, os.W_OK | os.X_OK):
        raise ValueError(f"--resume {resume}: the run folder cannot be written")
    return saved


def _check_new_out(out: str, force: bool, inputs: Sequence[Optional[str]]) -> str:
    """The new run's folder, checked as the output-folder contract says (contour_gym.output_folder)."""
    standing = run_artefacts(out) if os.path.isdir(out) else []
    a_run = marker_of(out) is not None or {"config.json", "checkpoints"} <= set(standing)
    if a_run and not force:
        raise ValueError(f"out = {out!r} already holds a run ({', '.join(standing)}): continue it with "
                         f"--resume {out}, or replace it with --force")
    try:
        return check_out_dir(out, force, "--out", inputs, make_parents=True)
    except ValueError as exc:
        if force and "config.json" in standing and marker_of(out) is None:
            raise ValueError(f"{exc} (a run of an earlier version: --resume {out} continues it)") from None
        raise


def _probe_lock(out: str, command: str, option: str) -> None:
    """Refuse at once, naming it, when another process writes the folder (before anything is built)."""
    if os.path.isdir(out):
        with out_dir_lock(out, command, option):
            pass


@contextlib.contextmanager
def _stop_on_signals(requested: List[int]) -> Iterator[None]:
    """SIGINT and SIGTERM ask the run to stop at the next step (with a checkpoint and status.json,
    as at a normal end); a second one stops at once."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def ask(signum: int, frame: Any) -> None:
        if requested:
            raise KeyboardInterrupt
        requested.append(signum)
        print(f"contour-gym train: {signal.Signals(signum).name}: stopping after this step, with a checkpoint and "
              "status.json (again to stop at once)", file=sys.stderr, flush=True)

    old = {sig: signal.signal(sig, ask) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def train(algo: Optional[str] = None, env_id: Optional[str] = None, timesteps: Optional[int] = None,
          seed: Optional[int] = None, n_envs: Optional[int] = None, out: Optional[str] = None,
          config: Optional[str] = None, resume: Optional[str] = None, checkpoint_freq: Optional[int] = None,
          eval_freq: Optional[int] = None, progress_bar: bool = True, env_kwargs: Optional[Dict] = None,
          max_minutes: Optional[float] = None, force: bool = False,
          command_line: Optional[str] = None, history: Optional[int] = None) -> Dict[str, Any]:
    """Train (or resume) one agent; returns the run's configuration and status (config.json,
    status.json). ``timesteps`` defaults to 100,000 for a new run and to the saved target on a
    resume; ``seed`` to 0; ``out`` to runs/ppo; ``force`` replaces a run that contour-gym wrote in
    ``out`` (one holding its marker file).

    ``config``: a named training configuration (a name in agents/configs/, or a path to a TOML
    file of that form), whose values the arguments given here (not None) override, or a
    hyperparameter-only TOML file (agents/hyperparams/ALGO.toml's form); agents/configs.py
    describes both. Without a file, or for what it leaves out: algo ppo on
    contour_gym/Randomized-v1, 8 envs, checkpoints and evaluations every 20,000 steps, no time
    limit (agents.configs.DEFAULTS). A resume takes all of these from the run's config.json and
    refuses an argument that would change them (``algo``, ``env_id``, ``n_envs``, ``env_kwargs``,
    ``seed``, ``checkpoint_freq``, ``eval_freq``, ``history`` other than the saved, ``config``, another
    ``out``); it takes ``timesteps`` (a new target) and ``max_minutes`` (this session's limit).

    ``history`` K > 1: the agent sees the window of its last K observations (agents/history.py),
    in training, in the validation evaluations and in `evaluate` (config.json records it).

    Everything that can fail (the arguments, the folder's checks, the env, the validation env, the
    model or the checkpoint) is done before the disk is touched; then the folder is locked against
    other writers for the whole run. SIGINT and SIGTERM stop the run after the current step with
    a checkpoint and status.json (``stopped_by`` names the signal)."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    status: Dict[str, Any] = {}
    notes: List[str] = []
    config_record = None
    if resume:
        saved = _check_resume(resume, {"algo": algo, "env_id": env_id, "history": history, "n_envs": n_envs,
                                       "env_kwargs": env_kwargs, "seed": seed, "checkpoint_freq": checkpoint_freq, "eval_freq": eval_freq},
                              out, config, force)
        out = os.path.abspath(resume)
        _probe_lock(out, "train --resume", "--resume")
        algo, env_id, seed, n_envs = saved["algo"], saved["env_id"], saved["seed"], saved["n_envs"]
        hp, env_kwargs, history = saved["hyperparams"], saved.get("env_kwargs"), saved.get("history")
        hp_source = os.path.join(out, "config.json")
        timesteps = saved["timesteps"] if timesteps is None else timesteps
        checkpoint_freq, eval_freq = saved["checkpoint_freq"], saved["eval_freq"]
        status_path = os.path.join(out, "status.json")
        if os.path.isfile(status_path):
            try:
                with open(status_path) as fh:
                    status = json.load(fh)
                if not isinstance(status, dict):
                    raise ValueError("not a JSON object")
            except ValueError as exc:
                status = {}
                notes.append(_set_aside(status_path, exc))
        if status.get("finished") and status.get("num_timesteps", 0) >= timesteps:  # the target reached
            return dict(saved, timesteps=timesteps, **{k: v for k, v in status.items() if k != "timesteps"})
    else:
        values, config_record = resolve_config(config, {
            "algo": algo, "env_id": env_id, "history": history, "env_kwargs": env_kwargs, "n_envs": n_envs,
            "timesteps": timesteps,
            "max_minutes": max_minutes, "checkpoint_freq": checkpoint_freq, "eval_freq": eval_freq})
        algo, env_id, env_kwargs, hp = values["algo"], values["env_id"], values["env_kwargs"], values["hyperparams"]
        history = values["history"]
        hp_source = values["hyperparams_file"]
        n_envs, max_minutes = values["n_envs"], values["max_minutes"]
        checkpoint_freq, eval_freq = values["checkpoint_freq"], values["eval_freq"]
        timesteps = 100_000 if values["timesteps"] is None else values["timesteps"]
        seed = 0 if seed is None else seed
        out = "runs/ppo" if out is None else out
        gcode = (env_kwargs or {}).get("gcode")
        inputs = [values["config_path"], gcode if isinstance(gcode, str) and os.path.exists(gcode) else None]
        out = _check_new_out(out, force, inputs)
        _probe_lock(out, "train", "--out")
    for name, value in (("timesteps", timesteps), ("n_envs", n_envs), ("checkpoint_freq", checkpoint_freq),
                        ("eval_freq", eval_freq), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (0 if name == "seed" else 1):
            raise ValueError(f"{name} = {value!r} must be an integer >= {0 if name == 'seed' else 1}")
    if max_minutes is not None and not (isinstance(max_minutes, (int, float)) and 0 < max_minutes < 1e6):
        raise ValueError(f"max_minutes = {max_minutes!r} must be a number in (0, 1e6)")
    check_env_id(env_id)
    window = check_history(history)
    # build everything that can fail before writing anything: the envs (a bad env kwarg), the
    # model (a bad hyperparameter) or the checkpoint; the folder is untouched until all stand
    env = make_vec_env(env_id, n_envs, seed, env_kwargs, history=window)
    # the evaluation runs the training's controller, gains, reward and decision period (everything
    # but the scenario), so its best model is the best by the objective trained on; the validation
    # suite chooses the best model, the test suite (heldout) stays unseen until evaluate
    # (the task as the id registers it under env_kwargs: an MDP v2 or family id's own mdp and decision
    # period; a family's task is validated on its own validation suite)
    eval_id, task_kwargs, eval_suite = evaluation_task(env_id, env_kwargs)
    eval_env = make_vec_env(eval_id, N_EVAL, 10_000 + seed, validation_env_kwargs(task_kwargs),
                            suite=eval_suite, history=window)
    # episode returns and lengths for TensorBoard (rollout/ep_rew_mean) and the evaluation
    env = VecMonitor(env)
    eval_env = VecMonitor(eval_env)
    tb_dir = os.path.join(out, "tb")
    done_steps = 0
    if resume:
        model, env, done_steps = load_checkpoint(algo, out, env, tb_dir)
    else:
        env = VecNormalize(env, norm_obs=True, norm_reward=True, gamma=hp.get("gamma", 0.99))
        model = build_model(algo, env, hp, seed, tb_dir, source=hp_source)
    eval_env = VecNormalize(eval_env, training=False, norm_obs=True, norm_reward=False)

    summary = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "seed": seed, "n_envs": n_envs,
               "hyperparams": hp, "env_kwargs": env_kwargs, "checkpoint_freq": checkpoint_freq,
               "eval_freq": eval_freq, "max_minutes": max_minutes}
    if history is not None:  # a run without a window keeps config.json as before the key existed
        summary["history"] = history
    if config_record is not None:
        summary["config_file"] = config_record
    requested: List[int] = []
    claim = (out_dir_lock(out, "train --resume", "--resume") if resume
             else claimed_out_dir(out, force, "train", "--out", inputs, make_parents=True))
    with claim, _stop_on_signals(requested):
        if resume:
            summary = dict(saved, timesteps=timesteps)
            if marker_of(out) is None:  # a run of an earlier version: now marked as contour-gym's
                write_marker(out, "train")
        else:
            if os.path.exists(out):  # --force over a folder contour-gym wrote (checked under the lock)
                shutil.rmtree(out)
            summary.update({
                "versions": versions(),
                "command": command_line or _default_command(config_record, summary, out),
                "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "host": socket.gethostname(), "git_commit": git_commit(),
                "kernel_threads": kernel_threads()})
            os.makedirs(os.path.join(out, "checkpoints"))
            write_marker(out, "train")
            write_file_whole(os.path.join(out, "config.json"), json.dumps(summary, indent=1))

        extra = [stop_after(max_minutes)] if max_minutes else []
        evaluation = evaluation_callback(eval_env, n_envs, eval_freq, out)
        if resume:
            notes += restore_eval_history(evaluation, out, status)
            last = status.get("last_evaluation")
            # a run begun before chatter was named per sample says chatter_v: read it by its present name
            evaluation.last_metrics = upgrade_report_keys(last) if last else last
        for note in notes:
            print(f"contour-gym train: {note}", file=sys.stderr)
        prior_minutes = float(status.get("train_minutes") or 0.0)
        started = time.perf_counter()

        def write_status(**end: Any) -> Dict[str, Any]:
            best = evaluation.best_mean_reward
            now = {"num_timesteps": int(model.num_timesteps), "timesteps_target": int(timesteps),
                   "resumed_from_steps": int(done_steps), "last_evaluation": evaluation.last_metrics,
                   "best_mean_reward": None if not np.isfinite(best) else float(best),
                   # wall time of learn() over this run and the runs it resumed (the training budget)
                   "train_minutes": prior_minutes + (time.perf_counter() - started) / 60.0,
                   "finished": None, "stopped_by": None,
                   "evaluations": {"timesteps": [int(t) for t in evaluation.evaluations_timesteps],
                                   "results": [[float(x) for x in r] for r in evaluation.evaluations_results],
                                   "ep_lengths": [[int(x) for x in r] for r in evaluation.evaluations_length]}}
            now.update(end)
            write_file_whole(os.path.join(out, "status.json"), json.dumps(now, indent=1))
            return now

        save_every = max(checkpoint_freq // n_envs, 1)
        callbacks = CallbackList([stop_on_request(requested)] + extra + [
            CheckpointCallback(save_freq=save_every, save_path=os.path.join(out, "checkpoints"),
                               save_replay_buffer=algo not in ON_POLICY, save_vecnormalize=True),
            evaluation,
            status_callback(write_status, [save_every, evaluation.eval_freq]),
        ])
        remaining = max(timesteps - model.num_timesteps, 0)
        model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress_bar,
                    reset_num_timesteps=not resume, tb_log_name=algo)
        save_checkpoint(model, out)  # where a resume goes on from, whatever stopped the run
        model.save(os.path.join(out, "model"))
        env.save(os.path.join(out, "vecnormalize.pkl"))
        from agents.safe_agent import save_safe_agent

        save_safe_agent(out, model, model.get_vec_normalize_env(), which="final")
        import signal

        stopped_by = (signal.Signals(requested[0]).name if requested
                      else "target" if model.num_timesteps >= timesteps else "max_minutes")
        status = write_status(finished=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                              stopped_by=stopped_by)
    env.close()
    eval_env.close()
    del status["evaluations"]  # in status.json and eval/evaluations.npz; the summary stays short
    return dict(summary, **status)


def load_agent(run_dir: str, which: str = "best", allow_pickle: bool = False) -> Tuple[Any, Any, Dict[str, Any]]:
    """(model, observation normaliser, config) of a run folder; ``which`` best or final (the
    final model when the best was never saved).

    By default from the safe files (agents/safe_agent.py: the policy's weights through
    torch.load(weights_only=True), its classes from an allow-list, the statistics through
    np.load(allow_pickle=False)), so loading someone else's folder runs none of its code; the
    model is then the rebuilt SB3 policy (its ``predict`` is the model's). ``allow_pickle``: SB3's
    model.zip and VecNormalize's .pkl instead, pickles that run any code planted in them: only
    for your own runs."""
    from agents import safe_agent

    if which not in ("best", "final"):
        raise ValueError(f"which = {which!r} must be best or final")
    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"agent folder {run_dir!r} has no config.json (not a `contour-gym train` run)")
    try:
        with open(cfg_path) as fh:
            config = json.load(fh)
    except ValueError as exc:
        raise ValueError(f"{cfg_path}: not readable JSON ({exc})") from None
    if not isinstance(config, dict) or config.get("algo") not in ALGOS:
        raise ValueError(f"{cfg_path}: algo must be one of {', '.join(ALGOS)}")
    if not allow_pickle:
        chosen = which
        if which == "best" and not safe_agent.safe_files_present(run_dir, "best"):
            chosen = "final"  # no best model saved (no evaluation ran): the final one, as the pickle path does
        if not safe_agent.safe_files_present(run_dir, chosen):
            pickles = [n for w in ("best", "final") for n in safe_agent.PICKLE_FILES[w]
                       if os.path.isfile(os.path.join(run_dir, n))]
            if pickles:
                raise ValueError(safe_agent.pickle_only_message(run_dir))
            raise ValueError(f"agent folder {run_dir!r} holds no agent: none of "
                             f"{', '.join(safe_agent.SAFE_FILES['best'] + safe_agent.SAFE_FILES['final'])}")
        policy, normalizer = safe_agent.load_safe_agent(run_dir, chosen)
        return policy, normalizer, config
    chosen = "best" if which == "best" and os.path.isfile(os.path.join(run_dir, "best_model.zip")) else "final"
    model_name, stats_name = safe_agent.PICKLE_FILES[chosen]
    if not os.path.isfile(os.path.join(run_dir, model_name)):
        raise ValueError(f"agent folder {run_dir!r} holds no model.zip")
    # every run trains behind VecNormalize: without its statistics the policy would see raw observations
    if not os.path.isfile(os.path.join(run_dir, stats_name)):
        raise ValueError(f"agent folder {run_dir!r} has {model_name} but not "
                         f"{stats_name}, the observation statistics it was trained with")
    model, normalizer = safe_agent.load_pickled(run_dir, chosen, config["algo"])
    return model, normalizer, config
