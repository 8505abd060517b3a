"""Every shipped policy (mmtorchrl/pretrained/*.pt) loads, matches the experiment that trains it
(conf/experiment/<name>.yaml) and clears a loose floor in a short evaluation."""
import math
import os

import pytest
import torch
from hydra import compose, initialize_config_dir

import mmtorchrl
from mmtorchrl.agents.checkpoint import PRETRAINED_DIR, load_checkpoint
from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.rollout import rollout, start_state

CONF = os.path.join(os.path.dirname(__file__), "..", "..", "conf")
NAMES = mmtorchrl.list_pretrained()
V_MAX, T_C = 20.0, 0.1

# loose floors (the shipped policies' paper-protocol figures are in docs/RESULTS.md)
TRANSPORT_FLOOR = {"full_control": 0.75, "rotor": 0.7, "translator": 0.2}  # free space, v_max, 10 tau
CHANNEL_ARRIVED_FLOOR = {"full_control": 0.5, "rotor": 0.5, "translator": 0.2}  # end of channel within 60 tau
TIMED_ON_TIME_FLOOR, TIMED_EARLY_CEIL = {"full_control": 0.5, "rotor": 0.5, "translator": 0.8}, 0.2  # arrived at or after T_c within 30 tau; arrived early


def _experiment(name):
    with initialize_config_dir(config_dir=os.path.abspath(CONF), version_base=None):
        return compose(config_name="config", overrides=[f"experiment={name}"])


def _rollout(env, policy, pose, goal, steps):
    r = rollout(env, policy, start_state(env, pose, goal), steps, record_every=None, stop_on_arrival=True,
                progress=False)
    return r["td"], r["first_arrival"]


def test_the_shipped_line_up_is_listed():
    assert set(NAMES) <= {f[:-5] for f in os.listdir(os.path.join(CONF, "experiment"))}, \
        "every shipped policy has its recipe in conf/experiment/"
    line_up = {f"{w}_{m}" for w in ("free", "square", "cross", "timed") for m in ("full_control", "translator")}
    line_up |= {"free_rotor_R1", "free_rotor_R3", "free_rotor_R5", "square_rotor_R1", "square_rotor_R5",
               "cross_rotor_R1", "cross_rotor_R5", "timed_rotor_R5"}
    line_up |= {"maps_full_control", "maps_rotor_R1", "maps_translator"}  # the generalists, trained on generated maps
    # the generalists with memory (a GRU)
    line_up |= {"maps_full_control_gru", "maps_rotor_R1_gru", "maps_translator_gru"}
    assert set(NAMES) == line_up and len(NAMES) == 22  # the whole line-up, nothing missing


QUICK = ("free_full_control", "free_rotor_R1", "free_translator", "square_rotor_R1")  # each motor type, and a map


@pytest.mark.parametrize("name", [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow) for n in NAMES])
def test_shipped_policy_loads_matches_its_recipe_and_clears_a_floor(name):
    policy = mmtorchrl.load_policy(name)
    cfg = _experiment(name)
    m = policy.meta
    assert (m["motor"], m["world"], m["task"]) == (cfg.motor.name, cfg.world.name, cfg.task.name)
    assert m["R"] == pytest.approx(float(cfg.motor.R)) and m["W"] == cfg.env.sensor_size
    # exported as the recipe's ship node says (files shipped before it existed: the online actor, as is)
    ck = load_checkpoint(PRETRAINED_DIR / f"{name}.pt")
    export = ck.get("export", {"actor": "online", "mirror": policy.net.mirror})
    actor = ck.get("best_actor", "online") if cfg.ship.actor == "best" else cfg.ship.actor  # best: what won best.pt
    assert export == {"actor": actor, "mirror": bool(cfg.ship.mirror)}, export
    assert policy.net.mirror == export["mirror"]
    motor, R = m["motor"], float(m["R"])
    torch.manual_seed(0)
    if m["task"] == "timed_arrival":
        env = MotorEnv(motor, R=R, task="timed_arrival", num_envs=64, max_steps=None, seed=1)
        policy.check_env(env)
        _, first = _rollout(env, policy, torch.zeros(3), torch.tensor([20.0, 20.0]), 300)
        T_c = env.task.T_c
        on_time = (first >= T_c - 1e-6).float().mean().item()  # arrived, not early, within 30 tau
        early = (first < T_c - 1e-6).float().mean().item()
        assert on_time >= TIMED_ON_TIME_FLOOR[motor] and early <= TIMED_EARLY_CEIL, (on_time, early)
    elif m["world"] == "free_space":
        env = MotorEnv(motor, R=R, task=m["task"], num_envs=32, max_steps=None, seed=1)
        policy.check_env(env)
        td, _ = _rollout(env, policy, torch.zeros(3), torch.tensor([1000.0, 0.0]), 100)
        transport = td["pose"][:, 0].mean().item() / (100 * T_C * V_MAX)
        assert transport >= TRANSPORT_FLOOR[motor], transport
    else:  # a channel policy in its channel; a generalist (world random) in the square channel, which it never saw
        world = "square_channel" if m["world"] == "random" else m["world"]
        env = MotorEnv(motor, R=R, world=world, num_envs=64, max_steps=None, seed=1)
        policy.check_env(env)
        goal = torch.tensor([14.0, 105.0 if world == "square_channel" else 115.0])
        _, first = _rollout(env, policy, torch.tensor([14.0, 5.0, math.pi / 2]), goal, 600)
        arrived = (~torch.isnan(first)).float().mean().item()
        assert arrived >= CHANNEL_ARRIVED_FLOOR[motor], arrived
