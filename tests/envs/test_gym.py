"""Gymnasium wrapper: API conformance, agreement with MotorEnv, vector env, SB3's HER unchanged."""
import warnings

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from mmtorchrl import ConfigError
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.gym import ENV_IDS, MotorGymEnv, MotorVectorEnv, goal_conditioned_target


def _checked(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    return [str(w.message) for w in caught]


@pytest.mark.parametrize("kw, obs_dim", [
    (dict(), 2),
    (dict(world="square_channel", motor="rotor", R=3.0), 2 + 900),
    (dict(task="timed_arrival"), 3),
    (dict(task="localization", obs_mode="target", motor="translator"), 2),
])
def test_check_env_passes_without_warnings(kw, obs_dim):
    env = MotorGymEnv(**kw)
    assert _checked(env) == []
    assert env.observation_space["observation"].shape == (obs_dim,)
    assert set(env.observation_space.spaces) == {"observation", "achieved_goal", "desired_goal"}


def test_registered_ids_make_and_vector_entry_point():
    assert "mmtorchrl/FullControl-FreeSpace-v0" in ENV_IDS
    assert "mmtorchrl/Translator-CrossChannel-TimedArrival-v0" in ENV_IDS
    assert len(ENV_IDS) == 27
    env = gymnasium.make("mmtorchrl/Rotor-SquareChannel-v0")
    assert env.unwrapped.motor_env.motor == "rotor" and env.unwrapped.motor_env.world == "square_channel"
    assert env.unwrapped.motor_env.params.R == 3.0  # conf/motor/rotor.yaml default
    vec = gymnasium.make_vec("mmtorchrl/FullControl-FreeSpace-v0", num_envs=5, vectorization_mode="vector_entry_point")
    assert isinstance(vec, MotorVectorEnv) and vec.motor_env.num_envs == 5  # one batched env, not 5 copies
    obs, _ = vec.reset(seed=0)
    assert obs["observation"].shape == (5, 2) and obs["desired_goal"].shape == (5, 2)


def test_step_matches_motor_env_and_compute_reward():
    """Same seed, same actions: the wrapper's trajectory is MotorEnv's, and rewards agree with
    compute_reward on (achieved, desired) -- the function HER calls."""
    gym_env = MotorGymEnv(seed=3, max_target_distance=3.0)
    ref = MotorEnv(num_envs=1, seed=3, max_target_distance=3.0)
    obs, info = gym_env.reset(seed=3)
    ref.set_seed(3)
    td = ref.reset()
    np.testing.assert_allclose(obs["achieved_goal"], td["achieved_goal"][0].numpy())
    np.testing.assert_allclose(obs["desired_goal"], td["desired_goal"][0].numpy())
    rng = np.random.default_rng(0)
    for _ in range(100):
        a = rng.uniform([-1, 0], [1, 1]).astype(np.float32)
        obs, r, term, trunc, info = gym_env.step(a)
        td["action"] = torch.as_tensor(a)[None]
        td = ref.step(td)["next"]
        np.testing.assert_allclose(obs["achieved_goal"], td["achieved_goal"][0].numpy(), atol=1e-5)
        assert r == float(td["reward"][0, 0]) and term == bool(td["terminated"][0, 0])
        assert trunc == bool(td["truncated"][0, 0])
        assert r == gym_env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        np.testing.assert_allclose(
            goal_conditioned_target(*(torch.as_tensor(obs[k])[None] for k in ("observation", "achieved_goal",
                                                                               "desired_goal")))[0].numpy(),
            td["target"][0].numpy() / 30.0, atol=1e-4)
        if term or trunc:
            break
    assert term or trunc


def test_truncation_and_given_start_state():
    env = MotorGymEnv(max_steps=5, brownian=False)
    obs, _ = env.reset(options=dict(pose=[0.0, 0.0, 0.0], desired_goal=[50.0, 0.0]))
    np.testing.assert_allclose(obs["desired_goal"], [50.0, 0.0])
    flags = [env.step(np.array([0.0, 1.0], np.float32))[2:4] for _ in range(5)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    # noise off, full speed ahead: x = 2, 4, 6 after steps 1-3; arrival (|x - 5.5| < 1) at step 3
    env.reset(options=dict(pose=[0.0, 0.0, 0.0], desired_goal=[5.5, 0.0]))
    out = [env.step(np.array([0.0, 1.0], np.float32)) for _ in range(3)]
    assert [o[1:4] for o in out] == [(0.0, False, False), (0.0, False, False), (1.0, True, False)]
    np.testing.assert_allclose(out[-1][0]["achieved_goal"], [6.0, 0.0], atol=1e-4)
    assert out[-1][4]["is_success"] and out[-1][4]["time"] == pytest.approx(0.3)


def test_compute_reward_vectorised_and_timed():
    env = MotorGymEnv()
    ag = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 5.0]], np.float32)
    dg = np.array([[0.5, 0.0], [0.0, 0.0], [5.0, 5.9]], np.float32)
    np.testing.assert_array_equal(env.compute_reward(ag, dg, [{}] * 3), [1.0, 0.0, 1.0])
    timed = MotorGymEnv(task="timed_arrival", T_c=5.0)
    infos = np.array([{"time": 6.0}, {"time": 6.0}, {"time": 1.0}], dtype=object)
    np.testing.assert_array_equal(timed.compute_reward(ag, dg, infos), [1.0, 0.0, -1.0])
    np.testing.assert_array_equal(timed.compute_reward(ag, dg, {"time": np.array([1.0, 1.0, 9.0])}), [-1.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match="copy_info_dict"):
        timed.compute_reward(ag, dg, [{}] * 3)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_autoreset(mode):
    vec = MotorVectorEnv(num_envs=6, max_steps=3, autoreset_mode=mode, seed=1)
    obs, info = vec.reset(seed=1)
    goals0 = obs["desired_goal"].copy()
    act = np.tile(np.array([[0.0, 1.0]], np.float32), (6, 1))
    for t in range(3):
        obs, r, term, trunc, info = vec.step(act)
        assert r.shape == (6,) and r.dtype == np.float32 and term.dtype == np.bool_
    assert (term | trunc).all()
    np.testing.assert_allclose(info["time"] if mode == "NextStep" else info["final_info"]["time"], 0.3, rtol=1e-6)
    if mode == "SameStep":
        assert info["_final_obs"].all() and (info["time"] == 0.0).all()
        np.testing.assert_allclose(info["final_obs"]["desired_goal"], goals0)
        assert not np.allclose(obs["desired_goal"], goals0)  # already the next episode
    obs, r, term, trunc, info = vec.step(act)
    assert not np.allclose(obs["desired_goal"], goals0)
    if mode == "NextStep":  # the reset step: fresh episode, no reward, the action ignored
        assert (r == 0).all() and not (term | trunc).any() and (info["time"] == 0.0).all()
        np.testing.assert_allclose(obs["achieved_goal"], 0.0)
    else:
        np.testing.assert_allclose(info["time"], 0.1, rtol=1e-6)


def test_vector_env_cpu_tensors_and_bad_mode():
    with pytest.raises(ConfigError, match="obs_mode"):
        MotorVectorEnv(num_envs=2, obs_mode="pixels")
    with pytest.raises(ConfigError, match="autoreset_mode"):
        MotorVectorEnv(num_envs=2, autoreset_mode="Disabled")


def test_sb3_her_replay_buffer_unchanged():
    """SB3's DDPG + HerReplayBuffer run on the wrapper as is; relabelled rewards are exactly
    compute_reward, and relabelled goals make rewards that random exploration never sees."""
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.her import HerReplayBuffer

    venv = make_vec_env(MotorGymEnv, n_envs=2, env_kwargs=dict(seed=0, max_steps=20))
    model = sb3.DDPG("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, learning_starts=100,
                     batch_size=64, buffer_size=2000, policy_kwargs=dict(net_arch=[16, 16]), seed=0,
                     replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"))
    model.learn(total_timesteps=300)
    rb = model.replay_buffer
    batch = rb.sample(512)
    ag = batch.next_observations["achieved_goal"].numpy()
    dg = batch.observations["desired_goal"].numpy()
    np.testing.assert_array_equal(batch.rewards.numpy()[:, 0], venv.env_method("compute_reward", ag, dg, None,
                                                                               indices=[0])[0])
    target = goal_conditioned_target(batch.observations["observation"], batch.observations["achieved_goal"],
                                     batch.observations["desired_goal"])
    assert torch.isfinite(target).all() and (target.norm(dim=-1) <= 1 + 1e-5).all()
    assert batch.rewards.mean() > 0.05


def test_bad_keywords_options_and_actions_are_one_line_errors():
    """The id fixes motor, world and task (gymnasium would let a keyword replace them silently);
    num_envs on a single env, unknown keywords or reset options, actions and poses of the wrong size,
    goals that do not broadcast: one ConfigError line each, not a TypeError or torch reshape error."""
    import gymnasium

    import mmtorchrl.envs.gym  # noqa: F401  (registers the ids)
    from mmtorchrl import ConfigError

    rid = "mmtorchrl/Rotor-SquareChannel-v0"
    cases = [(lambda: gymnasium.make(rid, motor="translator"), "motor: the id 'mmtorchrl/Rotor-SquareChannel-v0' is motor='rotor'"),
             (lambda: gymnasium.make(rid, task="localization"), "task: the id"),
             (lambda: gymnasium.make_vec(rid, num_envs=2, vectorization_mode="vector_entry_point", world="free_space"),
              "world: the id"),
             (lambda: gymnasium.make(rid, num_envs=4), "env keywords: unknown ['num_envs'] (a single env has one motor"),
             (lambda: gymnasium.make(rid, foo=3), "env keywords: unknown ['foo']; allowed: obs_mode")]
    env = gymnasium.make("mmtorchrl/Rotor-FreeSpace-v0")
    env.reset(seed=0)
    cases += [(lambda: env.step(np.zeros(2, np.float32)), "action: motor 'rotor' takes 1 value(s) per motor (w')"),
              (lambda: env.reset(options={"pose": [1.0, 2.0]}), "reset options: pose must hold 3 values per motor"),
              (lambda: env.reset(options={"foo": 1}), "reset options: unknown ['foo']; allowed: pose, desired_goal"),
              (lambda: env.unwrapped.compute_reward(np.zeros((3, 2)), np.zeros((4, 2)), {}),
               "compute_reward: achieved_goal (3, 2) and desired_goal (4, 2) do not broadcast")]
    for make, msg in cases:
        with pytest.raises(ConfigError) as e:
            make()
        assert str(e.value).startswith(msg) and "\n" not in str(e.value), str(e.value)
    same = gymnasium.make(rid, R=5.0, world="square_channel")  # the id's own values and R pass
    assert same.unwrapped.motor_env.meta["R"] == 5.0
