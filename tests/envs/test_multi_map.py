"""Many maps in one batch (world=random, world.maps = K): motor i lives in map i % K.

Each motor's physics, sensor, start and goal are those of its own map alone. The comparisons with K
single-map runs are bit-identical (torch.equal), not merely close: a motor's pose stays in its own
map's frame, so the kernels do the same float operations on the same numbers whichever batch it is
in; the map index only picks which of the stacked tables a lookup reads.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from mmtorchrl.envs.motor_env import MotorEnv
from mmtorchrl.envs.worlds import make_obstacle_map, sample_start_goal
from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.generators import generate_map
from mmtorchrl.physics.integrators import draw_noise, free_space_step
from mmtorchrl.physics.maps import CONTACT, MapStack, ObstacleMap
from mmtorchrl.physics.motors import action_to_controls
from mmtorchrl.physics.obstacles import channel_step, is_valid_position, wall_violations
from mmtorchrl.physics.sensor import sensor_crop

ROOT = Path(__file__).resolve().parents[2]
K = 3
MAZE = dict(family="maze", corridor=6.0, seed=7, height=40, width=60)  # walls everywhere; the maps differ a lot


@pytest.fixture(scope="module")
def maps():
    """The K-map stack and the K single maps of the same seeds."""
    stack = make_obstacle_map("random", options={**MAZE, "maps": K})
    singles = [make_obstacle_map("random", options={**MAZE, "seed": MAZE["seed"] + k}) for k in range(K)]
    return stack, singles


def test_the_stack_holds_the_single_maps_of_consecutive_seeds(maps):
    stack, singles = maps
    assert isinstance(stack, MapStack) and len(stack) == K and stack.grid.shape[0] == K
    for k, one in enumerate(singles):
        assert np.array_equal(one.grid.numpy(), generate_map(**{**MAZE, "seed": MAZE["seed"] + k}))
        for f in ("grid", "padded", "clearance", "regions"):
            assert torch.equal(getattr(stack, f)[k], getattr(one, f)), f
    assert not torch.equal(stack.grid[0], stack.grid[1])
    one = make_obstacle_map("random", options={**MAZE, "maps": 1})  # one map: the plain ObstacleMap
    assert isinstance(one, ObstacleMap) and torch.equal(one.grid, singles[0].grid)


def test_a_mixed_stack_takes_the_families_in_turn():
    """world.family=mixed: map k is the map of family FAMILIES[k % 4] and seed seed + k; fewer than four
    maps cannot hold every family, a one-line error."""
    from mmtorchrl.names import FAMILIES

    size = dict(seed=11)
    stack = make_obstacle_map("random", options={**size, "family": "mixed", "maps": 5})
    assert len(stack) == 5
    for k in range(5):
        expected = generate_map(**{**size, "family": FAMILIES[k % 4], "seed": size["seed"] + k})
        h, w = expected.shape  # a maze is a few pixels smaller: the rest of its stack slot is obstacle
        assert np.array_equal(stack.grid[k, :h, :w].numpy(), expected), k
        assert bool(stack.grid[k, h:].all()) and bool(stack.grid[k, :, w:].all())
    assert stack.grid.shape[1:] == (60, 90) and stack.grid[2, :, 85:].all()  # the maze (k = 2) is filled out
    with pytest.raises(ConfigError, match=r"^world.family: mixed needs world.maps >= 4 .*got world.maps = 3$"):
        make_obstacle_map("random", options={**size, "family": "mixed", "maps": 3})


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_per_motor_map_physics_equals_single_map_physics_motor_by_motor(maps, backend):
    """The same Brownian kicks fed to a K-map step and to K single-map steps: bit-identical poses and
    sensor crops, every motor, every step; and the walls matter (the poses differ from free space)."""
    stack, singles = maps
    n = 101 if backend == "numba" else 31  # uneven batches: 34 + 33 + 33 or 11 + 10 + 10 motors
    index = stack.map_of(n)
    g = torch.Generator().manual_seed(3)
    env = MotorEnv(world="free_space", lam=2.0)  # its motor parameters: D_t 160, kicks beyond SEG_MIN_MOVE often
    p = env.params
    pose, _ = sample_start_goal(n, stack, 30.0, 1.0, g, "cpu")
    alone = [pose[index == k].clone() for k in range(K)]
    action = torch.stack([torch.rand(n, generator=g) * 2 - 1, torch.ones(n)], -1)  # a turn, full speed
    w, v = action_to_controls("full_control", action, p.v_max, p.w_max)
    touched = torch.zeros(n, dtype=torch.bool)
    for _ in range(12 if backend == "numba" else 3):
        noise = draw_noise(n, p, generator=g)
        free = free_space_step(pose, w, v, p, noise)
        pose = channel_step(pose, w, v, p, stack, noise=noise, backend=backend, index=index)
        touched |= (pose != free).any(-1)
        crops = sensor_crop(stack, pose, 30, backend=backend, index=index)
        for k, one in enumerate(singles):
            rows = index == k
            alone[k] = channel_step(alone[k], w[rows], v[rows], p, one, noise=noise[rows], backend=backend)
            assert torch.equal(alone[k], pose[rows])
            assert torch.equal(sensor_crop(one, alone[k], 30, backend=backend), crops[rows])
    assert touched.float().mean() > 0.5  # most motors met a wall


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_sensor_crops_are_the_single_maps_crops_anywhere(maps, backend):
    """Poses all over each map, near its edges and outside it: the crop is the single map's."""
    stack, singles = maps
    H, W = stack.shape
    g = torch.Generator().manual_seed(5)
    n = 300
    pose = torch.stack([torch.rand(n, generator=g) * (H + 20) - 10, torch.rand(n, generator=g) * (W + 20) - 10,
                        (torch.rand(n, generator=g) * 2 - 1) * np.pi], -1)
    index = torch.randint(K, (n,), generator=g)
    crops = sensor_crop(stack, pose, 30, backend=backend, index=index)
    for k, one in enumerate(singles):
        rows = index == k
        assert torch.equal(crops[rows], sensor_crop(one, pose[rows], 30, backend=backend))
    assert crops.float().mean() > 0.2 and (crops == 0).any()


def test_the_env_steps_each_motor_in_its_own_map_like_a_single_map_env():
    """MotorEnv wiring, brownian=False and fixed actions: a K-map env and K single-map envs started from
    the same poses give the same poses, sensors, rewards and done flags, motor by motor."""
    n, k_maps = 7, 2
    kw = dict(motor="full_control", brownian=False, max_steps=None, backend="numba")
    env = MotorEnv(world="random", num_envs=n, world_options={**MAZE, "maps": k_maps}, **kw)
    assert env.map_index.tolist() == [i % k_maps for i in range(n)]
    td = env.reset()
    g = torch.Generator().manual_seed(1)
    action = torch.stack([torch.rand(n, generator=g) * 2 - 1, torch.ones(n)], -1)
    alone, tds = [], []
    for k in range(k_maps):
        rows = env.map_index == k
        one = MotorEnv(world="random", num_envs=int(rows.sum()), world_options={**MAZE, "seed": MAZE["seed"] + k}, **kw)
        start = TensorDict(pose=td["pose"][rows], desired_goal=td["desired_goal"][rows], batch_size=[int(rows.sum())])
        alone.append(one)
        tds.append(one.reset(start))
    for _ in range(8):
        td["action"] = action
        td = env.step(td)["next"]
        for k, one in enumerate(alone):
            rows = env.map_index == k
            tds[k]["action"] = action[rows]
            tds[k] = one.step(tds[k])["next"]
            for key in ("pose", "sensor", "target", "reward", "done"):
                assert torch.equal(tds[k][key], td[key][rows]), key


def test_starts_and_goals_lie_in_each_motors_own_map(maps):
    stack, _ = maps
    n = 600
    g = torch.Generator().manual_seed(2)
    index = stack.map_of(n)
    start, goal = sample_start_goal(n, stack, 40.0, 5.0, g, "cpu")
    assert ((goal - start[:, :2]).norm(dim=-1) >= 5.0 - 1e-4).all()
    for k, one in enumerate(stack.maps):
        rows = index == k
        for xy in (start[rows, :2], goal[rows]):
            assert (one.region_at(xy) == 1).all() and (one.clearance_at(xy) >= CONTACT).all()
        other = stack.maps[(k + 1) % K]  # the maps differ: many of these would not fit in the next one
        assert not is_valid_position(other, start[rows, :2]).all()
    # a partial reset draws each reset motor in its own map (its index in the batch, not in the reset)
    env = MotorEnv(world="random", num_envs=9, world_options={**MAZE, "maps": K})
    mask = torch.tensor([False, True, True, False, False, True, False, True, True])
    for _ in range(5):
        out = env.reset(TensorDict(_reset=mask[:, None], batch_size=[9]))
        for i in torch.nonzero(mask).squeeze(1).tolist():
            one = env.prepared_map.maps[i % K]
            assert one.region_at(out["pose"][i, :2]) == 1 and one.region_at(out["desired_goal"][i]) == 1


def test_a_given_start_must_fit_in_the_motors_own_map(maps):
    stack, _ = maps
    env = MotorEnv(world="random", num_envs=2, world_options={**MAZE, "maps": 2})
    g = torch.Generator().manual_seed(4)
    fits0 = sample_start_goal(400, stack.maps[0], 30.0, 1.0, g, "cpu")[0]
    bad1 = fits0[~is_valid_position(stack.maps[1], fits0[:, :2])][0]
    ok1 = sample_start_goal(1, stack.maps[1], 30.0, 1.0, g, "cpu")[0][0]
    env.reset(TensorDict(pose=torch.stack([fits0[0], ok1]), batch_size=[2]))
    with pytest.raises(ConfigError, match=r"\(env 1\) lies inside an obstacle"):
        env.reset(TensorDict(pose=torch.stack([fits0[0], bad1]), batch_size=[2]))


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_motors_driven_at_walls_never_leave_their_map(backend):
    """Full speed with turns at lambda = 2 (D_t ~ 100x the default: long kicks) in mazes and porous media:
    no motor overlaps an obstacle, passes a wall or leaves its own map."""
    for options in ({**MAZE, "maps": K}, {"family": "porous", "porosity": 0.75, "seed": 11, "maps": K}):
        env = MotorEnv(world="random", num_envs=48, world_options=options, lam=2.0, max_steps=None, backend=backend,
                       seed=3)
        td = env.reset()
        start = td["pose"].clone()
        g = torch.Generator().manual_seed(0)
        for t in range(30 if backend == "numba" else 8):
            before = td["pose"].clone()
            td["action"] = torch.stack([torch.rand(48, generator=g) * 2 - 1, torch.ones(48)], -1)
            td = env.step(td)["next"]
            for ref in (before, start):
                bad = wall_violations(env.prepared_map, td["pose"], ref, index=env.map_index)
                assert not any(bool(m.any()) for m in bad.values()), (options["family"], t, bad)
            assert env.prepared_map.in_bounds(td["pose"][:, :2]).all()
        assert ((td["pose"] - start)[:, :2].norm(dim=-1) > 3).float().mean() > 0.5  # they moved


def test_wall_violations_checks_each_motor_in_its_own_map(maps):
    """The independent check would notice a motor standing in another map's free space but in its own
    map's wall: it is not trivially satisfied by the stack."""
    stack, _ = maps
    g = torch.Generator().manual_seed(6)
    pose = sample_start_goal(200, stack.maps[0], 30.0, 1.0, g, "cpu")[0]
    inside1 = ~is_valid_position(stack.maps[1], pose[:, :2])
    index = torch.where(inside1, 1, 0)
    bad = wall_violations(stack, pose, index=index)
    assert inside1.any() and torch.equal(bad["inside_obstacle"] | bad["beyond_wall"], inside1)


@pytest.mark.parametrize("maps_value", [0, -2, 2.5, "two", True, None])
def test_bad_maps_are_one_line_naming_world_maps(maps_value):
    with pytest.raises(ConfigError) as info:
        MotorEnv(world="random", world_options={"maps": maps_value})
    assert str(info.value).startswith("world.maps: must be an integer >= 1") and "\n" not in str(info.value)


def test_hydra_world_maps_and_meta_record_them():
    from hydra import compose, initialize_config_dir

    from mmtorchrl.envs.factory import make_env

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("config", overrides=["world=random", "world.maps=2", "world.seed=4", "env.num_envs=4",
                                           "world.height=30", "world.width=40"])
        default = compose("config", overrides=["world=random"])
    assert default.world.maps == 1
    env = make_env(cfg)
    assert env.meta["world_options"]["maps"] == 2 and env.meta["world_options"]["seed"] == 4
    assert isinstance(env.prepared_map, MapStack) and env.obstacle_map.shape[0] == 2
    assert np.array_equal(env.obstacle_map[1].numpy(), generate_map(seed=5, height=30, width=40))
    td = env.reset()
    td["action"] = env.action_spec.rand()
    assert torch.isfinite(env.step(td)["next", "pose"]).all()
    with pytest.raises(ConfigError, match="takes no settings"):
        MotorEnv(world="square_channel", world_options={"maps": 2})


def test_the_benchmark_times_one_map_and_per_motor_maps():
    import importlib.util

    spec = importlib.util.spec_from_file_location("sim_throughput", ROOT / "benchmarks" / "sim_throughput.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.bench_maps(2, [4], 0.01, "cpu")
    assert [r[0] for r in rows] == ["random", "random:2"] and all(min(r[2:]) > 0 for r in rows)


@pytest.mark.parametrize("motor", [pytest.param("full_control", marks=pytest.mark.slow), "translator"])
def test_a_planner_in_a_stack_acts_as_the_planner_of_each_motors_own_map(motor):
    """A baseline with world.maps > 1 is one planner per map: on a stack env's batch it gives, motor by motor,
    the action the planner of a single-map env gives for the same pose and goal (the translator's descent rule
    steps each motor through its own map's physics), and driving the stack it reaches the goals."""
    from mmtorchrl.controllers.baselines import make_baseline

    n, k_maps = 6, 2
    kw = dict(motor=motor, max_steps=None, backend="numba")
    env = MotorEnv(world="random", num_envs=n, world_options={**MAZE, "maps": k_maps}, seed=3, **kw)
    planner = make_baseline(env, "planner")
    assert planner.meta["maps"] == k_maps
    td = env.reset()
    action = planner(td.clone()).get("action")
    for k in range(k_maps):
        rows = env.map_index == k
        one = MotorEnv(world="random", num_envs=int(rows.sum()), world_options={**MAZE, "seed": MAZE["seed"] + k}, **kw)
        start = TensorDict(pose=td["pose"][rows], desired_goal=td["desired_goal"][rows], batch_size=[int(rows.sum())])
        assert torch.equal(make_baseline(one, "planner")(one.reset(start)).get("action"), action[rows])
    if motor == "full_control":  # the planner arrives in every maze of the stack (the translator is too slow here)
        arrived = torch.zeros(n, dtype=torch.bool)
        for _ in range(400):
            td = env.step(planner(td))["next"]
            arrived |= td["terminated"].reshape(-1)
            if bool(arrived.all()):
                break
        assert bool(arrived.all()), arrived


def test_the_classical_controllers_refuse_a_wrong_batch_and_the_channel_dp_in_a_stack():
    from mmtorchrl.controllers.baselines import make_baseline

    env = MotorEnv("full_control", num_envs=4, world="random", world_options={"maps": 2}, seed=0)
    with pytest.raises(ConfigError, match=r"^world.maps: the channel DP solves one channel, the env has 2 maps; "
                                          r"allowed there: the other baseline kinds \(auto, "):
        make_baseline(env, "dp")
    planner = make_baseline(env, "planner")
    with pytest.raises(ConfigError, match=r"^baseline: with world.maps > 1 it acts on the env's whole batch of 4 "
                                          r"motors \(each in its own map\); got a batch of \(2,\)$"):
        planner(env.reset()[:2])
