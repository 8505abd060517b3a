"""Generated worlds: seeded, at the requested porosity, with a free path across, usable as MotorEnv worlds."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from mmtorchrl.errors import ConfigError
from mmtorchrl.physics.generators import FAMILIES, MapSettings, endpoints, generate_map, prepared

ROOT = Path(__file__).resolve().parents[2]
CASES = {"obstacles": {}, "porous": {"porosity": 0.75}, "maze": {"corridor": 6.0}, "channel": {"porosity": 0.8}}


@pytest.mark.parametrize("family", FAMILIES)
def test_the_same_seed_gives_the_same_map_and_another_seed_another(family):
    a = generate_map(family=family, seed=4, **CASES[family])
    assert a.dtype == np.uint8 and set(np.unique(a)) <= {0, 1}
    assert np.array_equal(a, generate_map(family=family, seed=4, **CASES[family]))
    assert not np.array_equal(a, generate_map(family=family, seed=5, **CASES[family]))


@pytest.mark.parametrize("family,porosity", [("obstacles", 0.8), pytest.param("obstacles", 0.7, marks=pytest.mark.slow),
                                             ("porous", 0.85), pytest.param("porous", 0.75, marks=pytest.mark.slow)])
def test_the_free_fraction_is_the_porosity_asked_for(family, porosity):
    for seed in range(3):
        g = generate_map(family=family, porosity=porosity, seed=seed)
        # filling stops at the first obstacle that takes the free fraction to <= porosity: it overshoots by
        # at most one obstacle (a 4a-half-size square: 81 px of 5400)
        assert porosity - 0.016 <= float((g == 0).mean()) <= porosity + 1e-9


def test_a_channel_is_walled_and_its_inside_at_the_porosity():
    s = MapSettings(family="channel", porosity=0.8, channel_width=20.0, seed=1)
    g = generate_map(s)
    lo = (s.height - 20) // 2
    assert g[:lo].all() and g[lo + 20:].all()
    assert 0.8 - 0.016 <= float((g[lo:lo + 20] == 0).mean()) <= 0.8


def test_maze_corridors_are_as_wide_as_asked():
    g = generate_map(family="maze", corridor=6.0, seed=2)
    # every free pixel lies in a free 6x6 square (a corridor cell), so no passage is narrower than 6a
    free = g == 0
    covered = np.zeros_like(free)
    for i in range(g.shape[0] - 5):
        for j in range(g.shape[1] - 5):
            if free[i:i + 6, j:j + 6].all():
                covered[i:i + 6, j:j + 6] = True
    assert (covered | ~free)[1:-1, 1:-1].all()


@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_start_and_goal_are_joined_by_a_free_path_for_the_env_and_the_planner(family):
    from mmtorchrl.controllers.params import BaselineParams
    from mmtorchrl.controllers.planner import GeodesicPlanner

    for seed in range(2):
        g = generate_map(family=family, seed=seed, **CASES[family])
        omap = prepared(g)
        (sx, sy), (gx, gy) = endpoints(g, omap)
        assert sy <= 4 and gy >= g.shape[1] - 5  # the path runs across the map, side to side
        xy = torch.tensor([[sx, sy], [gx, gy]])
        assert omap.region_at(xy).tolist() == [1, 1]  # the env's own regions, where starts and targets are drawn
        f = GeodesicPlanner(omap, BaselineParams()).field((gx, gy), 0, g.shape[1])
        start = int(((f["pts"] - xy[0]).norm(dim=-1)).argmin())
        assert torch.isfinite(f["D"][start]), (family, seed)  # the planner's distance field finds the way


@pytest.mark.parametrize("options,field", [
    ({"porosity": 1.0}, "world.porosity"), ({"porosity": 0.0}, "world.porosity"), ({"porosity": float("nan")}, "world.porosity"),
    ({"family": "maze", "corridor": 3.0}, "world.corridor"), ({"family": "moon"}, "world.family"),
    ({"size_min": 3.0, "size_max": 2.0}, "world.size_max"), ({"height": 4}, "world.height"), ({"seed": -1}, "world.seed"),
    ({"colour": "red"}, "world.colour"), ({"family": "channel", "channel_width": 80.0}, "world.channel_width"),
    pytest.param({"family": "porous", "porosity": 0.4}, "world: no porous map with a free path", marks=pytest.mark.slow),
])
def test_bad_settings_are_one_line_naming_the_field(options, field):
    with pytest.raises(ConfigError) as info:
        generate_map(**options)
    assert str(info.value).startswith(field) and "\n" not in str(info.value)


def test_a_generated_world_from_hydra_and_motor_env_keeps_motors_out_of_its_obstacles():
    from hydra import compose, initialize_config_dir

    from mmtorchrl.envs.factory import make_env
    from mmtorchrl.envs.motor_env import MotorEnv
    from mmtorchrl.physics.obstacles import wall_violations

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("config", overrides=["world=random", "world.family=porous", "world.porosity=0.7",
                                           "world.seed=3", "env.num_envs=64", "motor=rotor"])
    env = make_env(cfg)
    assert env.meta["world_options"]["family"] == "porous" and env.meta["world"] == "random"
    assert np.array_equal(env._omap.grid.cpu().numpy() != 0, generate_map(family="porous", porosity=0.7, seed=3) != 0)
    td = env.reset()
    torch.manual_seed(0)
    for _ in range(20):
        before = td["pose"].clone()
        td["action"] = env.action_spec.rand()
        td = env.step(td)["next"]
        bad = wall_violations(env._omap, td["pose"], before)
        assert not any(bool(v.any()) for v in bad.values())
    with pytest.raises(ConfigError, match="takes no settings"):
        MotorEnv(world="square_channel", world_options={"seed": 1})
