"""MDP v2 (envs/mdp.py): episode end, crash charge, observation, parameter sets, ids."""

import gymnasium as gym
import numpy as np
import pytest

import contour_gym  # noqa: F401 - registers the ids
from contour_gym.envs import ENV_IDS, RENAMED_IDS, ContouringEnv
from contour_gym.envs.mdp import CRASH_WINDOWS
from contour_gym.envs.options import build_task
from contour_gym.kernels import layout as K
from contour_gym.kernels.observe import OBS_BOUND
from contour_gym.envs.observation_scales import scale_dict


def run(env, act):
    env.reset(seed=3)
    n = 0
    while True:
        obs, r, term, trunc, info = env.step(act)
        n += 1
        if term or trunc:
            return n, obs, r, term, trunc, info


def test_a_programs_end_is_terminated_under_v2_and_truncated_under_v1():
    n1, *_, term1, trunc1, info1 = run(ContouringEnv(), np.zeros(5, np.float32))
    n2, *_, term2, trunc2, info2 = run(ContouringEnv(mdp="v2"), np.zeros(5, np.float32))
    assert (term1, trunc1) == (False, True) and (term2, trunc2) == (True, False)
    assert n1 == n2 and not info2["diverged"] and not info2["metrics"]["diverged"]


def test_max_episode_steps_truncates_under_v2():
    env = gym.make("contour_gym/Circle-v2", max_episode_steps=5)
    n, *_, term, trunc, _ = run(env, np.zeros(5, np.float32))
    assert n == 5 and trunc and not term


def test_sb3_sees_no_time_limit_at_a_programs_end():
    from agents.sb3_vec_env import SB3VecEnv
    venv = SB3VecEnv(gym.make_vec("contour_gym/Circle-v2", num_envs=2, vectorization_mode="vector_entry_point"))
    venv.reset()
    for _ in range(1000):
        _, _, done, infos = venv.step(np.zeros((2, 5), np.float32))
        if done.any():
            break
    assert done.all()  # the same circle on both: both end in the same step
    assert all(not i["TimeLimit.truncated"] and "terminal_observation" in i for i in infos)


def test_a_crash_is_charged_a_fixed_number_of_windows():
    # a divergence limit of 1 um: the paper's gains pass it within the run, a crash by the env's own rule
    env = ContouringEnv(mdp="v2", controller={"error_limit": 0.001})
    env.reset(seed=0)
    task = env.unwrapped.task
    for _ in range(500):
        _, r, term, trunc, info = env.step(np.zeros(5, np.float32))
        if term or trunc:
            break
    assert info["diverged"] and term and not trunc
    assert r == -CRASH_WINDOWS * task.reward_config.step_cost_max


def test_time_to_go_counts_down_the_run_by_hand():
    env = ContouringEnv(mdp="v2")
    obs, info = env.reset(seed=1)
    task = env.unwrapped.task
    col = task.obs_names.index("time_to_go")
    duration = task.scenarios[0].feed.n_samples * 1e-4  # samples of 0.1 ms
    scale = scale_dict()["time_to_go"]
    assert obs[col] == pytest.approx(min(duration / scale, OBS_BOUND), rel=1e-6)
    for k in range(1, 4):
        obs, *_ = env.step(np.zeros(5, np.float32))
        assert obs[col] == pytest.approx((duration - k * 0.01) / scale, rel=1e-5)


def test_no_duplicated_entries_and_a_200_ms_preview_with_engagement():
    task = build_task(mdp="v2", suite="toolpath")
    names = task.obs_names
    assert len(set(names)) == len(names)
    ahead = [n for n in names if n.startswith("feedrate_ahead_")]
    assert len(ahead) * 0.025 >= 0.2 and sum(n.startswith("engaged") for n in names) == len(ahead) + 1
    sets = build_task(mdp="v2", action_mode="sets")
    assert not [n for n in sets.obs_names if n.startswith(("target_", "move_"))]


def test_engagement_follows_the_programs_cutting_pieces():
    # air 0-5 mm, a ramp into the stock and a cut to 20 mm, air after: one window, from the feed plan
    program = "G21 G90\nG0 X0 Y0 Z1\nM3 S1000\nG1 X5 F1200\nG1 X10 Z-1\nG1 X15\nG1 X20 Z1\nG1 X25\nG1 Y10\n"
    env = ContouringEnv(mdp="v2", suite="toolpath", gcode=program)
    env.reset(seed=0)
    task = env.unwrapped.task
    scenario = task.scenarios[0]
    assert scenario.contour.engaged_intervals() == [(5.0, 20.0)]
    w = task._windows[0, :task._n_windows[0]]
    sigma = scenario.feed.state(w.ravel())[:, 0]  # the plan's arc length at the window's ends
    assert len(w) == 1 and sigma == pytest.approx([5.0, 20.0], abs=1e-6)
    col = task.obs_names.index("engaged")
    seen = []
    for _ in range(task.episode_steps(0) - 1):
        obs, *_, term, trunc, _ = env.step(np.zeros(5, np.float32))
        t = task.batch.S[0, K.S_M] * K.TAU_S
        seen.append(obs[col] == float(any(a <= t < b for a, b in w)))
        if term or trunc:
            break
    assert all(seen) and len(w) > 0


@pytest.mark.parametrize("policy", ["zero", "random"])
def test_no_entry_clips_on_one_percent_of_training_steps(policy):
    task = build_task(num_stages=8, suite="randomized", mdp="v2")
    rng = np.random.default_rng(7)
    rows = []
    for i in range(8):
        task.reset_stage(i, 900 + i)
    done = np.zeros(8, dtype=bool)
    while not done.all():
        act = np.zeros((8, 5)) if policy == "zero" else rng.uniform(-1, 1, (8, 5))
        _, term, trunc = task.step(act, active=~done)
        rows.append(task.obs[~done].copy())
        done |= term | trunc
    share = (np.abs(np.concatenate(rows)) >= OBS_BOUND).mean(axis=0)
    worst = int(np.argmax(share))
    assert share.max() < 0.01, (task.obs_names[worst], share.max())


def test_parameter_sets_pass_both_check_envs_with_a_discrete_action():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    env = ContouringEnv(mdp="v2", action_mode="sets")
    assert env.action_space == gym.spaces.Discrete(2)
    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


def test_a_bad_set_index_raises():
    env = ContouringEnv(mdp="v2", action_mode="sets")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"integers in \[0, 1\]"):
        env.step(2)
    with pytest.raises(ValueError, match="parameter_sets"):
        ContouringEnv(action_mode="sets", parameter_sets=[{"gamma": 1.0}])


def _u_steps(switch_at):
    """The commands (V, both axes) at every sample of a steady circle on the bench that runs the
    tuned set (1) and switches to the paper's (0) at decision ``switch_at``."""
    env = ContouringEnv(mdp="v2", action_mode="sets", contour="circle", revolutions=2)
    env.reset(seed=5)
    task = env.unwrapped.task
    task.log_every = 1
    for k in range(80):
        env.step(1 if k < switch_at else 0)
    return task.trajectory(0)[:, [K.LOG_U1, K.LOG_U2]], task


def test_the_switch_is_bumpless_the_commands_jump_no_more_than_a_normal_step():
    u, task = _u_steps(60)  # the ramp is over at 25 decisions: a steady run
    du = np.abs(np.diff(u, axis=0)).max(axis=1)
    at = 60 * task.samples_per_step  # the first sample under the new set
    typical = np.median(du[30 * 100:at - 1])  # a steady run's step under the old set
    assert task.switch_residual[0] == 0.0
    assert du[at - 1] <= typical  # the step from the last old sample to the first new one


def test_the_re_initialised_states_keep_the_ismc_command_by_hand():
    # the law (kernels/controllers.py ismc_axis), written out here: the gain-dependent command at
    # the boundary's errors is the same before and after the switch, and without the
    # re-initialisation it would not be
    env = ContouringEnv(mdp="v2", action_mode="sets", contour="circle", revolutions=2)
    env.reset(seed=5)
    task = env.unwrapped.task
    for _ in range(60):
        env.step(1)
    S, P, C = task.batch.S[0].copy(), task.batch.P[0], task.batch.C[0].copy()
    C_new = C.copy()
    cols, source = task.action.columns()
    C_new[cols] = task.gain_map.gains(task.set_actions[0])[source]
    from contour_gym.kernels.bumpless import bumpless_switch
    S_new = S.copy()
    bumpless_switch(C, C_new, S_new, P)

    def command(Cr, Sr, ax):
        pt, vt = Sr[K.S_PERR + ax], Sr[K.S_VERR + ax]
        delay = int(P[K.P_CEE_DELAY])  # with a CEE board delay the next sample's CEE is in its delay line
        j = K.S_CEEBUF + 4 * ((int(Sr[K.S_M]) - delay) % (K.MAX_DELAY + 1))
        eps, epsd = (Sr[K.S_EPS + ax], Sr[K.S_EPSD + ax]) if delay == 0 else (Sr[j + ax], Sr[j + 2 + ax])
        pe = pt + Cr[K.C_GAMMA] * eps
        ve = vt + Cr[K.C_GAMMA] * epsd
        a, b, kap, mu = Cr[K.C_A + ax], Cr[K.C_B + ax], Cr[K.C_KAPPA + ax], Cr[K.C_MU + ax]
        k, tau = Cr[K.C_KNOM + ax], Cr[K.C_TAUNOM + ax]
        sig = ve + a * pe + b * Sr[K.S_Q + ax]
        return ((a + b) * tau - 1) / k * ve + a * b * tau / k * pe + kap * mu * np.clip(sig / mu, -1, 1) - Sr[K.S_DHAT + ax]
    for ax in range(2):
        before = command(C, S, ax)
        assert command(C_new, S_new, ax) == pytest.approx(before, abs=1e-9)
        assert abs(command(C_new, S, ax) - before) > 1e-3  # an unbumped switch jumps


def test_no_id_warns_toward_a_different_task():
    # in a fresh interpreter, as a user meets it: every id made once, its warnings printed
    import json
    import subprocess
    import sys
    code = ("import json, warnings, gymnasium as gym, contour_gym\n"
            "from contour_gym.envs import ENV_IDS\nout = {}\n"
            "for i in ENV_IDS:\n    with warnings.catch_warnings(record=True) as c:\n"
            "        gym.make(i).close()\n"
            "    out[i] = [str(w.message) for w in c if 'out of date' in str(w.message)]\n"
            "print(json.dumps(out))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
    pointers = json.loads(res.stdout.strip().splitlines()[-1])
    assert not any(pointers[i] for i in RENAMED_IDS)
    assert pointers["contour_gym/Randomized-v1"]  # v1's draws do have a newer version, v4
    for env_id, messages in pointers.items():  # a pointer names a newer version of the same draws
        for p in messages:
            newest = "contour_gym/" + env_id.split("/")[1].split("-v")[0] + "-v" + p.split("`v")[1].split("`")[0]
            same = {k: v for k, v in ENV_IDS[newest].items() if k != "mdp"}
            assert same == {k: v for k, v in ENV_IDS[env_id].items() if k != "mdp"}, (env_id, newest)
