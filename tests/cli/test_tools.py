"""The command-line tools `python -m mmtorchrl.cli.<tool>`: table, draw (the demo) and dp."""
import json
import subprocess
import sys

import numpy as np
import pytest


def test_table_prints_every_summary_as_a_markdown_row(tmp_path, capsys):
    from mmtorchrl.cli import table
    from mmtorchrl.eval.stats import proportion, summary

    fig = {"fig4b_transport": {"a (x)": summary([0.8, 0.9, 1.0], unit="v_max")},
           "fig4c_sigma_vs_lambda": {"a (x)": [summary([1.0, 2.0], lam=0.194), summary([3.0, float("nan")], lam=0.4)]},
           "fig6d_arrival_time": {"b": summary([5.0, 6.0], early=proportion(1, 10), median=5.5)}}
    (tmp_path / "exp").mkdir()
    (tmp_path / "exp" / "results.json").write_text(json.dumps({"experiment": "exp", "seed": 0, "figures": fig}))
    assert table.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| fig") and not line.startswith("| figure")]
    assert len(rows) == 4
    assert "| fig4b_transport | a (x) | 3 | 0.900 [" in rows[0] and "v_max" in rows[0]
    assert "λ=0.194" in rows[1] and "1 (1 never)" in rows[2]
    assert "early 10.0 [" in rows[3] and "median 5.50" in rows[3]
    assert table.main([str(tmp_path / "nothing_here")]) == 2  # one error line, no traceback
    (tmp_path / "not.json").write_text("{bad")
    assert table.main([str(tmp_path / "not.json")]) == 2
    assert "is not a results.json of evaluate.py" in capsys.readouterr().err


@pytest.mark.slow
def test_demo_writes_png(tmp_path, monkeypatch):
    from mmtorchrl.cli import draw as demo

    monkeypatch.chdir(tmp_path)
    demo.main(["full_control", "free_space"])
    assert (tmp_path / "outputs/demo/full_control_free_space.png").stat().st_size > 5000
    grid = np.zeros((64, 64), dtype=np.uint8)  # a walled room with a wall inside: the start is drawn in its free space
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    grid[30, 10:50] = 1
    np.save(tmp_path / "room.npy", grid)
    demo.main(["rotor", str(tmp_path / "room.npy")])  # not from (0, 0), which lies in the wall
    assert (tmp_path / "outputs/demo/rotor_map_room.png").stat().st_size > 5000


@pytest.mark.slow
@pytest.mark.parametrize("args, line", [(["hovercraft"], "error: motor: unknown motor 'hovercraft'; allowed:"),
                                        (["rotor", "moon"], "error: world: unknown world 'moon'; allowed:")])
def test_demo_bad_input_is_one_line(args, line):
    r = subprocess.run([sys.executable, "-m", "mmtorchrl.cli.draw", *args], capture_output=True, text=True, timeout=120)
    err = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr


@pytest.mark.slow
def test_dp_bad_input_is_one_line(capsys):
    """`python -m mmtorchrl.cli.dp` with a bad value: one line, exit 2; the other bad values through
    `one_line_main(main)`, as its `__main__` block runs it (any other exception fails the test)."""
    from mmtorchrl.cli import dp
    from mmtorchrl.cli.common import one_line_main

    r = subprocess.run([sys.executable, "-m", "mmtorchrl.cli.dp", "--motor", "rotor", "--R", "-1"],
                       capture_output=True, text=True)
    err = r.stderr.strip().splitlines()
    line = "error: motor.R: turning radius must be a finite number > 0, got -1.0"
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(line), r.stderr
    for args, line in ((["--spacing", "0"], "error: dp.spacing: must be a number > 0, got 0.0"),
                       (["--task", "transport", "--lam", "5"], "error: --lam: not used by --task transport")):
        with pytest.raises(SystemExit) as info:
            one_line_main(dp.main, ["--motor", "rotor", *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert info.value.code == 2 and len(err) == 1 and err[0].startswith(line), err
