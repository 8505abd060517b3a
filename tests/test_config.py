"""Hydra config groups compose, and every bad input gets a one-line error naming the field."""
import os

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from mmtorchrl import ConfigError, make_env
from mmtorchrl.envs import MotorEnv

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


def _bad_files(tmp_path):
    (tmp_path / "corrupt.png").write_bytes(b"not a png at all")
    np.save(tmp_path / "cube.npy", np.zeros((3, 3, 3)))
    np.save(tmp_path / "full.npy", np.ones((10, 10)))
    (tmp_path / "map.txt").write_text("0 1")
    return tmp_path


BAD = [
    (dict(motor="hovercraft"), "motor", "full_control, rotor, translator"),
    (dict(R=0.0), "motor.R", "> 0"),
    (dict(R=-3.0), "motor.R", "> 0"),
    (dict(lam=-0.1), "env.lam", ">= 0"),
    (dict(sensor_size=1), "env.sensor_size", ">= 2"),
    (dict(task="racing"), "task", "navigation, localization, timed_arrival"),
    (dict(world="moon"), "world", "free_space, square_channel, cross_channel"),
    (dict(world="{tmp}/nope.png"), "world", "not found"),
    (dict(world="{tmp}/corrupt.png"), "world", "is not a PNG image"),
    (dict(world="{tmp}/cube.npy"), "world", "2-D"),
    (dict(world="{tmp}/full.npy"), "world", "no free space"),
    (dict(world="{tmp}/map.txt"), "world", ".png, .npy"),
    (dict(num_envs=0), "env.num_envs", ">= 1"),
    (dict(max_steps=0), "env.max_steps", ">= 1"),
    (dict(device="tpu"), "env.device", "cpu"),
    (dict(backend="fortran"), "env.backend", "auto, torch, numba"),
    (dict(min_target_distance=0.5), "env.min_target_distance", ">= the arrival threshold"),
    (dict(min_target_distance=float("nan")), "env.min_target_distance", ">= the arrival threshold"),
    # a string is "true" in Python: brownian="maybe" and periodic="yes" ran before, as True
    (dict(brownian="maybe"), "env.brownian", "true or false"),
    (dict(world="square_channel", periodic="yes"), "world.periodic", "true or false"),
    (dict(rotational_noise=1), "env.rotational_noise", "true or false or null"),
    (dict(seed=-1), "env.seed", ">= 0"),
    (dict(threshold="abc"), "task.threshold", "a number > 0"),  # was a TypeError from the comparison
    (dict(task="timed_arrival", T_c=-1), "task.T_c", "a number >= 0"),
]


@pytest.mark.parametrize("kwargs,field,allowed", BAD, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD)])
def test_bad_input_gives_one_line_error_naming_field(tmp_path, kwargs, field, allowed):
    tmp = _bad_files(tmp_path)
    kwargs = {k: (v.format(tmp=tmp) if isinstance(v, str) else v) for k, v in kwargs.items()}
    with pytest.raises(ConfigError) as info:
        MotorEnv(**kwargs)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(field) and allowed in msg, msg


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


def test_lambda_zero_means_no_translational_noise_but_rotation_stays():
    env = MotorEnv(lam=0.0, num_envs=1)
    assert env.params.D_t == 0.0 and env.params.sigma_r == 0.0 and env.params.sigma_theta > 0


# recipes; _base.yaml, _channel.yaml and _planner_bc.yaml hold what several recipes share
EXPERIMENTS = sorted(f[:-5] for f in os.listdir(os.path.join(CONF, "experiment")) if f.endswith(".yaml")
                     and not f.startswith("_"))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_and_says_what_it_trains(name):
    """conf/experiment/<world>_<motor>[_R<r>]: the recipe of the shipped policy of that name."""
    import re

    from hydra.core.global_hydra import GlobalHydra

    cfg = _cfg(f"experiment={name}", "env.num_envs=2")
    world, motor, r = re.fullmatch(r"(free|square|cross|timed)_(full_control|rotor|translator)(?:_R(\d+))?",
                                   name).groups()
    assert cfg.motor.name == motor and (r is None or cfg.motor.R == float(r))
    assert cfg.world.name == {"free": "free_space", "timed": "free_space"}.get(world, f"{world}_channel")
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


@pytest.mark.parametrize("override,field,allowed", [
    ("agent.batch_size=0", "agent.batch_size", "an integer >= 1"),
    ("agent.gamma=2", "agent.gamma", "(0, 1]"),
    ("agent.lr_actor=abc", "agent.lr_actor", "a number > 0"),
    ("collector.total_frames=-5", "collector.total_frames", "an integer >= 1"),
    ("collector.updates_per_batch=1.5", "collector.updates_per_batch", "an integer >= 0"),
    ("replay.beta=1.5", "replay.beta", "[0, 1]"),
    ("train.threads=0", "train.threads", "or null"),
    ("train.curriculum.T_d=-1", "train.curriculum.T_d", "a number > 0"),
    ("agent.mlp_hidden=[64,0]", "agent.mlp_hidden[1]", "an integer >= 1"),
    ("agent.mlp_hidden=[]", "agent.mlp_hidden", "a non-empty list"),
    ("agent.loss_function=huber", "agent.loss_function", "allowed: l2, smooth_l1, l1"),
    ("env.seed=-1", "env.seed", "an integer >= 0"),  # was numpy's "expected non-negative integer" traceback
    ("env.brownian=maybe", "env.brownian", "true or false"),  # was accepted (a non-empty string is true)
    ("world.periodic=yes", "world.periodic", "true or false"),
    ("train.logger.progress=off", "train.logger.progress", "true or false"),
    ("train.eval.target_actor=both", "train.eval.target_actor", "true or false"),
    ("ship.actor=ema", "ship.actor", "allowed: online, target, best"),
])
def test_bad_training_numbers_fail_before_any_work(override, field, allowed, tmp_path):
    from mmtorchrl.agents.trainer import Trainer

    with pytest.raises(ConfigError) as info:
        Trainer(_cfg(override), run_dir=tmp_path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(field + ":") and allowed in msg, msg
    assert not any(tmp_path.iterdir())  # nothing written


def test_integer_fields_accept_a_whole_float_from_the_command_line():
    from mmtorchrl.config_rules import TRAIN_RULES, check_config

    check_config(_cfg("collector.total_frames=3e5", "train.threads=null"), TRAIN_RULES)  # no error
    with pytest.raises(ConfigError, match="collector.total_frames: must be an integer >= 1, got 2.5"):
        check_config(_cfg("collector.total_frames=2.5"), TRAIN_RULES)
    with pytest.raises(ConfigError, match="agent.gamma: must be a number in"):
        check_config(_cfg("agent.gamma=true"), TRAIN_RULES)  # a bool is not a number here


@pytest.mark.parametrize("override,field", [
    ("evaluate.local.runs=-1", "evaluate.local.runs"), ("seed=abc", "seed"), ("seed=-3", "seed"),
    ("progress=nope", "progress"),
    ("evaluate.localization.lambdas=[0.1,-1]", "evaluate.localization.lambdas[1]"),
    ("evaluate.localization.lambdas=[]", "evaluate.localization.lambdas"),  # ran nothing, wrote an empty figure
    ("evaluate.channels.transport_duration=0", "evaluate.channels.transport_duration"),
])
def test_bad_evaluation_numbers_name_the_evaluate_field(override, field, tmp_path):
    from mmtorchrl.eval.runner import evaluate

    with initialize_config_dir(config_dir=os.path.abspath(os.path.join(CONF, "eval")), version_base=None):
        cfg = compose(config_name="evaluate", overrides=["evaluate=tiny", "experiment=free_space", override])
    with pytest.raises(ConfigError) as info:
        evaluate(cfg, str(tmp_path))
    assert str(info.value).startswith(field + ":") and "\n" not in str(info.value)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("script,override,line", [
    ("train.py", "agent.batch_size=0", "error: agent.batch_size: must be an integer >= 1, got 0"),
    ("evaluate.py", "policies=[no_such_policy]", "error: policies[0]: load_policy: 'no_such_policy' is neither"),
    # an unknown config-group option: Hydra's own message is several lines (mmtorchrl.cli.check_overrides)
    ("train.py", "motor=hovercraft", "error: motor: unknown option 'hovercraft'; allowed: full_control, rotor, translator"),
    ("train.py", "-m motor=rotor,hovercraft", "error: motor: unknown option 'hovercraft'; allowed: full_control, rotor, translator"),
    ("train.py", "experiment=free_rotor_R7", "error: experiment: unknown option 'free_rotor_R7'; allowed: cross_full_control,"),
    ("train.py", "hydra/launcher=nope", "error: hydra/launcher: unknown option 'nope'; allowed: basic, joblib, local, slurm,"),
    ("evaluate.py", "evaluate=huge", "error: evaluate: unknown option 'huge'; allowed: paper, tiny"),
    # a key the config does not have, a malformed override: Hydra's messages are several lines too
    ("train.py", "train.log.progress=false",
     "error: train.log: no such config key; keys of train: threads, curriculum, eval, logger, checkpoint"),
    ("train.py", "experiment=free_rotor_R1 motor.RR=2", "error: motor.RR: no such config key; keys of motor: name, R,"),
    ("train.py", "-m motor.R=1,3 motor.RRR=1", "error: motor.RRR: no such config key; keys of motor: name, R,"),
    ("train.py", "agent.mlp_hidden=[1,", "error: agent.mlp_hidden=[1,: malformed override"),
    ("train.py", "device=cuda", "error: device: no such config key (did you mean env.device?)"),
    ("train.py", "world=map", "error: world.name: world=map needs the map file: world=map world.name=path/to/map.png"),
    ("train.py", "world=maps/maze.png", "error: world: unknown option 'maps/maze.png'; allowed: cross_channel, free_space, "
                                        "map, square_channel (a map file: world=map world.name=maps/maze.png)"),
    ("evaluate.py", "evaluate.budget=3", "error: evaluate.budget: no such config key; keys of evaluate:"),
    # accepted by Hydra but a no-op: it merges {} into the recipe's dict (a 2026-12-15 run kept translator_rule: cone)
    ("train.py", "experiment=cross_translator imitation.demonstrator_params={}",
     "error: imitation.demonstrator_params={}: Hydra merges it into imitation.demonstrator_params instead of clearing it"),
])
def test_entry_points_print_one_line_and_exit_2(script, override, line, tmp_path):
    import subprocess
    import sys

    root = os.path.abspath(os.path.join(CONF, ".."))
    r = subprocess.run([sys.executable, script, *override.split(), f"hydra.run.dir={tmp_path}"], cwd=root,
                       capture_output=True, text=True, timeout=300)
    err = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr
    if any(w in line for w in ("unknown option", "no such config key", "malformed", "merges")):  # refused before
        # Hydra starts, so before it writes the run dir
        assert not any(tmp_path.iterdir())


def test_override_check_lets_good_overrides_through():
    """Known options and keys, sweeps of them, additions, hydra's own keys and launcher plugins pass."""
    from mmtorchrl.cli.overrides import check_overrides

    for argv in (["motor=rotor", "motor.R=3"], ["-m", "world=square_channel,cross_channel", "motor.R=1,3,5"],
                 ["+train.note=hello"], ["experiment=_base"], ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
                 ["hydra.run.dir=/tmp/somewhere"], ["motor=glob(*)"], ["experiment=square_rotor_R5", "motor.R=3"],
                 ["imitation.demonstrator_params={}"], []):  # {} on an empty dict: nothing to keep
        check_overrides(CONF, "config", argv)  # raises SystemExit on a refused command line


def test_run_dir_check_reads_overrides_as_hydra_does(tmp_path):
    """check_run_dir (before Hydra writes .hydra/): +/++ prefixes, quotes, resume=null (a fresh run),
    hydra.mode=MULTIRUN; a dir without checkpoints or an interpolated one passes."""
    from mmtorchrl.cli.overrides import check_run_dir

    run, sweep = tmp_path / "run", tmp_path / "sweep"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.pt").write_bytes(b"x")
    (sweep / "0_job" / "checkpoints").mkdir(parents=True)
    (sweep / "0_job" / "checkpoints" / "last.pt").write_bytes(b"x")
    refused = ([f"hydra.run.dir={run}"], [f"++hydra.run.dir='{run}'"], ["resume=null", f"hydra.run.dir={run}"],
               ["-m", f"hydra.sweep.dir={sweep}", "motor.R=1,3"], ["hydra.mode=MULTIRUN", f"+hydra.sweep.dir={sweep}"])
    passed = ([f"resume={run}", f"hydra.run.dir={run}"], [f"++resume={run}", f"hydra.run.dir={run}"],
              [f"hydra.run.dir={tmp_path / 'new'}"], [f"hydra.run.dir={sweep}"], ["hydra.run.dir=${oc.env:HOME}/x"],
              ["-m", f"hydra.sweep.dir={run}"], [])
    for argv in refused:
        with pytest.raises(SystemExit) as e:
            check_run_dir(argv)
        assert e.value.code == 2, argv
    for argv in passed:
        check_run_dir(argv)


def test_integer_settings_given_as_whole_floats_become_ints():
    """3e5-style values pass the integer rules, so the settings store them as ints (range() and
    torch.linspace refuse floats)."""
    from mmtorchrl.controllers.dp import DPSettings
    from mmtorchrl.controllers.params import BaselineParams

    b, d = BaselineParams(lookahead=5.0), DPSettings(w_levels=9.0, samples=4.8e1)
    assert type(b.lookahead) is int and type(d.w_levels) is int and d.samples == 48 and type(d.samples) is int


def test_default_R_table_is_conf_motor():
    """physics.motors.DEFAULT_R (gym ids, evaluate's baselines) is conf/motor/*.yaml's R."""
    import yaml

    from mmtorchrl.physics.motors import DEFAULT_R, MOTOR_TYPES

    root = os.path.join(os.path.dirname(__file__), "..", "conf", "motor")
    assert set(DEFAULT_R) == set(MOTOR_TYPES)
    for motor, R in DEFAULT_R.items():
        with open(os.path.join(root, f"{motor}.yaml")) as f:
            assert yaml.safe_load(f)["R"] == R, motor


def test_default_max_steps_table_is_conf_motor():
    """envs.motor_env.DEFAULT_MAX_STEPS (MotorEnv without max_steps, the gym ids) is conf/motor/*.yaml's max_steps."""
    import yaml

    from mmtorchrl.envs.motor_env import DEFAULT_MAX_STEPS
    from mmtorchrl.physics.motors import MOTOR_TYPES

    root = os.path.join(os.path.dirname(__file__), "..", "conf", "motor")
    assert set(DEFAULT_MAX_STEPS) == set(MOTOR_TYPES)
    for motor, steps in DEFAULT_MAX_STEPS.items():
        with open(os.path.join(root, f"{motor}.yaml")) as f:
            assert yaml.safe_load(f)["max_steps"] == steps, motor
