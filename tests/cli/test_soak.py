"""benchmarks/soak.py: its seeded random map, its exit status and report on a violation, and (slow) the
soak itself on a small count. `wall_violations`, the check it runs, is tested in
tests/physics/test_wall_violations.py."""
import importlib.util
import os

import numpy as np
import pytest
import torch

from mmtorchrl.physics.obstacles import set_num_threads

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


def _soak():
    spec = importlib.util.spec_from_file_location("soak", os.path.join(ROOT, "benchmarks", "soak.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_random_map_is_seeded_and_its_wall_splits_the_motor_space(tmp_path):
    from mmtorchrl.envs.worlds import make_obstacle_map
    from mmtorchrl.physics.obstacles import _wall_check_geometry

    mod = _soak()
    grid = mod.random_map(3)
    assert np.array_equal(grid, mod.random_map(3)) and not np.array_equal(grid, mod.random_map(4))
    path = str(tmp_path / "m.npy")
    np.save(path, grid)
    with pytest.warns(UserWarning, match="split into"):
        omap = make_obstacle_map(path)
    assert omap.num_regions >= 2 and int(_wall_check_geometry(omap)[2].max()) >= 2


def test_soak_exits_1_and_prints_the_reproduction_on_a_violation(monkeypatch, capsys):
    mod = _soak()
    real = mod.wall_violations

    def planted(omap, pose, before=None, values=()):  # every check says motor 0 is inside a wall
        found = real(omap, pose, before, values)
        found["inside_obstacle"][0] = True
        return found

    monkeypatch.setattr(mod, "wall_violations", planted)
    threads = torch.get_num_threads()
    try:
        rows = mod.main(["--steps", "4", "--num-envs", "2", "--worlds", "square_channel", "--lams", "1",
                         "--backends", "numba", "--motors", "rotor"])
    finally:
        set_num_threads(threads)
    assert mod.exit_status(rows) == 1 and rows[0]["inside_obstacle"] >= 2 and rows[0]["kernel"] == "numba"
    out = capsys.readouterr().out
    assert ("violation inside_obstacle: world=square_channel lam=1.0 backend=numba motor=rotor seed=0 "
            "num_envs=2 step=0 env=0 pose=") in out
    assert "1 of 1 runs failed" in out


@pytest.mark.slow
def test_soak_every_world_lambda_and_backend_stays_clean():
    """The soak on a small count: every world x lambda x backend, the three motor types, all clean,
    on the kernel asked for, with motors pressed against walls."""
    mod = _soak()
    threads = torch.get_num_threads()
    try:
        rows = mod.main(["--steps", "6000", "--torch-steps", "3000", "--num-envs", "500"])
    finally:
        set_num_threads(threads)
    assert len(rows) == 3 * 3 * 2
    for r in rows:
        assert (r["inside_obstacle"], r["beyond_wall"], r["non_finite"]) == (0, 0, 0), r
        assert r["kernel"] == r["backend"] and r["motor_steps"] >= (6000 if r["backend"] == "numba" else 3000)
        assert r["at_wall"] > 0.05 * r["motor_steps"], r
    assert mod.exit_status(rows) == 0
