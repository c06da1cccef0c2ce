"""Agents loaded without pickle (agents/safe_agent.py) against the pickled models themselves.

The truths: SB3's own pickled model and VecNormalize (loaded through the explicit pickle path)
give the actions; the safe files must give the same bits, for the shipped PPO agent and for PPO,
SAC and TD3 models trained here. A folder whose pickles were built to write a marker file when
unpickled shows whether anything was unpickled: the safe default must leave no marker, the
explicit pickle path must leave one.
"""
import base64
import hashlib
import io
import json
import os
import pickle
import shutil
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents import safe_agent  # noqa: E402
from agents.train import load_agent  # noqa: E402
from baselines.policies import SHIPPED_DIR, make_policy  # noqa: E402

SHIPPED_AGENT = os.path.join(SHIPPED_DIR, "agent")


class Planted:
    """An object whose unpickling writes ``marker`` (what a planted .pkl or .zip could do)."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('planted code ran')",)


def _observations(normalizer, n: int, seed: int = 0) -> np.ndarray:
    """Raw observations spread over the training distribution's scale (several sigmas, some clipped)."""
    rng = np.random.default_rng(seed)
    mean, std = np.asarray(normalizer_mean(normalizer)), np.sqrt(np.asarray(normalizer_var(normalizer)))
    return (mean + std * rng.normal(0.0, 2.0, (n, mean.size))).astype(np.float32)


def normalizer_mean(n):
    return n.obs_rms.mean if hasattr(n, "obs_rms") else n.mean


def normalizer_var(n):
    return n.obs_rms.var if hasattr(n, "obs_rms") else n.var


def _assert_same_actions(pickled, safe, obs: np.ndarray) -> None:
    """Bit-identical deterministic actions, batched and one by one, and the same pre-clip means."""
    import torch

    (model, vecnorm), (policy, normalizer) = pickled, safe
    a_obs, b_obs = vecnorm.normalize_obs(obs), normalizer.normalize_obs(obs)
    assert a_obs.dtype == b_obs.dtype and np.array_equal(a_obs, b_obs)
    a, _ = model.predict(a_obs, deterministic=True)
    b, _ = policy.predict(b_obs, deterministic=True)
    assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    for row in obs[:50]:
        a1, _ = model.predict(vecnorm.normalize_obs(row), deterministic=True)
        b1, _ = policy.predict(normalizer.normalize_obs(row), deterministic=True)
        assert np.array_equal(a1, b1)
    # before clipping too: the network's own output, not only where the box clips it
    predicting = model.policy if hasattr(model.policy, "action_net") else model.policy.actor
    with torch.no_grad():
        ta = predicting._predict(torch.as_tensor(a_obs), deterministic=True).numpy()
        tb = policy._predict(torch.as_tensor(b_obs), deterministic=True).numpy()
    assert np.array_equal(ta, tb)
    assert len(np.unique(ta)) > len(ta) // 10  # the observations do spread the actions


def _rewrite(folder, name: str, data: bytes, which: str = "best") -> None:
    """Replace a safe file and record its hash in the JSON, as someone planting it would."""
    with open(os.path.join(folder, name), "wb") as fh:
        fh.write(data)
    json_name = safe_agent.SAFE_FILES[which][0]
    spec = json.load(open(os.path.join(folder, json_name)))
    key = "weights_sha256" if name.endswith(".pt") else "statistics_sha256"
    spec["files"][key] = hashlib.sha256(data).hexdigest()
    with open(os.path.join(folder, json_name), "w") as fh:
        json.dump(spec, fh)


def _edit_json(folder, edit, which: str = "best") -> None:
    path = os.path.join(folder, safe_agent.SAFE_FILES[which][0])
    spec = json.load(open(path))
    edit(spec)
    with open(path, "w") as fh:
        json.dump(spec, fh)


@pytest.fixture
def agent_copy(tmp_path):
    folder = tmp_path / "agent"
    shutil.copytree(SHIPPED_AGENT, folder)
    return folder


def test_the_shipped_agent_acts_the_same_from_its_safe_files_as_from_its_pickles():
    model, vecnorm, _ = load_agent(SHIPPED_AGENT, allow_pickle=True)
    policy, normalizer, config = load_agent(SHIPPED_AGENT)
    assert type(policy).__name__ == "ActorCriticPolicy" and isinstance(normalizer, safe_agent.SafeNormalizer)
    assert config["algo"] == "ppo"
    _assert_same_actions((model, vecnorm), (policy, normalizer), _observations(vecnorm, 20_000))
    # and through the named policies: pretrained (safe) against agent-pickle: of the same folder
    obs = _observations(vecnorm, 2_000, seed=1)
    safe, pickled = make_policy("pretrained"), make_policy(f"agent-pickle:{SHIPPED_AGENT}")
    assert np.array_equal(safe.policy.predict(obs)[0], pickled.policy.predict(obs)[0])
    assert (safe.controller, safe.tuned_gains, safe.task_kwargs) == (
        pickled.controller, pickled.tuned_gains, pickled.task_kwargs)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_a_freshly_trained_model_acts_the_same_from_its_safe_files(tmp_path, algo):
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.models import build_model, make_vec_env

    env = VecNormalize(make_vec_env("contour_gym/Randomized-v1", 2, 0, {"revolutions": 0.2}), gamma=0.99)
    hp = {"ppo": {"n_steps": 64, "batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}},
          "sac": {"buffer_size": 2000, "learning_starts": 50, "batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}},
          "td3": {"buffer_size": 2000, "learning_starts": 50, "batch_size": 32,
                  "policy_kwargs": {"net_arch": [16, 16]}}}[algo]
    model = build_model(algo, env, hp, seed=3, tb_dir=None)
    model.learn(total_timesteps=300)
    out = tmp_path / algo
    out.mkdir()
    with open(out / "config.json", "w") as fh:
        json.dump({"algo": algo}, fh)
    written = safe_agent.save_safe_agent(str(out), model, env, which="final")
    assert [os.path.basename(p) for p in written] == ["policy.pt", "vecnormalize.npz", "policy.json"]
    model.save(str(out / "model"))
    env.save(str(out / "vecnormalize.pkl"))
    safe = load_agent(str(out), which="best")[:2]  # no best model saved: the final one, as on the pickle path
    obs = _observations(env, 5_000)
    live = (model, env)
    env.training = False
    _assert_same_actions(live, safe, obs)
    _assert_same_actions(load_agent(str(out), which="final", allow_pickle=True)[:2], safe, obs)


def test_planted_pickles_run_only_on_the_explicit_pickle_path(tmp_path, agent_copy):
    zip_marker, pkl_marker = str(tmp_path / "zip_ran"), str(tmp_path / "pkl_ran")
    with open(agent_copy / "best_vecnormalize.pkl", "wb") as fh:
        pickle.dump(Planted(pkl_marker), fh)
    planted = agent_copy.parent / "planted_zip"
    shutil.copytree(agent_copy, planted)
    shutil.copy(os.path.join(SHIPPED_AGENT, "best_vecnormalize.pkl"), planted / "best_vecnormalize.pkl")
    with zipfile.ZipFile(planted / "best_model.zip", "w") as zf:  # SB3's layout: a JSON "data" with cloudpickles
        zf.writestr("data", json.dumps({"policy_class": {
            ":type:": "<class 'abc.ABCMeta'>",
            ":serialized:": base64.b64encode(pickle.dumps(Planted(zip_marker))).decode()}}))
    expected = load_agent(SHIPPED_AGENT)
    obs = _observations(expected[1], 500)
    for folder in (agent_copy, planted):
        named = make_policy(f"agent:{folder}")  # the default: safe files only
        assert np.array_equal(named.policy.predict(obs)[0], expected[0].predict(expected[1].normalize_obs(obs), deterministic=True)[0])
        policy, normalizer, _ = load_agent(str(folder))
        assert not os.path.exists(zip_marker) and not os.path.exists(pkl_marker)
    # the explicit flag unpickles, so the planted code runs (and what it left is then refused)
    with pytest.raises(Exception):
        make_policy(f"agent-pickle:{agent_copy}")
    assert os.path.exists(pkl_marker) and not os.path.exists(zip_marker)
    with pytest.raises(Exception):
        make_policy(f"agent-pickle:{planted}")
    assert os.path.exists(zip_marker)


def test_a_planted_weights_file_is_refused_without_running_it(tmp_path, agent_copy):
    import torch

    marker = str(tmp_path / "pt_ran")
    buffer = io.BytesIO()
    torch.save({"log_std": Planted(marker)}, buffer)  # torch.save pickles whatever it is given
    _rewrite(agent_copy, "best_policy.pt", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_policy\.pt: not a weights-only state_dict"):
        load_agent(str(agent_copy))
    assert not os.path.exists(marker)
    _rewrite(agent_copy, "best_policy.pt", pickle.dumps(Planted(marker)))  # a bare pickle, not even a torch file
    with pytest.raises(ValueError, match=r"best_policy\.pt: not a weights-only state_dict"):
        load_agent(str(agent_copy))
    assert not os.path.exists(marker)


@pytest.mark.parametrize("name", safe_agent.SAFE_FILES["best"])
def test_a_missing_safe_file_is_named(agent_copy, name):
    os.remove(agent_copy / name)
    with pytest.raises(ValueError, match=f"lacks {name}"):
        make_policy(f"agent:{agent_copy}")


def test_files_of_the_wrong_shape_or_of_another_save_are_named(agent_copy):
    import torch

    state = torch.load(agent_copy / "best_policy.pt", weights_only=True)
    with np.load(agent_copy / "best_vecnormalize.npz") as data:
        stats = dict(data)
    wrong = dict(state, **{"action_net.weight": torch.zeros(2, 64)})
    buffer = io.BytesIO()
    torch.save(wrong, buffer)
    _rewrite(agent_copy, "best_policy.pt", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_policy\.pt: action_net\.weight has shape \[2, 64\]; .* needs \[1, 64\]"):
        load_agent(str(agent_copy))
    buffer = io.BytesIO()
    torch.save({k: v for k, v in state.items() if k != "log_std"}, buffer)
    _rewrite(agent_copy, "best_policy.pt", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_policy\.pt: lacks log_std"):
        load_agent(str(agent_copy))
    buffer = io.BytesIO()
    torch.save(state, buffer)
    _rewrite(agent_copy, "best_policy.pt", buffer.getvalue())
    load_agent(str(agent_copy))  # whole again
    buffer = io.BytesIO()
    np.savez(buffer, **dict(stats, mean=stats["mean"][:-1]))
    _rewrite(agent_copy, "best_vecnormalize.npz", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_vecnormalize\.npz: mean has shape \[28\]; .* needs \[29\]"):
        load_agent(str(agent_copy))
    buffer = io.BytesIO()
    np.savez(buffer, **{k: v for k, v in stats.items() if k != "var"})
    _rewrite(agent_copy, "best_vecnormalize.npz", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_vecnormalize\.npz: lacks var"):
        load_agent(str(agent_copy))
    buffer = io.BytesIO()
    np.savez(buffer, **dict(stats, extra=np.array([Planted("x")], dtype=object)))
    _rewrite(agent_copy, "best_vecnormalize.npz", buffer.getvalue())
    with pytest.raises(ValueError, match=r"best_vecnormalize\.npz: not a readable \.npz of plain arrays"):
        load_agent(str(agent_copy))
    # a file changed after the JSON was written (a save cut short, or files mixed from two saves)
    buffer = io.BytesIO()
    np.savez(buffer, **stats)
    with open(agent_copy / "best_vecnormalize.npz", "wb") as fh:
        fh.write(buffer.getvalue() + b"\0")
    with pytest.raises(ValueError, match=r"best_vecnormalize\.npz is not the file best_policy\.json was saved with"):
        load_agent(str(agent_copy))


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.update(policy_class="CnnPolicy"), r"best_policy\.json: policy_class 'CnnPolicy' is not one of"),
    (lambda s: s.update(policy_class="os.system"), r"best_policy\.json: policy_class 'os\.system' is not one of"),
    (lambda s: s.update(algo="sac"), r"best_policy\.json: algo 'sac' does not go with policy_class"),
    (lambda s: s["kwargs"].update(activation_fn="Evil"), r"best_policy\.json: activation_fn 'Evil' is not one of"),
    (lambda s: s["kwargs"].update(features_extractor_class="NatureCNN"),
     r"best_policy\.json: features_extractor_class is not one of"),
    (lambda s: s["kwargs"].update(optimizer_class="Adam"), r"best_policy\.json: kwargs hold unknown optimizer_class"),
    (lambda s: s["kwargs"].pop("net_arch"), r"best_policy\.json: kwargs lack net_arch"),
    (lambda s: s["kwargs"].update(net_arch="64"), r"best_policy\.json: net_arch '64' must be a list of layer sizes"),
    (lambda s: s["observation_space"].update(shape=[28]), r"observation_space\.low has 29 values; the shape \[28\]"),
    (lambda s: s["action_space"].update(dtype="object"), r"action_space: dtype 'object' is not one of"),
    (lambda s: s.update(format="something else"), r"best_policy\.json: not a safe policy file"),
    (lambda s: s.update(version=2), r"best_policy\.json: version 2"),
])
def test_a_policy_file_outside_the_allow_list_is_refused_naming_it(agent_copy, edit, message):
    _edit_json(agent_copy, edit)
    with pytest.raises(ValueError, match=message):
        load_agent(str(agent_copy))


def test_a_pickle_only_folder_says_how_to_convert_it_and_converting_loads_the_same(tmp_path, agent_copy):
    for name in safe_agent.SAFE_FILES["best"]:
        os.remove(agent_copy / name)
    with pytest.raises(ValueError, match=r"only the pickle files .*`contour-gym convert-agent .*only for your own runs"):
        make_policy(f"agent:{agent_copy}")
    assert safe_agent.main([str(agent_copy), "--which", "best"]) == 0
    model, vecnorm, _ = load_agent(str(agent_copy), allow_pickle=True)
    _assert_same_actions((model, vecnorm), load_agent(str(agent_copy))[:2], _observations(vecnorm, 5_000))
    empty = tmp_path / "empty"
    empty.mkdir()
    shutil.copy(agent_copy / "config.json", empty / "config.json")
    with pytest.raises(ValueError, match="holds no agent"):
        load_agent(str(empty))
    with pytest.raises(ValueError, match="holds none of"):
        safe_agent.convert_agent(str(empty))


def test_an_agent_without_its_normaliser_is_refused_on_both_paths(agent_copy):
    os.remove(agent_copy / "best_vecnormalize.pkl")
    load_agent(str(agent_copy))  # the safe files do not need it
    with pytest.raises(ValueError, match=r"best_vecnormalize\.pkl"):
        load_agent(str(agent_copy), allow_pickle=True)
    os.remove(agent_copy / "best_vecnormalize.npz")
    with pytest.raises(ValueError, match=r"best_vecnormalize\.npz"):
        load_agent(str(agent_copy))


def test_a_model_the_safe_format_does_not_cover_is_refused_before_writing(tmp_path):
    import torch.nn as nn
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.models import make_vec_env

    env = VecNormalize(make_vec_env("contour_gym/Randomized-v1", 1, 0, {"revolutions": 0.2}))

    class Custom(nn.ReLU):
        pass

    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, policy_kwargs={"activation_fn": Custom})
    with pytest.raises(ValueError, match="activations"):
        safe_agent.save_safe_agent(str(tmp_path), model, env)
    assert os.listdir(tmp_path) == []
