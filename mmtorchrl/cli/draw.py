"""Environment demo: `python -m mmtorchrl.cli.draw [motor] [world]`.

Drives a few motors with a simple steer-to-target rule in the chosen world and writes
outputs/demo/<motor>_<world>.png. A quick check that the simulator, sensor and renderer work.
"""
from __future__ import annotations

import math
import sys

import torch

from mmtorchrl.envs import MotorEnv
from mmtorchrl.envs.factory import world_tag
from mmtorchrl.eval.render import render_trajectories


def steer_action(td, motor: str) -> torch.Tensor:
    """Turn towards the local target; full-control slows when the target is off-axis."""
    t = td["target"]
    ang = torch.atan2(t[:, 1], t[:, 0])
    w = (ang / (math.pi / 4)).clamp(-1, 1)
    v = (torch.cos(ang).clamp(min=0) ** 4)
    if motor == "full_control":
        return torch.stack([w, v], -1)
    if motor == "rotor":
        return w[:, None]
    return (torch.cos(ang) > math.cos(math.pi / 6)).float()[:, None]


def main(argv=None):
    import argparse

    p = argparse.ArgumentParser(prog="python -m mmtorchrl.cli.draw", description=__doc__.splitlines()[2].strip() + " "
                                + " ".join(x.strip() for x in __doc__.splitlines()[3:4]))
    p.add_argument("motor", nargs="?", default="full_control", help="full_control (default), rotor or translator")
    p.add_argument("world", nargs="?", default="square_channel",
                   help="square_channel (default), cross_channel, free_space or a .png/.npy map file")
    a = p.parse_args(sys.argv[1:] if argv is None else argv)
    motor, world = a.motor, a.world
    n = 4
    env = MotorEnv(motor=motor, world=world, num_envs=n, seed=0, max_steps=None, max_target_distance=1e4)
    td = env.reset()
    if world in ("square_channel", "cross_channel"):
        start = torch.tensor([[14.0, 5.0, 0.0]]).expand(n, 3)
        goal = torch.tensor([[14.0, 105.0 if world == "square_channel" else 115.0]]).expand(n, 2)
    elif env.obstacle_map is not None:  # a map file: one start and target drawn in its free space
        start, goal = td["pose"][:1].expand(n, 3), td["desired_goal"][:1].expand(n, 2)
    else:
        start = torch.zeros(n, 3)
        goal = torch.tensor([[20.0, 20.0]]).expand(n, 2)
    from tensordict import TensorDict

    td = env.reset(TensorDict(pose=start.clone(), desired_goal=goal.clone(), batch_size=[n]), set_state=True)
    poses = [td["pose"].clone()]
    for _ in range(400):
        td["action"] = steer_action(td, motor)
        td = env.step(td)["next"]
        poses.append(td["pose"].clone())
    traj = torch.stack(poses, 1)
    tag = world_tag(world)  # a map file: map_<its stem>
    out = render_trajectories(f"outputs/demo/{motor}_{tag}.png", traj, env.obstacle_map, targets=goal[:1],
                              title=f"{motor} in {tag}: steer-to-target demo, 40 tau")
    dist = (traj[:, :, :2] - goal[:, None]).norm(dim=-1).min(dim=1).values
    print(f"wrote {out}; closest approach to the target per motor: {[round(float(d), 2) for d in dist]} a")


if __name__ == "__main__":
    from mmtorchrl.cli.common import one_line_main

    one_line_main(main)
