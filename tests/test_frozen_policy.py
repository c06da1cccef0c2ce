"""frozen:PATH, the freeze-after-first ablation (issue 25, part 3), on tiny agents with and
without memory (PPO, PPO on a window of 3 observations).

The truths: the agent's own predict at each run's first decision (agent:PATH's action there),
and for the evaluation's figures a run whose every action is that recorded first action, from
a plain policy that returns it (so the frozen figures are the freeze's, and nothing else's).
"""
import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.evaluation import run_suite  # noqa: E402
from baselines.frozen_policy import FrozenPolicy, FrozenState  # noqa: E402
from baselines.policies import POLICY_NAMES, make_policy, policy_inputs  # noqa: E402
from contour_gym.envs.options import build_task  # noqa: E402


def _tiny_run(tmp, name, **kw):
    from agents.train import train

    out = str(tmp / name)
    train("ppo", timesteps=256, n_envs=2, seed=1, out=out, progress_bar=False, checkpoint_freq=10_000,
          eval_freq=10_000, env_id="contour_gym/Circle-v2", env_kwargs={"mdp": "v2"}, **kw)
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny PPO run and a tiny PPO run on a window of 3 observations (256 steps, 2 stages)."""
    tmp = tmp_path_factory.mktemp("frozen_runs")
    return {"ppo": _tiny_run(tmp, "ppo"), "history": _tiny_run(tmp, "hist", history=3)}


def _validation_task(named):
    """The validation suite's 8 cases at seed 0, built as the evaluation builds them."""
    task = build_task(num_stages=8, suite="validation", plant="bench", controller=named.controller,
                      tuned_gains=named.tuned_gains, **dict(named.task_kwargs, trace_metrics=True))
    for i in range(8):
        task.reset_stage(i, 0)
    return task


class RecordedActions:
    """Each stage's given action at every decision (a ConstantPolicy per stage)."""

    def __init__(self, actions):
        self.actions = np.array(actions, dtype=np.float32)

    def predict(self, observation, deterministic=True):
        return self.actions.copy(), None


def test_frozen_is_the_agents_named_policy_with_its_policy_frozen(runs):
    agent, frozen = make_policy(f"agent:{runs['history']}"), make_policy(f"frozen:{runs['history']}")
    assert frozen.name == f"frozen:{runs['history']}" and isinstance(frozen.policy, FrozenPolicy)
    assert (frozen.controller, frozen.tuned_gains, frozen.task_kwargs) == \
        (agent.controller, agent.tuned_gains, agent.task_kwargs)
    assert frozen.policy.inner.history == 3  # the agent's memory, loaded from its safe files
    assert "frozen:PATH" in POLICY_NAMES and policy_inputs([f"frozen:{runs['ppo']}"]) == [runs["ppo"]]
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(f"frozen:{runs['ppo']}_none")
    with pytest.raises(ValueError, match="is not one of"):
        make_policy("frozen:")


@pytest.mark.parametrize("which", ["ppo", "history"])
def test_every_later_action_of_a_run_is_its_first_the_agents(runs, which):
    agent, frozen = make_policy(f"agent:{runs[which]}"), make_policy(f"frozen:{runs[which]}")
    task = _validation_task(frozen)
    starts = np.ones(8, dtype=bool)
    first, state = frozen.policy.predict(task.obs, None, starts, True)
    own, own_state = agent.policy.predict(task.obs, None, starts, True)
    assert np.array_equal(first, own)
    assert len(set(map(tuple, first))) == 8  # the cases start differently
    differs = 0
    for _ in range(20):
        task.step(first)
        actions, state = frozen.policy.predict(task.obs, state, np.zeros(8, dtype=bool), True)
        assert isinstance(state, FrozenState) and np.array_equal(actions, first)
        own, own_state = agent.policy.predict(task.obs, own_state, np.zeros(8, dtype=bool), True)
        differs += not np.array_equal(own, first)
    assert differs  # the agent itself would have moved on: the freeze is what kept the action


@pytest.mark.parametrize("which", ["ppo", "history"])
def test_a_new_run_rearms_the_freeze_on_its_own_first_action(runs, which):
    agent, frozen = make_policy(f"agent:{runs[which]}").policy, make_policy(f"frozen:{runs[which]}").policy
    obs = _validation_task(make_policy(f"agent:{runs[which]}")).obs
    run_a, run_b = obs[[0, 1]], obs[[2, 3]]  # two stages' first observations of two other cases
    first_a, state = frozen.predict(run_a, None, None, True)
    kept, state = frozen.predict(run_b, state, np.zeros(2, dtype=bool), True)
    assert np.array_equal(kept, first_a)
    kept, state = frozen.predict(run_b, state, None, True)  # no episode_start with a state: no start
    assert np.array_equal(kept, first_a)
    rearmed, state = frozen.predict(run_b, state, np.array([True, False]), True)
    fresh_b, _ = agent.predict(run_b, None, None, True)
    assert np.array_equal(rearmed[0], fresh_b[0]) and not np.array_equal(rearmed[0], first_a[0])
    assert np.array_equal(rearmed[1], first_a[1])  # the other stage's run goes on frozen
    again, _ = frozen.predict(run_a, state, np.zeros(2, dtype=bool), True)
    assert np.array_equal(again, rearmed)
    one, one_state = frozen.predict(run_a[0], None, None, True)  # one stage's observation: one action
    assert one.shape == first_a[0].shape and np.array_equal(one, agent.predict(run_a[0], None, None, True)[0])
    assert np.array_equal(frozen.predict(run_b[0], one_state, None, True)[0], one)


@pytest.mark.parametrize("which", ["ppo", "history"])
def test_the_frozen_evaluation_is_a_run_of_its_recorded_first_actions(runs, which):
    """run_suite of frozen:PATH on the validation suite gives, row for row, the figures of a
    plain policy repeating the agent's first actions (recorded from agent:PATH before any step)."""
    agent, frozen = make_policy(f"agent:{runs[which]}"), make_policy(f"frozen:{runs[which]}")
    first, _ = agent.policy.predict(_validation_task(agent).obs, None, np.ones(8, dtype=bool), True)
    rows, _ = run_suite(frozen, "validation", "bench", [0])
    twin, _ = run_suite(replace(agent, name=frozen.name, policy=RecordedActions(first)), "validation", "bench", [0])
    assert json.dumps(rows) == json.dumps(twin)
    moving, _ = run_suite(agent, "validation", "bench", [0])
    assert [r["metrics"] for r in moving] != [r["metrics"] for r in rows]
    # the gains go to the first target and stay there: no switch after the starting point
    assert all(r["metrics"]["gain_switches"] == 0 and r["metrics"]["gain_first_moved"] for r in rows)
