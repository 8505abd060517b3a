"""mmtorchrl.cli.runlog and mmtorchrl.agents.runlog: a run's evaluations, learning curve and sweep tables,
read back from TensorBoard events."""
import pytest
from helpers import cfg

from mmtorchrl.agents.trainer import train


@pytest.mark.slow
def test_runlog_reads_evaluations_against_frames_and_wall_clock(tmp_path, capsys):
    from mmtorchrl.agents import runlog
    from mmtorchrl.cli import runlog as runlog_cli

    s = train(cfg(), run_dir=tmp_path)
    hist = runlog.eval_history(tmp_path)
    assert [h["frames"] for h in hist] == [128, 256]
    assert [h["success_rate"] for h in hist] == [r["eval/success_rate"] for r in s["history"] if "eval/success_rate" in r]
    assert 0 <= hist[0]["seconds"] <= hist[1]["seconds"]
    assert runlog.first_reaching(hist, 2.0) is None
    assert runlog.first_reaching(hist, 0.0) == hist[0]
    assert runlog_cli.main([str(tmp_path), "--first", "0"]) == 0
    assert "first evaluation with success >= 0.00: 128 frames" in capsys.readouterr().out
    assert runlog_cli.main([str(tmp_path / "missing")]) == 2
    assert "no TensorBoard folder" in capsys.readouterr().err
    # any logged scalar by frames: the evaluations' success as in the history; an unknown tag names the logged ones
    assert runlog_cli.main([str(tmp_path), "--scalar", "eval/success_rate"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()[2:]
    assert [(int(r.split("|")[1]), float(r.split("|")[2])) for r in rows] == \
        [(h["frames"], pytest.approx(h["success_rate"])) for h in hist]
    assert runlog_cli.main([str(tmp_path), "--scalar", "train/nothing"]) == 2
    err = capsys.readouterr().err
    assert "train/nothing" in err and "eval/success_rate" in err and len(err.strip().splitlines()) == 1
    # the learning curve: its evaluation points are the run's evaluations
    fig = runlog.learning_curve_figure(tmp_path)
    lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
    ev = lines["evaluation (deterministic, fixed set)"]
    assert list(ev.get_xdata()) == [128, 256]
    assert list(ev.get_ydata()) == pytest.approx([h["success_rate"] for h in hist])
    (tmp_path / "learning_curve.png").unlink()
    assert runlog_cli.main([str(tmp_path), "--plot"]) == 0 and (tmp_path / "learning_curve.png").is_file()


def test_runlog_sweep_table_rows_per_run_and_mean_over_seeds(tmp_path, capsys):
    from torch.utils.tensorboard import SummaryWriter

    from mmtorchrl.agents import runlog
    from mmtorchrl.cli import runlog as runlog_cli

    for name, vals in {"her0_seed0": [0.2, 0.6], "her0_seed1": [0.4, 1.0], "her0.8_seed0": [0.5]}.items():
        w = SummaryWriter(str(tmp_path / name / "tb"))
        for i, v in enumerate(vals):
            w.add_scalar("eval/success_rate", v, (i + 1) * 100)
        w.close()
    (tmp_path / ".hydra").mkdir()  # a multirun's own folders without tb/ are skipped
    table = runlog.sweep_table(tmp_path).splitlines()
    assert table[0] == "| run | 100 | 200 |"
    assert "| her0_seed1 | 0.40 | 1.00 |" in table
    assert "| her0.8_seed0 | 0.50 | – |" in table
    assert "| her0_seed* (mean of 2) | 0.30 | 0.80 |" in table
    assert not any(r.startswith("| her0.8_seed*") for r in table)  # one seed: no mean row
    assert runlog_cli.main([str(tmp_path)]) == 0 and "her0_seed* (mean of 2)" in capsys.readouterr().out
    assert runlog_cli.main([str(tmp_path), "--plot"]) == 0 and (tmp_path / "sweep_curves.png").stat().st_size > 5_000
    empty = tmp_path / "empty"
    empty.mkdir()
    assert runlog_cli.main([str(empty)]) == 2 and "no run folders" in capsys.readouterr().err
    assert runlog_cli.main([str(tmp_path), "--first", "0.5"]) == 2 and "--first: for one run dir" in capsys.readouterr().err
    untracked = tmp_path / "no_tb_run"  # train.logger.backend=none: a run dir, not a sweep
    (untracked / "checkpoints").mkdir(parents=True)
    assert runlog_cli.main([str(untracked)]) == 2 and "run dir: no TensorBoard folder" in capsys.readouterr().err
    quiet = tmp_path / "quiet_run"
    SummaryWriter(str(quiet / "tb")).close()  # a run that has logged nothing yet
    assert runlog_cli.main([str(quiet)]) == 2 and "logged no evaluations yet" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: --first is a fraction
        runlog_cli.main([str(quiet), "--first", "2"])


def test_runlog_groups_sweep_jobs_by_their_overrides_not_their_names(tmp_path):
    """Jobs whose folder names are equal but for the job number (a swept value the name does not
    show) are averaged per swept value, over seeds only."""
    from torch.utils.tensorboard import SummaryWriter

    from mmtorchrl.agents import runlog

    jobs = [("0.8", 0, [0.2]), ("0.8", 1, [0.4]), ("0.9", 0, [0.6]), ("0.9", 1, [1.0])]
    for num, (her, seed, vals) in enumerate(jobs):
        d = tmp_path / f"{num}_full_control_R1_lamNone_free_space_navigation_seed{seed}"
        w = SummaryWriter(str(d / "tb"))
        w.add_scalar("eval/success_rate", vals[0], 100)
        w.close()
        (d / ".hydra").mkdir()
        (d / ".hydra" / "overrides.yaml").write_text(
            f"- train.threads=1\n- replay.her_ratio={her}\n- env.seed={seed}\n")
    table = runlog.sweep_table(tmp_path).splitlines()
    base = "full_control_R1_lamNone_free_space_navigation_seed*"
    assert f"| {base} [replay.her_ratio=0.8] (mean of 2) | 0.30 |" in table
    assert f"| {base} [replay.her_ratio=0.9] (mean of 2) | 0.80 |" in table
    assert sum("mean of" in r for r in table) == 2
