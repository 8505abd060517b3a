"""The end-of-run report: best.pt on a small fixed protocol (mmtorchrl.eval.run_report), the
distribution-free median interval it quotes, load_policy's actor choice and the sweep table."""
import json
import math

import numpy as np
import pytest
import torch
from helpers import TINY, cfg

import mmtorchrl
from mmtorchrl.agents.checkpoint import load_checkpoint, target_actor_weights
from mmtorchrl.cli.sweep import table
from mmtorchrl.errors import ConfigError
from mmtorchrl.eval.run_report import (
    ReportSizes,
    figure_lines,
    lines,
    measure,
    report_run,
    scalars,
)
from mmtorchrl.eval.stats import median_ci

SMALL = ReportSizes(transport_runs=8, transport_tau=5.0, arrival_runs=16, arrival_tau=3.0, channel_runs=4,
                    channel_tau=2.0, timed_runs=16, timed_tau=7.0)


def test_median_interval_is_the_binomial_order_statistic_interval():
    # n = 100: [x_(40), x_(61)] is the textbook 95% interval (coverage 1 - 2 P(Bin(100, 1/2) <= 39) = 0.965)
    x = np.random.default_rng(0).permutation(np.arange(1.0, 101.0))
    assert median_ci(x) == [40.0, 61.0]
    assert median_ci([1, 2, 3, 4, 5]) == [None, None]  # 2 / 32 > 0.05: no interval exists below n = 6
    assert median_ci([1, 2, 3, 4, 5, 6]) == [1.0, 6.0]
    assert median_ci([1, 2, 3, 4, 5, math.inf, math.inf, math.inf, math.inf, math.inf]) == [2.0, None]  # k = 2 at n = 10
    # its coverage, checked by simulation on a skewed distribution: at least 95%, not much more (n = 60)
    rng = np.random.default_rng(1)
    true_median = math.log(2)  # of Exp(1)
    hits = 0
    for _ in range(2000):
        lo, hi = median_ci(rng.exponential(size=60))
        hits += lo <= true_median <= hi
    assert 0.95 <= hits / 2000 <= 0.985


def test_free_space_report_of_a_shipped_policy_is_reproducible_and_beside_the_papers_figures():
    p = mmtorchrl.load_policy("free_full_control")
    a, b = measure(p, SMALL), measure(p, SMALL)
    assert a == b  # its own seed: the same figures every time
    assert set(a) == {"transport", "first_arrival"}
    t, f = a["transport"], a["first_arrival"]
    assert t["n"] == 8 and 0.8 < t["mean"] < 0.95 and t["ci95"][0] < t["mean"] < t["ci95"][1]
    assert t["paper"] == "~0.85" and t["optimum"] == 0.925
    assert f["runs"] == 16 and f["never"] == 0 and 0.4 <= f["median"] <= 0.8 and f["paper"] == "~0.5"
    assert f["ci95"][0] <= f["median"] <= f["ci95"][1]
    text = figure_lines(a)
    assert text[0].startswith("transport towards (1000, 0), 8 runs x 5 tau: ") and "paper ~0.85" in text[0]
    assert "first arrival 10a ahead with noise, 16 runs: median" in text[1]
    assert scalars(a) == {"report/transport": t["mean"], "report/first_arrival": f["median"]}


def test_channel_and_timed_reports():
    ch = measure(mmtorchrl.load_policy("square_full_control"), SMALL)
    assert set(ch) == {"channel_transport"} and ch["channel_transport"]["n"] == 4
    assert 0.3 < ch["channel_transport"]["mean"] < 0.9 and ch["channel_transport"]["paper"] == "~0.65"
    timed = measure(mmtorchrl.load_policy("timed_full_control"), SMALL)
    assert set(timed) == {"timed_window", "timed_early"}
    assert timed["timed_window"]["n"] == 16 and timed["timed_window"]["mean"] > 0.5  # the shipped policy is on time


@pytest.mark.slow
def test_a_finished_run_reports_in_at_most_12_lines_and_writes_summary_json(tmp_path):
    from mmtorchrl.agents.trainer import train

    c = cfg(*TINY, "train.logger.backend=none", "train.eval.target_actor=true")
    got = []
    s = train(c, run_dir=tmp_path, on_finish=lambda summary: got.append(report_run(summary, c)) or scalars(got[0]["figures"]))
    rep = got[0]
    assert rep["frames"] == s["frames"] == 256 and rep["wall_s"] > 0
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["figures"]["transport"]["n"] == 100 and saved["run_dir"] == str(tmp_path)
    assert saved["figures"].keys() == {"transport", "first_arrival"} and saved["best_actor"] in ("online", "target")
    text = lines(rep)
    assert len(text) <= 12
    assert text[0] == f"trained full-control, free space, task navigation: 256 frames in {rep['wall_s'] / 60:.1f} min"
    assert any(x.strip() == f"tensorboard --logdir {tmp_path}" for x in text)
    assert any(f"policies='[{tmp_path}/checkpoints/best.pt,baseline@full_control]'" in x for x in text)
    assert any(f"load_policy('{tmp_path}', actor='best')" in x for x in text)
    # the report measured the actor that won best.pt
    ck = load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    want = ck["actor"] if ck["best_actor"] == "online" else target_actor_weights(ck["loss"])
    pol = mmtorchrl.load_policy(tmp_path, actor="best")
    assert all(torch.equal(v, want[k]) for k, v in pol.module.state_dict().items())
    assert measure(pol) == saved["figures"] | {}  # the figures in summary.json are best.pt's, reproducible


def test_load_policy_actor_choice_and_its_errors(tmp_path):
    from mmtorchrl.agents.trainer import train

    train(cfg(*TINY, "train.logger.backend=none", "train.eval.target_actor=true"), run_dir=tmp_path)
    best = tmp_path / "checkpoints" / "best.pt"
    ck = load_checkpoint(best)
    target = mmtorchrl.load_policy(best, actor="target").module.state_dict()
    assert all(torch.equal(v, target_actor_weights(ck["loss"])[k]) for k, v in target.items())
    online = mmtorchrl.load_policy(best, actor="online").module.state_dict()
    assert all(torch.equal(v, ck["actor"][k]) for k, v in online.items())
    # a best.pt loads, by default, the actor whose evaluation made it best.pt; last.pt the online one
    winner = ck["actor"] if ck["best_actor"] == "online" else target_actor_weights(ck["loss"])
    default = mmtorchrl.load_policy(best).module.state_dict()
    assert all(torch.equal(v, winner[k]) for k, v in default.items())
    last = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert all(torch.equal(v, last["actor"][k]) for k, v in
               mmtorchrl.load_policy(tmp_path / "checkpoints" / "last.pt").module.state_dict().items())
    with pytest.raises(ConfigError, match=r"^load_policy: unknown actor 'avg'; allowed: online, target, best$"):
        mmtorchrl.load_policy(best, actor="avg")
    with pytest.raises(ConfigError, match=r"^load_policy: '.*free_translator.pt' holds no target actor"):
        mmtorchrl.load_policy("free_translator", actor="target")


def test_sweep_table_lists_each_run_in_job_order(tmp_path):
    for job, (frames, tr) in {"1_b": (200, 0.9123), "0_a": (100, 0.8), "10_c": (300, None)}.items():
        (tmp_path / job).mkdir()
        figs = {"transport": {"mean": tr, "ci95": [tr - 0.01, tr + 0.01]}} if tr is not None else {}
        (tmp_path / job / "summary.json").write_text(json.dumps(
            {"frames": frames, "best_eval_success": 1.0, "wall_s": 120.0, "figures": figs}))
    rows = table(tmp_path).splitlines()
    assert rows[0] == "| run | frames | success | transport v_max | min |"
    assert [r.split(" | ")[0] for r in rows[2:]] == ["| 0_a", "| 1_b", "| 10_c"]
    assert rows[3] == "| 1_b | 200 | 1.00 | 0.912 [0.902, 0.922] | 2.0 |" and rows[4] == "| 10_c | 300 | 1.00 | - | 2.0 |"
    with pytest.raises(ConfigError, match="no <run>/summary.json under"):
        table(tmp_path / "0_a")


@pytest.mark.slow
def test_training_evaluations_estimate_free_space_transport(tmp_path):
    from mmtorchrl.agents.trainer import Trainer

    tr = Trainer(cfg(*TINY, "train.logger.backend=none", "train.eval.transport_runs=4"), run_dir=tmp_path / "on")
    tr.run()
    evals = [h for h in tr.history if "eval/success_rate" in h]
    assert evals and all(-1.0 <= h["eval/transport"] <= 1.0 and -1.0 <= h["eval_target/transport"] <= 1.0
                         for h in evals)
    assert tr.selection.probe.env.num_envs == 4 and tr.selection.probe.steps == 200
    off = Trainer(cfg(*TINY, "train.logger.backend=none"), run_dir=tmp_path / "off")  # TINY: transport_runs=0
    assert off.selection.probe is None


def test_the_next_evaluate_command_names_the_protocol_of_the_runs_world():
    from mmtorchrl.eval.run_report import evaluate_command

    def cmd(**meta):
        return evaluate_command({"motor": "full_control", "task": "navigation", **meta}, "/r")

    assert cmd(world="random") == \
        "python evaluate.py experiment=generalisation policies='[/r/checkpoints/best.pt,baseline@full_control]'"
    assert cmd(world="square_channel") == ("python evaluate.py experiment=channels policies='[/r/checkpoints/best.pt,"
                                           "baseline@full_control]' 'evaluate.channels.worlds=[square_channel]'")
    assert cmd(world="free_space", task="timed_arrival").startswith("python evaluate.py experiment=timed_arrival ")
    assert "baseline@rotor_R3]" in cmd(world="free_space", motor="rotor", R=3.0)
    assert cmd(world="maps/maze.png") is None  # a map file of the user's own: no protocol runs in it
