"""`contour-gym train` never loses a user's files or a run's progress (issue 21): everything that
can fail is built before the disk is touched, the run folder follows the output-folder contract
(contour_gym.output_folder), an interrupted run (SIGKILL, SIGTERM, a damaged evaluation file)
resumes without replacing its best model by a worse one, a resume refuses options that would
change the run, and the envs train on the kwargs they take. Tiny runs: a small PPO, 2 stages,
64-step checkpoints and evaluations."""
import glob
import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY_PPO = 'algo = "ppo"\nn_steps = 32\nbatch_size = 64\nn_epochs = 1\n[policy_kwargs]\nnet_arch = [16, 16]\n'


@pytest.fixture
def tiny(tmp_path):
    """The keyword arguments of a tiny PPO run (a hyperparameter-only TOML of a small net)."""
    path = tmp_path / "tiny_ppo.toml"
    path.write_text(TINY_PPO)
    return dict(timesteps=128, n_envs=2, checkpoint_freq=64, eval_freq=64, progress_bar=False,
                env_kwargs={"revolutions": 0.2}, config=str(path))


def _snapshot(folder):
    """Every file under folder with its size and sha256."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(root, name)
            out[os.path.relpath(path, folder)] = hashlib.sha256(open(path, "rb").read()).hexdigest()
    return out


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_force_with_a_bad_hyperparameter_or_env_leaves_the_run_whole(tmp_path, tiny):
    """Finding 1: the model and both envs are built before anything is removed or written."""
    from agents.train import train

    out = str(tmp_path / "run")
    train("ppo", out=out, **tiny)
    before = _snapshot(out)
    bad = tmp_path / "bad.toml"
    bad.write_text('algo = "ppo"\nnot_a_param = 3\n')
    with pytest.raises(ValueError, match=r"bad.toml: 'not_a_param' is not a hyperparameter of ppo \(it takes "
                                         r"learning_rate, n_steps"):
        train("ppo", out=out, force=True, **dict(tiny, config=str(bad)))
    assert _snapshot(out) == before
    bad.write_text('algo = "ppo"\nn_steps = -4\n')  # a value the algorithm refuses: the key named
    with pytest.raises(ValueError, match=r"bad.toml: n_steps = -4 is refused by ppo"):
        train("ppo", out=out, force=True, **dict(tiny, config=str(bad)))
    assert _snapshot(out) == before
    with pytest.raises(ValueError, match="not one of the project's environments"):
        train("ppo", out=out, force=True, **dict(tiny, env_id="CartPole-v1", env_kwargs=None))
    with pytest.raises(ValueError, match="env argument 'foo'"):
        train("ppo", out=out, force=True, **dict(tiny, env_kwargs={"foo": 1}))
    assert _snapshot(out) == before
    fresh = str(tmp_path / "fresh")
    with pytest.raises(ValueError):
        train("ppo", out=fresh, **dict(tiny, config=str(bad)))
    assert not os.path.exists(fresh)


def test_the_run_folder_follows_the_output_folder_contract(tmp_path, tiny, monkeypatch):
    """Finding 2: the marker at creation; --force only over a folder contour-gym wrote (a user's
    folder holding a config.json is not a run); the current folder and a folder holding the
    configuration file are refused; a run of an earlier version (no marker) still resumes."""
    from agents.train import train
    from contour_gym.output_folder import MARKER, marker_of

    out = tmp_path / "run"
    first = train("ppo", out=str(out), **tiny)
    assert marker_of(str(out))["command"] == "train"
    users = tmp_path / "users"
    users.mkdir()
    (users / "config.json").write_text('{"mine": true}')
    (users / "thesis.tex").write_text("months of work")
    before = _snapshot(users)
    with pytest.raises(ValueError, match="not written by contour-gym"):
        train("ppo", out=str(users), force=True, **tiny)
    assert _snapshot(users) == before
    with pytest.raises(ValueError, match="already exists"):  # a standing folder, without --force
        train("ppo", out=str(users), **dict(tiny, config=None))
    assert _snapshot(users) == before
    monkeypatch.chdir(out)
    with pytest.raises(ValueError, match="current folder"):
        train("ppo", out=str(out), force=True, **tiny)
    monkeypatch.chdir(ROOT)
    with pytest.raises(ValueError, match="holds the input"):  # --out holding the configuration file read
        train("ppo", out=str(tmp_path), force=True, **tiny)
    # a run written before the marker existed: --force refuses it (saying so), --resume continues it
    os.remove(out / MARKER)
    with pytest.raises(ValueError, match="earlier version: --resume"):
        train("ppo", out=str(out), force=True, **tiny)
    resumed = train(resume=str(out), timesteps=first["num_timesteps"] + 64, progress_bar=False)
    assert resumed["num_timesteps"] >= first["num_timesteps"] + 64
    assert marker_of(str(out))["command"] == "train"  # now marked: --force may replace it
    replaced = train("ppo", out=str(out), force=True, seed=3, **tiny)
    assert replaced["seed"] == 3
    assert max(int(p.split("_")[-2]) for p in glob.glob(str(out / "checkpoints" / "rl_model_*_steps.zip"))) == \
        replaced["num_timesteps"]  # none of the old run's later checkpoints


def test_resume_refuses_options_that_would_change_the_run(tmp_path, tiny, capsys):
    """Finding 4: --algo, --n-envs, --env-kwargs, --env, --seed, the frequencies, --config and
    another --out are refused, named; --timesteps and --max-minutes are taken."""
    from agents.commands import main
    from agents.train import train

    out = str(tmp_path / "run")
    first = train("ppo", out=out, **tiny)
    before = _snapshot(out)
    for given, named in (({"algo": "sac"}, "--algo sac"), ({"n_envs": 4}, "--n-envs 4"),
                         ({"env_kwargs": {"revolutions": 0.5}}, '--env-kwargs {"revolutions": 0.5}'),
                         ({"env_id": "contour_gym/Circle-v1"}, "--env contour_gym/Circle-v1"),
                         ({"seed": 5}, "--seed 5"), ({"eval_freq": 32}, "--eval-freq 32"),
                         ({"checkpoint_freq": 32}, "--checkpoint-freq 32")):
        with pytest.raises(ValueError, match="would change the run") as info:
            train(resume=out, progress_bar=False, **given)
        assert named in str(info.value)
    with pytest.raises(ValueError, match="--config cannot be given"):
        train(resume=out, config=tiny["config"], progress_bar=False)
    with pytest.raises(ValueError, match="is another folder"):
        train(resume=out, out=str(tmp_path / "other"), progress_bar=False)
    with pytest.raises(ValueError, match="give one of them"):
        train(resume=out, force=True, progress_bar=False)
    assert main(["train", "--resume", out, "--n-envs", "4", "--algo", "sac", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--algo sac" in err and "--n-envs 4" in err
    assert _snapshot(out) == before
    # the same values as the run's are no change; a new target and a time limit are taken
    more = train("ppo", resume=out, n_envs=2, timesteps=first["num_timesteps"] + 64, max_minutes=5,
                 progress_bar=False)
    assert more["num_timesteps"] >= first["num_timesteps"] + 64


def _start(argv, env=None, **popen):
    env = dict(os.environ if env is None else env)
    env.setdefault("NUMBA_NUM_THREADS", "1")
    return subprocess.Popen([sys.executable, "-m", "contour_gym", "train", *argv], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


def _wait_for(predicate, proc, timeout=240):
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"training ended early ({proc.returncode}): {proc.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("training did not get going in time")
        time.sleep(0.2)


def _evaluations(out):
    try:
        with np.load(os.path.join(out, "eval", "evaluations.npz")) as data:
            return len(data["timesteps"])
    except Exception:
        return 0


def _long_run_argv(tiny, out):
    return ["--algo", "ppo", "--config", tiny["config"], "--timesteps", "1000000", "--n-envs", "2",
            "--checkpoint-freq", "64", "--eval-freq", "64", "--env-kwargs", '{"revolutions": 0.2}',
            "--no-progress", "--out", out]


def test_a_resume_after_sigkill_keeps_the_best_model_the_history_and_the_minutes(tmp_path, tiny, capsys):
    """Finding 3: status.json is current at every evaluation and checkpoint; the best reward and
    the history come from eval/evaluations.npz, so a resume never takes a worse model as the
    best; a damaged evaluations.npz is set aside and the history rebuilt from status.json."""
    from agents.train import train

    out = str(tmp_path / "run")
    proc = _start(_long_run_argv(tiny, out))
    _wait_for(lambda: _evaluations(out) >= 2 and os.path.isfile(os.path.join(out, "status.json"))
              and len(glob.glob(os.path.join(out, "checkpoints", "rl_model_vecnormalize_*"))) >= 1, proc)
    proc.kill()  # SIGKILL: nothing of the process's own runs
    proc.communicate()
    killed = json.load(open(os.path.join(out, "status.json")))
    assert killed["finished"] is None and killed["train_minutes"] > 0 and killed["best_mean_reward"] is not None
    assert len(killed["evaluations"]["timesteps"]) >= 1
    with np.load(os.path.join(out, "eval", "evaluations.npz")) as data:
        timesteps, results, lengths = data["timesteps"], data["results"], data["ep_lengths"]
    assert max(np.mean(results, axis=1)) >= killed["best_mean_reward"]
    # the run's recorded best, unbeatable: without it (as on main, where status.json was written only at
    # a normal exit) the resume's first evaluation would print "New best" and replace best_model.zip
    results = results.copy()
    results[0] = 1e9
    np.savez(os.path.join(out, "eval", "evaluations.npz"), timesteps=timesteps, results=results, ep_lengths=lengths)
    os.remove(os.path.join(out, "status.json"))
    best = (_sha(os.path.join(out, "best_model.zip")), _sha(os.path.join(out, "best_vecnormalize.pkl")))
    steps = int(np.max(timesteps))
    resumed = train(resume=out, timesteps=steps + 128, progress_bar=False)
    assert resumed["best_mean_reward"] == 1e9
    assert (_sha(os.path.join(out, "best_model.zip")), _sha(os.path.join(out, "best_vecnormalize.pkl"))) == best
    with np.load(os.path.join(out, "eval", "evaluations.npz")) as data:
        assert list(data["timesteps"][:len(timesteps)]) == list(timesteps) and len(data["timesteps"]) > len(timesteps)
    history = json.load(open(os.path.join(out, "status.json")))["evaluations"]
    # a truncated evaluation file is set aside and the history rebuilt from status.json
    path = os.path.join(out, "eval", "evaluations.npz")
    with open(path, "r+b") as fh:
        fh.truncate(os.path.getsize(path) // 2)
    capsys.readouterr()
    again = train(resume=out, timesteps=resumed["num_timesteps"] + 64, progress_bar=False)
    assert "cannot be read" in capsys.readouterr().err and glob.glob(path + ".damaged-*")
    assert again["best_mean_reward"] == 1e9  # the best, from status.json
    with np.load(path) as data:
        assert list(data["timesteps"][:len(history["timesteps"])]) == history["timesteps"]
    # the minutes of every part of the run add up
    assert again["train_minutes"] > resumed["train_minutes"]


def _children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(p) for p in fh.read().split()]
    except OSError:
        return []


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_sigterm_stops_the_kernel_threads_child_cleanly_and_a_second_writer_is_refused(tmp_path, tiny):
    """Findings 5 and 2: `train --kernel-threads 1` (this environment's numba has 2 threads, so the
    training runs in a child) passes SIGTERM on; the child stops with a checkpoint and status.json,
    no process remains, and the run resumes. While it trains, another `train` or `train --resume`
    on the folder is refused, naming the first."""
    from agents.train import train

    out = str(tmp_path / "run")
    proc = _start(_long_run_argv(tiny, out) + ["--kernel-threads", "1"], env=dict(os.environ, NUMBA_NUM_THREADS="2"))
    _wait_for(lambda: len(glob.glob(os.path.join(out, "checkpoints", "rl_model_vecnormalize_*"))) >= 1, proc)
    child = _children(proc.pid)
    assert len(child) == 1, "the training runs in one child"
    with pytest.raises(ValueError, match=r"is being written by train \(process \d+"):
        train(resume=out, progress_bar=False)
    with pytest.raises(ValueError, match=r"is being written by train \(process \d+"):
        train("ppo", out=out, force=True, **tiny)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert "stopped by SIGTERM" in err
    deadline = time.monotonic() + 10
    while _alive(child[0]) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(child[0]), "the child still trains"
    status = json.load(open(os.path.join(out, "status.json")))
    assert status["stopped_by"] == "SIGTERM" and status["finished"]
    steps = status["num_timesteps"]
    assert os.path.isfile(os.path.join(out, "checkpoints", f"rl_model_{steps}_steps.zip"))
    assert os.path.isfile(os.path.join(out, "checkpoints", f"rl_model_vecnormalize_{steps}_steps.pkl"))
    resumed = train(resume=out, timesteps=steps + 64, progress_bar=False)
    assert resumed["resumed_from_steps"] == steps and resumed["stopped_by"] == "target"


def test_the_validation_env_drops_the_scenario_kwargs():
    from agents.models import validation_env_kwargs

    kwargs = {"gcode": "x.nc", "pass_index": 1, "blend_tolerance": 0.02, "feedrate_override": 0.5,
              "toolpath_share": 0.3, "revolutions": 0.2, "plant": "lab", "controller": {"gamma": 4.0},
              "tuned_gains": ["gamma"], "decision_period": 0.02, "program_preview": True}
    assert validation_env_kwargs(kwargs) == {"controller": {"gamma": 4.0}, "tuned_gains": ["gamma"],
                                             "decision_period": 0.02, "program_preview": True, "plant": "bench"}
    assert validation_env_kwargs(None) == {"plant": "bench"}


@pytest.mark.parametrize("env_id, env_kwargs", [
    ("contour_gym/Toolpath-v0", {"gcode": os.path.join(ROOT, "contour_gym", "shipped", "toolpaths", "slot.nc")}),
    ("contour_gym/Randomized-v2", {"toolpath_share": 0.5}),
])
def test_training_on_a_program_or_program_share_trains_and_evaluates(tmp_path, tiny, env_id, env_kwargs):
    """Finding 6: the validation env gets the task kwargs, not the scenario's."""
    from agents.train import train

    out = str(tmp_path / "run")
    summary = train("ppo", out=out, **dict(tiny, env_id=env_id, env_kwargs=env_kwargs))
    assert summary["env_kwargs"] == env_kwargs and summary["best_mean_reward"] is not None
    assert len(summary["last_evaluation"]) and summary["stopped_by"] == "target"


def test_a_full_disk_leaves_a_run_that_resumes(tmp_path, tiny):
    """Finding 3 (a full disk): the run stops with an OSError; status.json and the evaluation
    history stand whole, no temporary file is left, and with room again the run resumes."""
    from agents.train import train

    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (not root)")
    try:
        out = str(disk / "run")
        with pytest.raises(OSError):
            train("ppo", out=out, **dict(tiny, timesteps=100_000))
        status = json.load(open(os.path.join(out, "status.json")))
        assert status["num_timesteps"] > 0 and status["finished"] is None
        assert not glob.glob(os.path.join(out, "**", "*.part*"), recursive=True)
        with np.load(os.path.join(out, "eval", "evaluations.npz")) as data:
            assert len(data["timesteps"]) == len(status["evaluations"]["timesteps"])
        subprocess.run(["mount", "-o", "remount,size=64m", str(disk)], check=True)
        resumed = train(resume=out, timesteps=status["num_timesteps"] + 64, progress_bar=False)
        assert resumed["stopped_by"] == "target" and resumed["best_mean_reward"] >= status["best_mean_reward"]
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
