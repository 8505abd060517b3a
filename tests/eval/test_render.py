"""The renderer writes a real PNG of a world with trajectories (the demo: tests/cli/test_tools.py)."""
import pytest
import torch
from PIL import Image

from mmtorchrl.envs import MotorEnv
from mmtorchrl.eval.render import render_trajectories


@pytest.mark.parametrize("world,periodic", [("free_space", False), ("square_channel", False),
                                            ("cross_channel", True)])
def test_render_world_with_trajectories(tmp_path, world, periodic):
    env = MotorEnv(motor="rotor", world=world, periodic=periodic, num_envs=3, seed=0)
    r = env.rollout(30, break_when_any_done=False)
    traj = torch.cat([r["pose"][:, :1], r["next", "pose"]], 1)
    out = render_trajectories(str(tmp_path / "t.png"), traj, env.obstacle_map, periodic=periodic,
                              targets=r["desired_goal"][:, 0], title=world, labels=["a", "b", "c"])
    img = Image.open(out)
    assert img.format == "PNG" and img.size[0] > 300
    px = torch.frombuffer(bytearray(img.convert("L").tobytes()), dtype=torch.uint8).float()
    assert px.std() > 10  # something was drawn


def test_render_rejects_malformed_trajectory(tmp_path):
    from mmtorchrl import ConfigError

    with pytest.raises(ConfigError, match="trajectory"):
        render_trajectories(str(tmp_path / "x.png"), [torch.zeros(5)])
