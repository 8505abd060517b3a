"""conf/ as a whole: every group option and recipe composes into an env, a bad value through make_env is
one line naming the field, and every range rule (mmtorchrl.config_rules) names a key the configs have."""
import os

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from mmtorchrl import ConfigError, make_env

CONF = os.path.join(os.path.dirname(__file__), "..", "conf")


def _cfg(*overrides):
    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        return compose(config_name="config", overrides=list(overrides))


@pytest.mark.parametrize("task", ["navigation", "localization", "timed_arrival"])
@pytest.mark.parametrize("world", ["free_space", "square_channel", "cross_channel"])
@pytest.mark.parametrize("motor", ["full_control", "rotor", "translator"])
def test_every_group_composes_into_an_env(motor, world, task):
    cfg = _cfg(f"motor={motor}", f"world={world}", f"task={task}", "env.num_envs=2")
    env = make_env(cfg)
    assert (env.motor, env.world, env.task.name) == (motor, world, task)
    assert env.max_steps == (500 if motor == "translator" else 100)
    assert env.num_envs == 2


def test_sweep_values_reach_the_env():
    env = make_env(_cfg("motor=rotor", "motor.R=5", "env.lam=0.434", "world=cross_channel", "world.periodic=true"))
    assert env.params.R == 5 and env.params.lam == pytest.approx(0.434) and env.periodic
    assert env.obstacle_map.shape == (32, 36)


def test_user_map_from_png_and_npy(tmp_path):
    from PIL import Image

    grid = np.zeros((20, 30), dtype=np.uint8)
    grid[:2] = grid[-2:] = 1
    grid[8:12, 10:14] = 1
    np.save(tmp_path / "m.npy", grid)
    Image.fromarray(grid * 255).save(tmp_path / "m.png")
    for f in ("m.npy", "m.png"):
        env = make_env(_cfg("world=map", f"world.name={tmp_path / f}", "env.num_envs=4"))
        assert env.obstacle_map.shape == (20, 30)
        assert np.array_equal(env.obstacle_map.numpy(), grid)
        env.rollout(3)


@pytest.mark.parametrize("override,field", [
    ("motor.name=hovercraft", "motor"), ("motor.R=-1", "motor.R"), ("env.lam=-2", "env.lam"),
    ("env.sensor_size=1", "env.sensor_size"), ("world.name=/no/such/map.npy", "world"), ("task.name=x", "task"),
    ("task.threshold=abc", "task.threshold"), ("world.periodic=yes", "world.periodic"), ("env.brownian=maybe", "env.brownian"),
    ("world=map", "world.name"),  # no map file given: says how to give one
])
def test_bad_config_values_through_make_env(override, field):
    with pytest.raises(ConfigError) as info:
        make_env(_cfg(override))
    assert str(info.value).startswith(field) and "\n" not in str(info.value)


# recipes; _base.yaml, _channel.yaml, _planner_bc.yaml and _maps.yaml hold what several recipes share
EXPERIMENTS = sorted(f[:-5] for f in os.listdir(os.path.join(CONF, "experiment")) if f.endswith(".yaml")
                     and not f.startswith("_"))


QUICK = ("free_full_control", "square_full_control", "timed_translator")  # a task, a world, a motor each


@pytest.mark.parametrize("name", [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow) for n in EXPERIMENTS])
def test_every_experiment_composes_and_says_what_it_trains(name):
    """conf/experiment/<world>_<motor>[_R<r>][_gru]: the recipe of the policy of that name (_gru: with memory;
    world maps: the generated maps of every family; its env built here from 4 of its maps, not 64, to keep the test short)."""
    import re

    from hydra.core.global_hydra import GlobalHydra

    cfg = _cfg(f"experiment={name}", "env.num_envs=2", *(["world.maps=4"] if name.startswith("maps_") else []))
    world, motor, r, gru = re.fullmatch(
        r"(free|square|cross|timed|maps)_(full_control|rotor|translator)(?:_R(\d+))?(_gru)?", name).groups()
    assert (cfg.agent.memory == "gru") == (gru is not None)  # <recipe>_gru: the recipe with memory
    assert cfg.motor.name == motor and (r is None or cfg.motor.R == float(r))
    assert cfg.world.name == {"free": "free_space", "timed": "free_space", "maps": "random"}.get(world, f"{world}_channel")
    assert world != "maps" or cfg.world.family == "mixed"
    want = {"free": "localization", "timed": "timed_arrival"}.get(world, "navigation")
    assert cfg.task.name == ("navigation" if name == "free_translator" else want)
    env = make_env(cfg)
    assert (env.motor, env.world) == (motor, cfg.world.name)
    from mmtorchrl.config_rules import TRAIN_RULES, check_config

    check_config(cfg, TRAIN_RULES)  # every recipe passes the range checks train.py applies
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        hcfg = compose(config_name="config", overrides=[f"experiment={name}"], return_hydra_config=True)
    from hydra.core.hydra_config import HydraConfig

    HydraConfig.instance().set_config(hcfg)  # resolves ${hydra:runtime.choices.experiment} as train.py would
    try:
        assert f"outputs/experiment/{name}/" in hcfg.hydra.run.dir
    finally:
        HydraConfig.instance().cfg = None


def test_experiments_cover_the_shipped_line_up():
    want = {f"{w}_{m}" for w in ("free", "square", "cross", "timed") for m in ("full_control", "translator")}
    want |= {"free_rotor_R1", "free_rotor_R3", "free_rotor_R5", "square_rotor_R1", "square_rotor_R5",
             "cross_rotor_R1", "cross_rotor_R5", "timed_rotor_R5"}
    assert want <= set(EXPERIMENTS)


def _absent_keys(cfg, rules):
    absent = object()
    return [k for k in rules if OmegaConf.select(cfg, k, default=absent) is absent]


@pytest.mark.parametrize("name", [None, *EXPERIMENTS])
def test_every_training_rule_names_a_key_of_the_config(name):
    """check_config skips a rule whose key the config lacks, so a misspelt or stale key would check
    nothing: each TRAIN_RULES key is in the default config and in every recipe."""
    from mmtorchrl.config_rules import TRAIN_RULES

    absent = _absent_keys(_cfg(*([f"experiment={name}"] if name else [])), TRAIN_RULES)
    assert not absent, f"TRAIN_RULES keys not in the config{f' of experiment={name}' if name else ''}: {absent}"


@pytest.mark.parametrize("sizes", ["paper", "tiny"])
def test_every_evaluation_rule_names_a_key_of_the_evaluate_config(sizes):
    from mmtorchrl.config_rules import EVALUATE_RULES

    with initialize_config_dir(config_dir=os.path.abspath(os.path.join(CONF, "eval")), version_base=None):
        cfg = compose(config_name="evaluate", overrides=[f"evaluate={sizes}"])
    absent = _absent_keys(cfg, EVALUATE_RULES)
    assert not absent, f"EVALUATE_RULES keys not in conf/eval/evaluate.yaml with evaluate={sizes}: {absent}"


def test_integer_fields_accept_a_whole_float_from_the_command_line():
    from mmtorchrl.config_rules import TRAIN_RULES, check_config

    check_config(_cfg("collector.total_frames=3e5", "train.threads=null"), TRAIN_RULES)  # no error
    with pytest.raises(ConfigError, match="collector.total_frames: must be an integer >= 1, got 2.5"):
        check_config(_cfg("collector.total_frames=2.5"), TRAIN_RULES)
    with pytest.raises(ConfigError, match="agent.gamma: must be a number in"):
        check_config(_cfg("agent.gamma=true"), TRAIN_RULES)  # a bool is not a number here


@pytest.mark.parametrize("module,table,key", [
    ("mmtorchrl.physics.motors", "DEFAULT_R", "R"),  # the gym ids', evaluate's baselines' R
    ("mmtorchrl.envs.motor_env", "DEFAULT_MAX_STEPS", "max_steps"),  # MotorEnv without max_steps, the gym ids
])
def test_python_default_tables_are_conf_motor(module, table, key):
    """The per-motor defaults kept in Python for use without Hydra are conf/motor/*.yaml's: one value each."""
    import importlib

    import yaml

    from mmtorchrl.physics.motors import MOTOR_TYPES

    values = getattr(importlib.import_module(module), table)
    root = os.path.join(os.path.dirname(__file__), "..", "conf", "motor")
    assert set(values) == set(MOTOR_TYPES)
    for motor, value in values.items():
        with open(os.path.join(root, f"{motor}.yaml")) as f:
            assert yaml.safe_load(f)[key] == value, motor
