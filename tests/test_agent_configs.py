"""Named training configurations (agents/configs/NAME.toml) against the runs they reproduce, and
the `train` command that trains them (agents.commands, on a fresh parser)."""
import glob
import hashlib
import json
import os
import re
import shlex

import pytest

from agents import commands as agents_commands
from agents.configs import CONFIGS_DIR, HYPERPARAMS_DIR, config_names, load_config, load_hyperparams, resolve_config

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
RESULTS = os.path.join(ROOT, "benchmarks", "results")
SHIPPED_CONFIG = os.path.join(ROOT, "contour_gym", "shipped", "agent", "config.json")
#: the configurations of the reported rounds (the results' folder names without the seed)
ROUND_CONFIGS = {"preset2_ppo", "preset_ppo", "line_sac", "line_ppo", "vc_ppo", "respre_ppo", "bpv_ppo",
                 "resprel_ppo", "res_ppo", "res_sac", "cen_ppo", "cen_sac"}
BUDGET = ("n_envs", "timesteps", "max_minutes", "checkpoint_freq", "eval_freq")
#: recorded runs whose budget differs from their configuration's file by an option given with it
#: (the file's header says so)
BUDGET_OVERRIDES = {"probes/cen3_ppo_s1": {"max_minutes": 20.0}}
#: runs whose config.json records a key SB3 wrote into the policy_kwargs it was given (SAC's
#: use_sde = False), before agents.models built from a copy: the key is checked and set aside
SB3_WROTE_USE_SDE = {f"runs/machining_sac_s{i}" for i in range(1, 6)}
#: configurations written before any run of theirs is recorded (issue 25's agents with memory);
#: each leaves this set when its first run's summary.json lands under benchmarks/results
NOT_YET_TRAINED: set = set()
#: issue 25's four configurations (trained in round 10)
MACHINING_CONFIGS = ("machining_ppo", "machining_ppo_hist", "machining_rppo", "machining_sac")


def _json(path):
    with open(path) as fh:
        return json.load(fh)


def _sha256(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def recorded_runs():
    """(where, the name of its configuration, its recorded config) of every run summary under
    benchmarks/results and of the shipped agent. A run names its configuration in config.json's
    config_file (runs trained with --config NAME); the recorded rounds, trained before, by their
    folder: the run's name without its seed suffix, probe_ before a probe's."""
    found = []
    for path in sorted(glob.glob(os.path.join(RESULTS, "**", "summary.json"), recursive=True)):
        config = _json(path)["config"]
        where = os.path.relpath(os.path.dirname(path), RESULTS).replace(os.sep, "/")
        name = re.sub(r"_s\d+$", "", where.rsplit("/", 1)[-1])
        if where.startswith("probes/"):
            name = "probe_" + name
        found.append((where, (config.get("config_file") or {}).get("name", name), config))
    shipped = _json(SHIPPED_CONFIG)
    found.append(("contour_gym/shipped/agent (preset2_ppo_s1)",
                  (shipped.get("config_file") or {}).get("name", "preset2_ppo"), shipped))
    return found


RUNS = recorded_runs()


def test_the_recorded_runs_are_found():
    assert len(RUNS) > 100
    assert ROUND_CONFIGS <= {name for _, name, _ in RUNS}


@pytest.mark.parametrize("where, name, recorded", RUNS, ids=[r[0] for r in RUNS])
def test_each_recorded_run_is_its_named_configuration(where, name, recorded):
    """The independent truth is the recorded run: its named file, resolved with no option given,
    is exactly the run's algo, env id, hyperparameters and env kwargs, and its budget."""
    assert os.path.isfile(os.path.join(CONFIGS_DIR, f"{name}.toml")), f"{where}: no agents/configs/{name}.toml"
    values, record = resolve_config(name, {})
    assert record["name"] == name and record["overrides"] == []
    if where in SB3_WROTE_USE_SDE:
        recorded = json.loads(json.dumps(recorded))
        assert recorded["hyperparams"]["policy_kwargs"].pop("use_sde") is False, where
    assert values["history"] == recorded.get("history"), f"{where}: history"  # both None without a window
    for key in ("algo", "env_id", "hyperparams", "env_kwargs"):
        assert values[key] == recorded[key], f"{where}: {key}"
        assert json.dumps(values[key], sort_keys=True) == json.dumps(recorded[key], sort_keys=True)  # 1 != 1.0 too
    budget = {k: recorded[k] for k in BUDGET}
    expected = dict({k: values[k] for k in BUDGET}, **BUDGET_OVERRIDES.get(where, {}))
    assert budget == expected, where


def test_every_named_configuration_reproduces_some_recorded_run():
    used = {name for _, name, _ in RUNS}
    assert not NOT_YET_TRAINED & used, "a configuration with a recorded run is no longer 'not yet trained'"
    assert set(config_names()) == used | NOT_YET_TRAINED
    for name in config_names():
        assert load_config(name).name == name


@pytest.mark.parametrize("name", MACHINING_CONFIGS)
def test_a_machining_configuration_builds_its_envs_and_model(name):
    """The file resolves, its env and the validation env it is evaluated on build with the same
    observation (the task's MDP), and its model builds."""
    from agents.models import build_model, check_env_id, make_vec_env, validation_env_kwargs

    values, record = resolve_config(name, {})
    assert record["overrides"] == [] and values["env_id"] == "contour_gym/Machining-v0"
    check_env_id(values["env_id"])  # as train does (it registers the ids)
    assert values["timesteps"] == 200_000 and values["max_minutes"] is None
    k = values["history"] or 1
    env = make_vec_env(values["env_id"], 2, 0, values["env_kwargs"], history=k)
    val = make_vec_env("contour_gym/Contouring-v1", 2, 0, validation_env_kwargs(values["env_kwargs"]),
                       suite="validation", history=k)
    assert env.observation_space == val.observation_space and env.action_space == val.action_space
    build_model(values["algo"], env, values["hyperparams"], 0, None, source=name)
    env.close()
    val.close()


def test_a_configuration_s_history_is_read_and_overridden():
    values, record = resolve_config("machining_ppo_hist", {})
    assert values["history"] == 16 and resolve_config("machining_ppo", {})[0]["history"] is None
    values, record = resolve_config("machining_ppo_hist", {"history": 4})
    assert values["history"] == 4 and record["overrides"] == ["history"]


def test_the_shipped_agent_is_preset2_ppo():
    shipped = _json(SHIPPED_CONFIG)
    values, _ = resolve_config("preset2_ppo", {})
    assert {k: values[k] for k in ("algo", "hyperparams", "env_kwargs")} == \
        {k: shipped[k] for k in ("algo", "hyperparams", "env_kwargs")}
    # as its hyperparameters started: agents/hyperparams/ppo_preset.toml
    assert values["hyperparams"] == load_hyperparams("ppo", os.path.join(HYPERPARAMS_DIR, "ppo_preset.toml"))


def test_options_override_the_file_and_are_named():
    values, record = resolve_config("preset2_ppo", {
        "max_minutes": 1.0, "n_envs": 8, "algo": "ppo", "env_kwargs": {"revolutions": 0.2, "plant": "bench"}})
    file_values, _ = resolve_config("preset2_ppo", {})
    assert values["max_minutes"] == 1.0 and values["env_kwargs"] == dict(file_values["env_kwargs"], revolutions=0.2)
    # the same value as the file's overrides nothing
    assert record["overrides"] == ["max_minutes", "env_kwargs.revolutions"]
    path = os.path.join(CONFIGS_DIR, "preset2_ppo.toml")
    assert record["sha256"] == _sha256(path)
    assert record["path"] == "agents/configs/preset2_ppo.toml"
    # another algorithm than the file's runs that algorithm's defaults on the file's env
    values, record = resolve_config("line_ppo", {"algo": "sac"})
    assert record["overrides"] == ["algo"] and values["hyperparams"] == load_hyperparams("sac")
    assert values["env_kwargs"] == resolve_config("line_ppo", {})[0]["env_kwargs"]


def test_hyperparameter_only_files_keep_working():
    path = os.path.join(HYPERPARAMS_DIR, "ppo_line.toml")
    values, record = resolve_config(path, {"n_envs": 2})
    assert record is None and values["hyperparams"] == load_hyperparams("ppo", path)
    assert (values["algo"], values["env_id"], values["n_envs"], values["env_kwargs"]) == \
        ("ppo", "contour_gym/Randomized-v1", 2, None)
    with pytest.raises(ValueError, match="another algorithm"):
        resolve_config(os.path.join(HYPERPARAMS_DIR, "sac.toml"), {})  # --algo defaults to ppo, as before
    values, record = resolve_config(None, {})
    assert record is None and values["hyperparams"] == load_hyperparams("ppo") and values["checkpoint_freq"] == 20_000
    with pytest.raises(ValueError, match="hyperparameters only"):
        load_config(path)


def test_bad_configurations_get_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="neither a TOML file nor a named configuration.*preset2_ppo"):
        resolve_config("preset3_ppo", {})
    with pytest.raises(ValueError, match="does not exist"):
        resolve_config(str(tmp_path / "none.toml"), {})
    bad = tmp_path / "bad.toml"
    bad.write_text('algo = "ppo"\nenv_id = "contour_gym/Randomized-v1"\nseeds = 3\n')
    with pytest.raises(ValueError, match="'seeds' is not one of"):
        resolve_config(str(bad), {})
    bad.write_text('algo = "a2c"\n[env_kwargs]\nplant = "bench"\n')
    with pytest.raises(ValueError, match="'a2c' is not one of"):
        resolve_config(str(bad), {})
    bad.write_text('algo = "ppo"\nenv_kwargs = 3\n')
    with pytest.raises(ValueError, match="env_kwargs must be a table"):
        resolve_config(str(bad), {})
    bad.write_text('algo = "ppo"\nenv_id = "contour_gym/Machining-v0"\nhistory = 0\n')
    with pytest.raises(ValueError, match="history = 0 must be an integer in"):
        resolve_config(str(bad), {})
    bad.write_text('algo = "ppo\n')
    with pytest.raises(ValueError, match="not valid TOML"):
        resolve_config(str(bad), {})


def _main(argv):
    """`contour-gym ARGV` on a fresh parser holding only agents.commands.register's train command,
    as contour_gym.cli.main runs a command."""
    return agents_commands.main(argv)


def test_train_passes_only_the_given_options(monkeypatch):
    """Options not typed reach train() as None (so the file's values stand); typed ones as given."""
    import agents.train

    seen = {}
    monkeypatch.setattr(agents.train, "train", lambda *a, **k: seen.update(k, algo=a[0]) or
                        {"algo": "ppo", "env_id": "e", "num_timesteps": 0, "command": "c"})
    assert _main(["train", "--config", "line_ppo", "--seed", "3", "--out", "d", "--eval-freq", "10"]) == 0
    assert seen["config"] == "line_ppo" and seen["seed"] == 3 and seen["eval_freq"] == 10
    assert all(seen[k] is None for k in ("algo", "env_id", "timesteps", "n_envs", "env_kwargs", "checkpoint_freq",
                                         "max_minutes"))
    assert _main(["train", "--algo", "sac", "--env-kwargs", '{"revolutions": 0.2}', "--n-envs", "2"]) == 0
    assert (seen["algo"], seen["env_kwargs"], seen["n_envs"], seen["config"]) == ("sac", {"revolutions": 0.2}, 2, None)


def test_train_command_trains_a_named_configuration(tmp_path, capsys):
    """`contour-gym train --config preset2_ppo` trains the shipped agent's configuration: config.json
    holds the file's values, its name and sha256, and the options that overrode it."""
    out = tmp_path / "run"
    argv = ["train", "--config", "preset2_ppo", "--seed", "1", "--out", str(out), "--timesteps", "16",
            "--n-envs", "2", "--max-minutes", "5", "--env-kwargs", '{"revolutions": 0.2}', "--no-progress"]
    assert _main(argv) == 0
    config = _json(out / "config.json")
    file_values, _ = resolve_config("preset2_ppo", {})
    assert config["config_file"]["name"] == "preset2_ppo"
    assert config["config_file"]["sha256"] == _sha256(os.path.join(CONFIGS_DIR, "preset2_ppo.toml"))
    assert config["config_file"]["overrides"] == ["n_envs", "timesteps", "max_minutes", "env_kwargs.revolutions"]
    assert config["hyperparams"] == file_values["hyperparams"] and config["algo"] == "ppo"
    assert config["env_kwargs"] == dict(file_values["env_kwargs"], revolutions=0.2)
    assert (config["seed"], config["n_envs"], config["timesteps"], config["max_minutes"]) == (1, 2, 16, 5.0)
    assert (config["checkpoint_freq"], config["eval_freq"]) == (400, 400)  # the file's
    assert config["command"] == "contour-gym " + shlex.join(argv)
    status = _json(out / "status.json")
    assert status["num_timesteps"] >= 16
    capsys.readouterr()
    assert _main(["train", "--config", "preset3_ppo", "--out", str(tmp_path / "no")]) == 2
    assert "named configuration" in capsys.readouterr().err and not (tmp_path / "no").exists()


def test_a_python_call_records_the_command_that_retrains_it():
    from agents.train import _default_command

    _, record = resolve_config("preset2_ppo", {"max_minutes": 2.0, "env_kwargs": {"revolutions": 0.2}})
    summary = {"seed": 4, "max_minutes": 2.0, "env_kwargs": {"revolutions": 0.2}}
    assert _default_command(record, summary, "runs/x") == (
        "contour-gym train --config preset2_ppo --seed 4 --max-minutes 2 --env-kwargs '{\"revolutions\": 0.2}' "
        "--out runs/x")


def test_kernel_threads_out_of_range_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "bad"
    assert _main(["train", "--config", "preset2_ppo", "--out", str(out), "--kernel-threads", "0"]) == 2
    assert "--kernel-threads = 0 must be in [1, 256]" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("name", MACHINING_CONFIGS)
def test_a_machining_configuration_centres_its_box_on_the_machining_tuned_gains(name):
    """The configuration's controller is a copy of the family tuner's result file, digit for
    digit, so the zero action is the leaderboard's tuned-gains row."""
    tuned = _json(os.path.join(ROOT, "benchmarks", "results", "tuned_family", "machining", "tuned_gains.json"))
    assert load_config(name).env_kwargs["controller"] == tuned["gains"]


def test_building_a_model_leaves_the_configuration_s_hyperparameters_as_they_were():
    """SAC writes use_sde into the policy_kwargs it is given; config.json records the
    hyperparameters after the model is built, so they must be the file's, not SB3's."""
    import copy

    from agents.models import build_model, make_vec_env

    values, _ = resolve_config("machining_sac", {})
    before = copy.deepcopy(values["hyperparams"])
    env = make_vec_env(values["env_id"], 2, 0, values["env_kwargs"])
    build_model("sac", env, values["hyperparams"], 0, None)
    env.close()
    assert values["hyperparams"] == before
