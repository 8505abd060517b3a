"""MotorEnv: specs, tasks, resets, collector, seeding, devices."""
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from mmtorchrl.envs import MotorEnv, TaskSpec, goal_outcome
from mmtorchrl.physics import is_valid_position

MOTORS = ["full_control", "rotor", "translator"]
WORLDS = ["free_space", "square_channel", "cross_channel"]
TASKS = ["navigation", "localization", "timed_arrival"]


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("world", WORLDS)
@pytest.mark.parametrize("motor", MOTORS)
def test_check_env_specs_every_combination(motor, world, task):
    env = MotorEnv(motor=motor, world=world, task=task, num_envs=3, seed=1)
    check_env_specs(env, seed=0)
    assert env.action_spec.shape == (3, 2 if motor == "full_control" else 1)
    assert (env.obstacle_map is None) == (world == "free_space")


def test_documented_interface():
    env = MotorEnv(motor="rotor", R=3.0, world="square_channel", task="navigation",
                   num_envs=256, lam=None, brownian=True, max_steps=100, device="cpu", seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    td = env.step(td)
    assert td["next", "pose"].shape == (256, 3)
    assert torch.equal(td["next", "achieved_goal"], td["next", "pose"][:, :2])
    assert td["next", "desired_goal"].shape == (256, 2)
    assert td["next", "sensor"].shape == (256, 1, 30, 30)
    assert env.params.D_t == pytest.approx(1.33)
    assert is_valid_position(env.prepared_map, td["next", "pose"][:, :2]).all()


def test_goal_outcome_rewards_per_task():
    pose = torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [3.0, 0.0, 0.0]])
    goal = torch.zeros(3, 2)
    early, late = torch.full((3, 1), 1.0), torch.full((3, 1), 6.0)
    r, term, _ = goal_outcome(pose, goal, early, TaskSpec("navigation"))
    assert r.squeeze().tolist() == [1.0, 1.0, 0.0] and term.squeeze().tolist() == [True, True, False]
    r, term, _ = goal_outcome(pose, goal, early, TaskSpec("localization"))
    assert r.squeeze().tolist() == [1.0, 1.0, 0.0] and not term.any()
    r, term, _ = goal_outcome(pose, goal, early, TaskSpec("timed_arrival", T_c=5.0))
    assert r.squeeze().tolist() == [-1.0, -1.0, 0.0] and term.squeeze().tolist() == [True, True, False]
    r, _, _ = goal_outcome(pose, goal, late, TaskSpec("timed_arrival", T_c=5.0))
    assert r.squeeze().tolist() == [1.0, 1.0, 0.0]
    # boundary: exactly at the threshold is not arrived (strict <)
    r, _, _ = goal_outcome(torch.tensor([[1.0, 0.0, 0.0]]), torch.zeros(1, 2), early[:1], TaskSpec("navigation"))
    assert r.item() == 0.0


def test_navigation_episode_ends_on_arrival_and_truncates_at_max_steps():
    env = MotorEnv(motor="full_control", num_envs=2, brownian=False, max_steps=7, seed=0)
    td = env.reset(TensorDict(pose=torch.zeros(2, 3), desired_goal=torch.tensor([[4.5, 0.0], [0.0, 50.0]]),
                              batch_size=[2]), set_state=True)
    dones = []
    for k in range(7):
        td["action"] = torch.tensor([[0.0, 1.0], [0.0, 0.0]])
        out = env.step(td)
        dones.append((out["next", "terminated"].squeeze(-1).tolist(), out["next", "truncated"].squeeze(-1).tolist(),
                      out["next", "reward"].squeeze(-1).tolist()))
        td = out["next"]
    # motor 0 advances 2a per step: |x - 4.5| < 1 at step 2 (x = 4)
    assert dones[1] == ([True, False], [False, False], [1.0, 0.0])
    assert [d[1][1] for d in dones] == [False] * 6 + [True]  # motor 1 truncated exactly at max_steps
    assert td["time"][1].item() == pytest.approx(0.7)


def test_reset_with_given_state_with_or_without_set_state_flag_but_not_on_partial_reset():
    env = MotorEnv(motor="full_control", num_envs=2, brownian=False, seed=0)
    pose = torch.tensor([[1.0, 2.0, 0.5], [-3.0, 4.0, -1.0]])
    goal = torch.tensor([[5.0, 2.0], [0.0, 0.0]])
    for kw in ({}, {"set_state": True}):  # the documented call env.reset(TensorDict(pose=..., desired_goal=...))
        td = env.reset(TensorDict(pose=pose, desired_goal=goal, batch_size=[2]), **kw)
        assert torch.equal(td["pose"], pose) and torch.equal(td["desired_goal"], goal)
        assert torch.allclose(td["target"][0], torch.tensor([4.0 * math.cos(0.5), -4.0 * math.sin(0.5)]), atol=1e-5)
    # a collector's partial reset carries the old pose along with "_reset": only masked envs get new episodes
    td = env.reset(TensorDict(pose=pose, desired_goal=goal, _reset=torch.tensor([[True], [False]]), batch_size=[2]))
    assert not torch.equal(td["pose"][0], pose[0])


def test_timed_arrival_observes_time_and_penalises_early_arrival():
    env = MotorEnv(motor="full_control", task="timed_arrival", num_envs=1, brownian=False, seed=0)
    td = env.reset(TensorDict(pose=torch.zeros(1, 3), desired_goal=torch.tensor([[2.0, 0.0]]), batch_size=[1]),
                   set_state=True)
    td["action"] = torch.tensor([[0.0, 1.0]])
    out = env.step(td)
    assert out["next", "reward"].item() == -1.0 and out["next", "done"].item()
    assert out["next", "time"].item() == pytest.approx(0.1)


@pytest.mark.parametrize("world", ["free_space", "square_channel"])
def test_reset_samples_valid_starts_and_goals_within_max_distance(world):
    env = MotorEnv(motor="rotor", world=world, num_envs=512, seed=3)
    env.max_target_distance = 10.0
    td = env.reset()
    d = (td["desired_goal"] - td["pose"][:, :2]).norm(dim=-1)
    assert (d >= 1.0 - 1e-5).all() and (d <= 10.0 + 1e-4).all()
    assert d.std() > 1.0  # spread, not a constant
    if env.prepared_map is not None:
        assert is_valid_position(env.prepared_map, td["pose"][:, :2]).all()
        assert is_valid_position(env.prepared_map, td["desired_goal"]).all()
    assert not td["done"].any()


def _bfs_regions(free, periodic):
    """Reference labelling: breadth-first search over 8-neighbours, one cell at a time."""
    from collections import deque

    H, W = free.shape
    lab, n = np.zeros((H, W), int), 0
    for i in range(H):
        for j in range(W):
            if free[i, j] and not lab[i, j]:
                n += 1
                lab[i, j], todo = n, deque([(i, j)])
                while todo:
                    a, b = todo.popleft()
                    for x in (a - 1, a, a + 1):
                        for y in (b - 1, b, b + 1):
                            y = y % W if periodic else y
                            if 0 <= x < H and 0 <= y < W and free[x, y] and not lab[x, y]:
                                lab[x, y] = n
                                todo.append((x, y))
    return lab


def test_connected_regions_equal_a_flood_fill_and_are_ordered_by_size():
    from mmtorchrl.physics.maps import connected_regions

    rng = np.random.default_rng(0)
    for _ in range(300):
        H, W = rng.integers(1, 30, 2)
        free, periodic = rng.random((H, W)) < rng.uniform(0.3, 0.7), bool(rng.integers(2))
        ours, ref = connected_regions(free, periodic), _bfs_regions(free, periodic)
        assert ((ours > 0) == free).all()
        # the same partition: every region of one is exactly one region of the other
        assert len(set(zip(ours[free].tolist(), ref[free].tolist()))) == ours.max() == ref.max()
        sizes = np.bincount(ours[free])[1:]
        assert (np.diff(sizes) <= 0).all()
    ring = np.zeros((3, 6), bool)
    ring[:, 0] = ring[:, 5] = True  # two columns joined only across the wrap
    assert connected_regions(ring, periodic=True).max() == 1 and connected_regions(ring).max() == 2


@pytest.mark.parametrize("world", ["square_channel", "cross_channel"])
@pytest.mark.parametrize("periodic", [False, True])
def test_shipped_channels_are_one_region(world, periodic):
    from mmtorchrl.envs import make_obstacle_map

    assert make_obstacle_map(world, periodic=periodic).num_regions == 1


def test_a_map_split_by_a_wall_draws_starts_and_goals_in_one_region(tmp_path):
    """A wall across a user map leaves two rooms that a motor cannot cross between: every episode
    starts and ends in the larger one (before: start and goal could be drawn in different rooms,
    an episode no controller can finish), with a warning that says so."""
    grid = np.zeros((40, 60), np.uint8)
    grid[:, 35] = 1  # rooms y < 35 (larger) and y > 35
    path = tmp_path / "two_rooms.npy"
    np.save(path, grid)
    with pytest.warns(UserWarning, match="split into 2 regions"):
        env = MotorEnv(motor="full_control", world=str(path), num_envs=2048, seed=0)
    env.max_target_distance = 60.0
    for _ in range(3):
        td = env.reset()
        assert (td["pose"][:, 1] < 35).all() and (td["desired_goal"][:, 1] < 35).all()
        assert (env.prepared_map.region_at(td["desired_goal"]) == 1).all()
        assert is_valid_position(env.prepared_map, td["desired_goal"]).all()


def test_min_target_distance_keeps_targets_far():
    env = MotorEnv(motor="full_control", num_envs=512, seed=3, min_target_distance=60.0, max_target_distance=90.0)
    td = env.reset()
    d = (td["desired_goal"] - td["pose"][:, :2]).norm(dim=-1)
    assert (d >= 60.0 - 1e-4).all() and (d <= 90.0 + 1e-4).all() and d.std() > 5.0
    env.max_target_distance = 10.0  # below the minimum: every target at the minimum
    d = env.reset()["desired_goal"].norm(dim=-1)  # free space starts at the origin
    assert torch.allclose(d, torch.full_like(d, 60.0), atol=1e-3)
    assert MotorEnv(num_envs=1).min_target_distance == 1.0  # default: the arrival threshold


def test_partial_reset_only_touches_masked_envs():
    env = MotorEnv(motor="full_control", world="square_channel", num_envs=6, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    td = env.step(td)["next"]
    before = td.clone()
    mask = torch.tensor([True, False, True, False, False, False])[:, None]
    td.set("_reset", mask)
    after = env.reset(td)
    keep = ~mask.squeeze(-1)
    assert torch.equal(after["pose"][keep], before["pose"][keep])
    assert torch.equal(after["step_count"][keep], before["step_count"][keep])
    assert (after["step_count"][mask.squeeze(-1)] == 0).all()


def test_same_seed_same_rollout_and_different_seed_differs():
    def roll(seed):
        env = MotorEnv(motor="full_control", world="square_channel", num_envs=8, seed=seed)
        torch.manual_seed(0)  # the random policy of rollout() uses the global generator
        return env.rollout(20, break_when_any_done=False)["next", "pose"]

    assert torch.equal(roll(5), roll(5))
    assert not torch.equal(roll(5), roll(6))


def test_works_inside_torchrl_collector_and_keeps_every_motor_busy():
    from torchrl.collectors import Collector

    env = MotorEnv(motor="full_control", num_envs=16, max_steps=10, seed=0)
    env.max_target_distance = 3.0
    col = Collector(env, None, frames_per_batch=16 * 25, total_frames=16 * 50)
    n_batches = 0
    for batch in col:
        n_batches += 1
        assert batch.shape == (16, 25)
        sc = batch["step_count"]
        assert sc.max() <= 9  # truncation at 10 steps -> reset
        assert (batch["next", "done"].sum(dim=1) >= 2).all()  # every motor finished >= 2 episodes
        # after each done the next root step_count restarts at 0
        done = batch["next", "done"][:, :-1, 0]
        assert (sc[:, 1:, 0][done] == 0).all()
    col.shutdown()
    assert n_batches == 2


def test_localization_never_terminates_and_max_steps_none_never_truncates():
    """No propulsion at the target: the motor only diffuses, so the fraction of steps rewarded
    (inside the 1a circle) is, averaged over k = 1..300 control steps, 1 - exp(-1 / (4 D_t k t_c))."""
    n, steps = 2000, 300
    env = MotorEnv(motor="full_control", task="localization", num_envs=n, max_steps=None, seed=0)
    td = env.reset(TensorDict(pose=torch.zeros(n, 3), desired_goal=torch.zeros(n, 2), batch_size=[n]), set_state=True)
    rewards = []
    for _ in range(steps):
        td["action"] = torch.zeros(n, 2)  # (w', v') = (0, 0): no propulsion
        out = env.step(td)
        assert not out["next", "done"].any()
        rewards.append(out["next", "reward"])
        td = out["next"]
    frac = torch.cat(rewards).mean().item()
    t = torch.arange(1, steps + 1, dtype=torch.float64) * env.params.t_c
    theory = (1 - torch.exp(-env.task.threshold ** 2 / (4 * env.params.D_t * t))).mean().item()  # ~0.033
    assert frac == pytest.approx(theory, rel=0.1)


def test_reset_to_a_pose_inside_an_obstacle_is_refused():
    from mmtorchrl import ConfigError

    env = MotorEnv(world="square_channel", num_envs=1)
    with pytest.raises(ConfigError, match="inside an obstacle"):
        env.reset(TensorDict(pose=torch.tensor([[5.0, 5.0, 0.0]]), desired_goal=torch.zeros(1, 2), batch_size=[1]),
                  set_state=True)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
@pytest.mark.parametrize("world", ["free_space", "square_channel"])
def test_runs_on_cuda(world):
    env = MotorEnv(motor="rotor", world=world, num_envs=64, device="cuda")
    r = env.rollout(5)
    assert r.device.type == "cuda" and torch.isfinite(r["next", "pose"]).all()


def _drive(env, action, steps, pose=None):
    """Poses (steps+1, N, 3) of a MotorEnv driven with one fixed normalised action."""
    n = env.batch_size[0]
    pose = torch.zeros(n, 3, dtype=torch.float32) if pose is None else pose
    td = env.reset(TensorDict(pose=pose, desired_goal=torch.full((n, 2), 1e4), batch_size=[n]), set_state=True)
    poses = [td["pose"].clone()]
    for _ in range(steps):
        td["action"] = action.expand(n, -1).clone()
        td = env.step(td)["next"]
        poses.append(td["pose"].clone())
    return torch.stack(poses)


def test_action_mapping_of_each_motor_through_the_env():
    """The paper's Eqs. 1-3 as the env maps the normalised action: a noise-free rotor with w' = 1 circles
    with radius R (within 1%); a translator keeps its heading and advances v_max t_c per step;
    full-control (w', v') = (0, 1) advances v_max t_c; out-of-range actions act as the clipped ones."""
    R = 3.0
    rotor = MotorEnv("rotor", R=R, num_envs=1, brownian=False, max_steps=None)
    xy = _drive(rotor, torch.tensor([[1.0]]), 12)[:, 0, :2].double()  # 12 x 2a > 2 pi R: one full turn
    r = (xy - torch.tensor([0.0, R], dtype=torch.float64)).norm(dim=-1)
    assert ((r - R).abs() < 0.01 * R).all(), r

    trans = MotorEnv("translator", num_envs=1, brownian=False, max_steps=None)
    step = trans.params.step_length
    p = _drive(trans, torch.tensor([[1.0]]), 5, pose=torch.tensor([[0.0, 0.0, 0.7]]))[:, 0]
    assert torch.allclose(p[:, 2], torch.full((6,), 0.7))
    d = p[1:, :2] - p[:-1, :2]
    assert torch.allclose(d, step * torch.tensor([math.cos(0.7), math.sin(0.7)]).expand(5, 2), atol=1e-5)

    fc = MotorEnv("full_control", num_envs=1, brownian=False, max_steps=None)
    p = _drive(fc, torch.tensor([[0.0, 1.0]]), 3)[:, 0]
    assert torch.allclose(p[:, 0], torch.arange(4.0) * step, atol=1e-5) and (p[:, 1:] == 0).all()

    for motor, big, clipped in (("full_control", [[5.0, 7.0]], [[1.0, 1.0]]), ("full_control", [[-3.0, -2.0]], [[-1.0, 0.0]]),
                                ("rotor", [[-4.0]], [[-1.0]]), ("translator", [[9.0]], [[1.0]])):
        env = MotorEnv(motor, num_envs=1, brownian=False, max_steps=None)
        assert torch.equal(_drive(env, torch.tensor(big), 3), _drive(env, torch.tensor(clipped), 3)), motor


def test_brownian_switches_act_separately():
    """rotational noise only: each step is a path of length v_max t_c along a diffusing heading
    (displacement <= 2a, <|dr|^2> = 2 v^2/D_r^2 (D_r t - 1 + e^{-D_r t}), Var dtheta = 2 D_r t_c); translational only: the heading stays and the
    displacement about the drift has <|dr|^2> = 4 D_t t_c."""
    n = 4000
    rot = MotorEnv("full_control", num_envs=n, translational_noise=False, rotational_noise=True, max_steps=None, seed=1)
    p = _drive(rot, torch.tensor([[0.0, 1.0]]), 1)
    step = rot.params.step_length
    d = (p[1, :, :2] - p[0, :, :2]).norm(dim=-1)
    assert (d <= step + 1e-5).all()
    x = rot.params.D_r * rot.params.t_c  # end-to-end of a path of length v t_c with a diffusing heading
    assert (d ** 2).mean().item() == pytest.approx(2 * step ** 2 * (x - 1 + math.exp(-x)) / x ** 2, rel=0.01)
    dth = p[1, :, 2] - p[0, :, 2]
    assert dth.var().item() == pytest.approx(2 * rot.params.D_r * rot.params.t_c, rel=0.1)

    tr = MotorEnv("full_control", num_envs=n, translational_noise=True, rotational_noise=False, max_steps=None, seed=2)
    p = _drive(tr, torch.tensor([[0.0, 1.0]]), 1)
    assert (p[1, :, 2] == 0).all()
    dev = p[1, :, :2] - p[0, :, :2] - torch.tensor([tr.params.step_length, 0.0])
    assert (dev ** 2).sum(-1).mean().item() == pytest.approx(4 * tr.params.D_t * tr.params.t_c, rel=0.1)


def test_an_action_of_another_motors_size_is_a_one_line_error():
    """A rotor's policy output (w',) stepped in a full-control env is refused before the kernel."""
    from mmtorchrl import ConfigError

    env = MotorEnv("full_control", num_envs=3)
    td = env.reset()
    td["action"] = torch.zeros(3, 1)
    with pytest.raises(ConfigError, match=r"action: motor 'full_control' takes actions of size 2 \(w', v'\), got shape \(3, 1\)"):
        env.step(td)
