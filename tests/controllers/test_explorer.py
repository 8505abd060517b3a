"""baseline:explorer: the planner on the obstacles the motor's own sensor crops have shown it."""
import math

import numpy as np
import pytest
import torch

from mmtorchrl import ConfigError
from mmtorchrl.controllers.baselines import make_baseline
from mmtorchrl.controllers.explorer import known_map, seen_pixels
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state
from mmtorchrl.physics.maps import prepare_map
from mmtorchrl.physics.sensor import sensor_crop

MAZE = dict(family="maze", corridor=6.0, seed=7, height=40, width=60)


def _map_file(tmp_path, grid, name="m.npy"):
    path = tmp_path / name
    np.save(path, grid.astype(np.uint8))
    return str(path)


def _poses(omap, n, seed=0):
    g = torch.Generator().manual_seed(seed)
    H, W = omap.shape
    return torch.stack([torch.rand(n, generator=g) * (H - 1), torch.rand(n, generator=g) * (W - 1),
                        (torch.rand(n, generator=g) * 2 - 1) * math.pi], -1)


@pytest.mark.parametrize("periodic", [False, True])
def test_seen_pixels_are_the_pixels_the_crop_reads(periodic):
    from mmtorchrl.physics.maps import square_channel

    omap = prepare_map(square_channel(periodic), periodic=periodic)
    pose = _poses(omap, 16)
    pose[:4, 1] += 3 * omap.shape[1]  # far along y: a periodic map wraps, any other reads the outside
    crop = sensor_crop(omap, pose, 30, backend="torch").reshape(16, -1)
    i, j, inside = seen_pixels(omap, pose, 30)
    assert torch.equal(crop[inside], omap.grid[i[inside], j[inside]])
    assert bool((crop[~inside] == 1).all())  # outside the map: obstacles
    assert bool(inside.any()) and (periodic or not bool(inside[:4].any()))


@pytest.mark.parametrize("periodic", [False, True])
def test_the_whole_map_known_is_the_prepared_map_and_updates_equal_a_full_rebuild(periodic):
    from mmtorchrl.physics.maps import cross_channel

    true = prepare_map(cross_channel(periodic), periodic=periodic)
    full = known_map(true.grid.clone(), true)
    assert torch.equal(full.padded, true.padded) and torch.equal(full.clearance, true.clearance)
    # reveal the map crop by crop, updating only near what changed: the same as building it anew each time
    known = torch.zeros_like(true.grid)
    omap, updates = known_map(known, true), 0
    for pose in _poses(true, 12, seed=1):
        i, j, inside = seen_pixels(true, pose[None], 30)
        i, j = i[inside], j[inside]
        new = (true.grid[i, j] == 1) & (known[i, j] == 0)
        if not bool(new.any()):
            continue
        known[i[new], j[new]] = 1
        box = (int(i[new].min()), int(i[new].max()) + 1), (int(j[new].min()), int(j[new].max()) + 1)
        omap, updates = known_map(known.clone(), true, omap, *box), updates + 1
        assert torch.equal(omap.clearance, known_map(known.clone(), true).clearance)
    assert updates >= 3


def test_it_acts_on_what_it_has_seen_only(tmp_path):
    """A wall across the way, far ahead and outside the first crop: the planner's way goes round it at
    once, the explorer's straight to the goal, as on the map without the wall, and it acts the same."""
    open_ = np.zeros((40, 90), dtype=np.uint8)
    walled = open_.copy()
    walled[:30, 60] = 1  # the gap is at x >= 30
    start = torch.tensor([[10.0, 5.0, 0.0]])
    goal = torch.tensor([10.0, 85.0])
    action, to_go = {}, {}
    for name, grid in (("open", open_), ("walled", walled)):
        env = MotorEnv("full_control", world=_map_file(tmp_path, grid, f"{name}.npy"), num_envs=1, max_steps=None)
        for kind in ("explorer", "planner"):
            policy = make_baseline(env, kind)
            action[name, kind] = policy(start_state(env, start, goal)).get("action")
            planner = (policy.policies[0] if kind == "explorer" else policy).planner
            to_go[name, kind] = float(planner.waypoints(start[:, :2], goal[None])[1])
    assert torch.equal(action["open", "explorer"], action["walled", "explorer"])
    assert to_go["walled", "explorer"] == to_go["open", "explorer"] == to_go["open", "planner"]
    assert to_go["walled", "planner"] > to_go["open", "planner"] + 10


def test_knowing_the_whole_map_it_is_the_planner(tmp_path):
    """A crop wider than the map shows all of it at the first step: from then on the same actions."""
    grid = np.zeros((20, 24), dtype=np.uint8)
    grid[5:15, 10:13] = 1
    env = MotorEnv("rotor", R=1.0, world=_map_file(tmp_path, grid), num_envs=4, max_steps=None, sensor_size=64, seed=2)
    explorer, planner = make_baseline(env, "explorer"), make_baseline(env, "planner")
    assert explorer.meta["baseline"] == "explorer+steer" and planner.meta["baseline"] == "planner+steer"
    td = start_state(env, torch.tensor([[10.0, 2.0, 0.0]]).expand(4, 3), torch.tensor([10.0, 21.0]))
    for _ in range(30):
        a = explorer(td.clone()).get("action")
        assert torch.equal(explorer.known, torch.as_tensor(grid, dtype=torch.bool).expand(4, -1, -1))
        assert torch.equal(a, planner(td.clone()).get("action"))
        td = env.step(td.set("action", a))["next"]


def test_memory_grows_within_an_episode_and_clears_at_its_start():
    env = MotorEnv("full_control", world="random", world_options=MAZE, num_envs=3, max_steps=None, seed=0)
    explorer = make_baseline(env, "explorer")
    td = env.reset()
    seen = []
    for _ in range(15):
        td = env.step(explorer(td))["next"]
        seen.append(explorer.known.sum((1, 2)))
    counts = torch.stack(seen)
    assert bool((counts[1:] >= counts[:-1]).all()) and bool((counts[-1] > counts[0]).all())
    assert bool((explorer.known <= env.prepared_map.grid.bool()).all())  # only obstacles it saw
    td["step_count"][1] = 0  # motor 1 starts a new episode: it forgets, the others keep theirs
    explorer(td)
    after = explorer.known.sum((1, 2))
    assert after[0] == counts[-1, 0] and after[2] == counts[-1, 2] and after[1] < counts[-1, 1]


@pytest.mark.slow
def test_it_finds_the_way_through_mazes_it_has_never_seen():
    env = MotorEnv("full_control", world="random", world_options={**MAZE, "maps": 2}, num_envs=4, max_steps=None,
                   seed=1)
    explorer = make_baseline(env, "explorer")
    assert explorer.meta["maps"] == 2
    r = rollout(env, explorer, env.reset(), 600, record_every=None, stop_on_arrival=True, progress=False)
    assert not bool(torch.isnan(r["first_arrival"]).any()), r["first_arrival"]


def test_it_needs_a_map_and_is_built_by_make_baseline():
    from mmtorchrl.controllers.baselines import BaselinePolicy
    from mmtorchrl.eval.protocols import resolve_policy

    env = MotorEnv("full_control", num_envs=2)
    with pytest.raises(ConfigError, match=r"^baseline:explorer needs a map world \(square_channel, cross_channel, "
                                          r"world=random or a map file\); in free space it is baseline:steer$"):
        make_baseline(env, "explorer")
    with pytest.raises(ConfigError, match=r"^baseline kind 'explorer' is built by make_baseline\(env, 'explorer'\)$"):
        BaselinePolicy(env, "explorer")
    assert resolve_policy("baseline:explorer@rotor_R1").label == "rotor R=1 (explorer)"


def test_it_demonstrates_for_imitation_with_the_step_count_it_resets_on():
    from omegaconf import OmegaConf

    from mmtorchrl.agents.imitation import make_demonstrator

    env = MotorEnv("full_control", world="random", world_options={**MAZE, "maps": 2}, num_envs=2, max_steps=None)
    demo = make_demonstrator(OmegaConf.create({"imitation": {"demonstrator": "explorer"}}), env)
    assert "step_count" in demo.in_keys
    td = env.reset()
    reference = make_baseline(env, "explorer")
    for _ in range(3):
        out = demo(td.clone())
        assert torch.equal(out["demo_action"], reference(td.clone())["action"])
        td = env.step(out)["next"]
    assert all(bool(p.known.any()) for p in demo.baseline.policies)


@pytest.mark.parametrize("family", ["maze", "obstacles", "periodic cross channel"])
def test_keeping_the_field_while_the_path_stays_clear_changes_no_action(family):
    """The explorer plans again only when what it newly sees comes near its path: the same actions, step by
    step, as planning again at every new obstacle, with fewer fields built (in a periodic channel too, whose
    field runs over unrolled copies of the map)."""
    from dataclasses import replace

    from mmtorchrl.controllers.baselines import BaselinePolicy, _OneMapView
    from mmtorchrl.controllers.explorer import ExplorerBaseline
    from mmtorchrl.controllers.params import BaselineParams

    if family == "periodic cross channel":
        env = MotorEnv("full_control", world="cross_channel", periodic=True, num_envs=3, max_steps=None, seed=4)
    else:
        opts = {**MAZE, "family": family} if family == "maze" else dict(family=family, seed=3, height=40, width=60)
        env = MotorEnv("full_control", world="random", world_options=opts, num_envs=3, max_steps=None, seed=4)
    built = {True: 0, False: 0}

    def planner_on(lazy):
        def make(omap):
            built[lazy] += 1
            return BaselinePolicy(_OneMapView(env, omap), "planner", replace(BaselineParams()))
        return make

    lazy, eager = ExplorerBaseline(env, planner_on(True)), ExplorerBaseline(env, planner_on(False), lazy=False)
    td = env.reset()
    if env.periodic:  # three periods along y: the path's columns lie on a copy, the seen pixels on the map
        y0 = 5.0 + 3 * env.prepared_map.shape[1]
        td = start_state(env, torch.tensor([14.0, y0, 0.0]), torch.tensor([14.0, y0 + 100.0]))
    for _ in range(80):
        a = lazy(td.clone()).get("action")
        assert torch.equal(a, eager(td.clone()).get("action"))
        td = env.step(td.set("action", a))["next"]
    assert 0 < built[True] < built[False]
