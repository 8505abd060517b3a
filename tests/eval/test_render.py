"""The renderer writes a real PNG of a world with trajectories; the demo runs."""
import numpy as np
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


def test_demo_writes_png(tmp_path, monkeypatch):
    from mmtorchrl.cli import draw as demo

    monkeypatch.chdir(tmp_path)
    demo.main(["full_control", "free_space"])
    assert (tmp_path / "outputs/demo/full_control_free_space.png").stat().st_size > 5000
    grid = np.zeros((64, 64), dtype=np.uint8)  # a walled room with a wall inside: the start is drawn in its free space
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    grid[30, 10:50] = 1
    np.save(tmp_path / "room.npy", grid)
    demo.main(["rotor", str(tmp_path / "room.npy")])  # was refused: a fixed start at (0, 0) lies in the wall
    assert (tmp_path / "outputs/demo/rotor_map_room.png").stat().st_size > 5000


@pytest.mark.parametrize("args, line", [(["hovercraft"], "error: motor: unknown motor 'hovercraft'; allowed:"),
                                        (["rotor", "moon"], "error: world: unknown world 'moon'; allowed:")])
def test_demo_bad_input_is_one_line(args, line):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mmtorchrl.cli.draw", *args], capture_output=True, text=True, timeout=120)
    err = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr
