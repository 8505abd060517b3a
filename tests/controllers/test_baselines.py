"""Classical baselines: the policy interface, vectorisation, sanity floors of the paper's evaluation."""
import math

import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.controllers.baselines import make_baseline
from mmtorchrl.controllers.params import BaselineParams
from mmtorchrl.controllers.planner import GeodesicPlanner
from mmtorchrl.controllers.steering import ray_travel
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state
from mmtorchrl.names import parse_baseline


def _env(motor, n, R=None, world="free_space", task="navigation", seed=0, periodic=False):
    return MotorEnv(motor=motor, R=R, world=world, task=task, num_envs=n, max_steps=None, seed=seed,
                    periodic=periodic)


def _transport(motor, R=None, n=32, duration=10.0, seed=0):
    env = _env(motor, n, R, seed=seed)
    td = start_state(env, torch.zeros(3), torch.tensor([1000.0, 0.0]))
    steps = int(round(duration / 0.1))
    r = rollout(env, make_baseline(env), td, steps, record_every=steps, progress=False)
    return (r["poses"][-1, :, 0] / (duration * env.params.v_max)).mean().item()


@pytest.mark.parametrize("motor,R", [("full_control", 1.0), ("rotor", 3.0), ("translator", None)])
def test_policy_interface_bounds_and_meta(motor, R):
    env = _env(motor, 4, R, world="square_channel")  # random goals: one planner field each
    td = env.reset()
    pol = make_baseline(env)
    out = pol(td)
    a = out["action"]
    assert out is td and a.shape == (4, env.action_dim) and a.dtype == torch.float32
    assert a.device == env.device
    assert env.action_spec.is_in(a)
    for k in ("motor", "R", "world", "task", "W", "lam"):
        assert k in pol.meta
    assert pol.meta["motor"] == motor and pol.meta["baseline"].startswith("planner+")


def test_actions_do_not_depend_on_other_motors():
    """Vectorised over the batch, but each motor's action is its own (no batch coupling)."""
    env = _env("full_control", 4, world="cross_channel")
    td = env.reset()
    pol = make_baseline(env)
    full = pol(td.clone())["action"]
    for i in (0, 3):
        one = pol(td[i:i + 1].clone())["action"]
        assert torch.allclose(one, full[i:i + 1], atol=1e-6)


def test_ray_travel_stops_on_the_hold_circle():
    local = torch.tensor([[5.0, 0.0], [5.0, 4.0], [-1.0, 0.0]])
    t = ray_travel(local, 3.0)
    assert torch.allclose(t, torch.tensor([2.0, 5.0, 0.0]))  # [1]: misses the circle -> closest approach
    assert torch.allclose(ray_travel(torch.tensor([[5.0, 2.0]]), 3.0), torch.tensor([5.0 - math.sqrt(5.0)]))


def test_full_control_free_transport_beats_085():
    assert _transport("full_control", 1.0) > 0.85


def test_rotor_free_transport():
    assert _transport("rotor", 3.0) > 0.8


def test_translator_transport_near_the_orientation_limit():
    # uniform orientation caps it at v_max / pi = 0.318; the paper's learned translator reached 0.23
    v = _transport("translator", None, n=64, duration=20.0)
    assert 0.2 < v < 1 / math.pi + 0.03


@pytest.mark.parametrize("motor,R,world,limit", [("full_control", 1.0, "square_channel", 30.0),
                                                 ("rotor", 1.0, "cross_channel", 30.0)])
def test_channel_planner_reaches_the_end_of_the_channel(motor, R, world, limit):
    goal = (14.0, 105.0) if world == "square_channel" else (14.0, 115.0)
    env = _env(motor, 6, R, world=world)
    td = start_state(env, torch.tensor([14.0, 5.0, 0.0]), torch.tensor(goal))
    r = rollout(env, make_baseline(env), td, int(limit / 0.1), record_every=None, stop_on_arrival=True,
                progress=False)
    assert not torch.isnan(r["first_arrival"]).any()
    # a straight-line steer-to-target without the planner does not get through in that time
    env2 = _env(motor, 6, R, world=world)
    td = start_state(env2, torch.tensor([14.0, 5.0, 0.0]), torch.tensor(goal))
    r2 = rollout(env2, make_baseline(env2, "steer"), td, 100, record_every=None, progress=False)
    assert torch.isnan(r2["first_arrival"]).all()


def test_translator_descent_moves_only_when_the_step_lowers_the_distance_to_go():
    """In the square channel's open lane at x = 14 (between the lanes of squares), goal far up +y:
    facing +y the descent rule propels at full speed, facing -y it stays (facing across the channel
    only the action bounds are checked); the cone rule (the old default) is still there on request."""
    env = _env("translator", 3, world="square_channel")
    pol = make_baseline(env)
    assert pol.meta["baseline"] == "planner+descent" and make_baseline(env, translator_rule="cone").meta["baseline"] == "planner+cone"
    pose = torch.tensor([[14.0, 5.0, math.pi / 2], [14.0, 5.0, -math.pi / 2], [14.0, 5.0, 0.0]])
    td = start_state(env, pose, torch.tensor([14.0, 105.0]))
    a = pol(td)["action"][:, 0]
    assert a[0] == 1.0 and a[1] == 0.0, a
    assert 0.0 <= a[2] <= 1.0
    with pytest.raises(ConfigError, match="baseline.translator_rule: unknown 'spin'; allowed: descent, cone"):
        make_baseline(env, translator_rule="spin")


def test_geodesic_field_goes_around_obstacles():
    env = _env("full_control", 1, world="square_channel")
    pl = GeodesicPlanner(env.prepared_map, BaselineParams())
    goal = torch.tensor([[14.0, 105.0]])
    xy = torch.tensor([[14.0, 5.0]])
    wp, to_go = pl.waypoints(xy, goal)
    assert to_go.item() > 100.0 + 10.0  # the zig-zag is longer than the straight line
    assert env.prepared_map.clearance_at(wp).item() >= 2.0  # waypoints lie where a motor fits
    near, _ = pl.waypoints(torch.tensor([[14.0, 103.0]]), goal)
    assert torch.equal(near, goal)  # close to the goal the planner aims at the goal itself


def test_timed_full_control_arrives_at_or_after_Tc():
    env = _env("full_control", 64, task="timed_arrival", seed=1)
    td = start_state(env, torch.zeros(3), torch.tensor([20.0, 20.0]))
    r = rollout(env, make_baseline(env), td, 100, record_every=None, stop_on_arrival=True, progress=False)
    fa = r["first_arrival"]
    assert not torch.isnan(fa).any()
    assert (fa < 5.0 - 1e-6).float().mean() < 0.05
    assert fa.median() < 6.0


def test_timed_rotor_waits():
    env = _env("rotor", 32, R=1.0, task="timed_arrival", seed=2)
    td = start_state(env, torch.zeros(3), torch.tensor([20.0, 20.0]))
    r = rollout(env, make_baseline(env), td, 150, record_every=None, stop_on_arrival=True, progress=False)
    fa = r["first_arrival"]
    arrived = ~torch.isnan(fa)
    assert arrived.float().mean() >= 0.8
    assert (fa[arrived] >= 5.0 - 1e-6).float().mean() > 0.9


def test_parse_baseline_names():
    assert parse_baseline("baseline") == ("auto", None, None)
    assert parse_baseline("baseline:cone@translator") == ("cone", "translator", None)
    assert parse_baseline("baseline@rotor_R5") == ("auto", "rotor", 5.0)
    for bad in ("baseline:fly", "baseline@boat", "baselin"):
        with pytest.raises(ConfigError) as e:
            parse_baseline(bad)
        assert "\n" not in str(e.value)
    env = _env("rotor", 2)
    with pytest.raises(ConfigError):
        make_baseline(env, "planner")  # free space has no map
    with pytest.raises(ConfigError):
        make_baseline(env, turn_gian=1.0)


def test_pose_grid_reads_the_position_rounded_to_the_grid():
    """baseline.pose_grid = g: the baseline acts on its position rounded to a multiple of g (1 = the sensor's
    1a pixel), its heading exact; 0 (default) reads the exact pose; a negative or non-numeric grid is a one-line
    error."""
    env = _env("full_control", 3, world="cross_channel")
    pose = torch.tensor([[14.3, 14.4, 0.3], [12.6, 15.8, 1.2], [20.5, 16.2, -0.7]])  # free columns 12-19
    goal = torch.tensor([14.0, 115.0])
    exact, coarse = make_baseline(env), make_baseline(env, pose_grid=1.0)
    a_coarse = coarse(start_state(env, pose, goal))["action"]
    rounded = torch.cat([torch.round(pose[:, :2]), pose[:, 2:]], -1)
    assert torch.equal(a_coarse, exact(start_state(env, rounded, goal))["action"])
    assert not torch.equal(a_coarse, exact(start_state(env, pose, goal))["action"])
    half = make_baseline(env, pose_grid=0.5)(start_state(env, pose, goal))["action"]
    rounded = torch.cat([torch.round(pose[:, :2] * 2) / 2, pose[:, 2:]], -1)
    assert torch.equal(half, exact(start_state(env, rounded, goal))["action"])
    for bad in (-1.0, "fine"):
        with pytest.raises(ConfigError, match="baseline.pose_grid"):
            make_baseline(env, pose_grid=bad)


def test_make_baseline_names_unknown_and_bad_fields_as_the_baseline_node():
    env = MotorEnv(motor="rotor", num_envs=2)
    with pytest.raises(ConfigError, match=r"^baseline: unknown \['bogus'\]; allowed: "):
        make_baseline(env, "steer", bogus=1)
    with pytest.raises(ConfigError, match=r"^baseline\.translator_rule: unknown 'spin'"):
        make_baseline(env, "steer", translator_rule="spin")
