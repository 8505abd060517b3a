"""mmtorchrl.eval.runner.evaluate (what evaluate.py runs): every protocol on a tiny budget writes valid
JSON/CSV/PNG (+ GIF, TensorBoard); JSON is reproducible under a seed; learned policies go through the
same protocols; bad settings are one-line errors."""
import json
import os
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from PIL import Image

from mmtorchrl import ConfigError
from mmtorchrl.eval.protocols import EXPERIMENTS, resolve_policies
from mmtorchrl.eval.runner import evaluate
from mmtorchrl.eval.stats import proportion, summary

ROOT = Path(__file__).resolve().parents[2]
POLICIES = "[baseline@full_control,baseline@translator]"


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "eval"), version_base=None):
        return compose(config_name="evaluate", overrides=["evaluate=tiny", "progress=false", *overrides])


def _figures_ok(figs):
    assert figs, "no figures"
    for name, per_policy in figs.items():
        assert per_policy, name
        for label, s in per_policy.items():
            for item in (s if isinstance(s, list) else [s]):
                assert {"n", "mean", "std", "ci95"} <= set(item), (name, label)
                assert item["n"] + item.get("missing", 0) > 0


def _png_ok(path):
    with Image.open(path) as im:
        im.verify()
    assert os.path.getsize(path) < 400_000


@pytest.fixture(scope="module")
def all_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval_all")
    written = evaluate(_cfg("experiment=all", f"policies={POLICIES}"), str(out))
    return out, written


@pytest.mark.slow
def test_every_protocol_writes_json_csv_png(all_run):
    out, written = all_run
    assert set(written) == set(EXPERIMENTS)
    for name in EXPERIMENTS:
        d = out / name
        doc = json.loads((d / "results.json").read_text())
        assert doc["experiment"] == name and len(doc["policies"]) == 2
        _figures_ok(doc["figures"])
        pngs = sorted(d.glob("*.png"))
        assert pngs, name
        for p in pngs:
            _png_ok(p)
        assert sorted(d.glob("*.csv")), name
    gif = out / "local" / "fig3_local_trajectories.gif"
    with Image.open(gif) as im:
        assert im.n_frames > 1
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))


@pytest.mark.slow
def test_protocol_figures_have_the_paper_quantities(all_run):
    out, _ = all_run
    figs = {n: json.loads((out / n / "results.json").read_text())["figures"] for n in EXPERIMENTS}
    assert {"fig4b_transport"} <= set(figs["free_space"])
    assert set(figs["channels"]) >= {"fig5e_transport_square_channel", "fig5f_first_passage_cross_channel"}
    sig = figs["localization"]["fig4c_sigma_vs_lambda"]["full-control (baseline)"]
    assert [s["lam"] for s in sig] == [0.0, 0.434]
    assert sig[0]["mean"] < sig[1]["mean"]  # more disturbance, larger localization error
    timed = figs["timed_arrival"]["fig6d_arrival_time"]
    assert {"full-control (baseline) unconstrained", "full-control (baseline) constrained"} <= set(timed)
    assert timed["full-control (baseline) constrained"]["early"]["mean"] < 0.5
    c = timed["full-control (baseline) constrained"]
    assert c["in_window"]["window"] == 1.0 and 0.0 <= c["in_window"]["mean"] <= c["on_time"]["mean"] <= 1.0
    assert timed["full-control (baseline) unconstrained"]["mean"] < 3.0
    maps = figs["policy_maps"]
    assert "full-control (baseline)" in maps["fig2_policy_map_w"] and "translator (baseline)" in maps[
        "fig2_policy_map_v"]


def test_threads_sets_torch_and_numba_pools_and_null_leaves_them(tmp_path, monkeypatch):
    import mmtorchrl.eval.runner as runner

    calls = []
    monkeypatch.setattr(runner, "set_num_threads", calls.append)
    for threads, want in (("null", []), ("1", [1])):
        cfg = _cfg("experiment=steering", "policies=[baseline@full_control]", f"threads={threads}", "tensorboard=false",
                   "evaluate.steering.points=2")
        evaluate(cfg, str(tmp_path / threads))
        assert calls == want
        calls.clear()


@pytest.mark.slow
def test_baseline_json_reproducible_under_seed(tmp_path):
    def run(seed, sub):
        cfg = _cfg("experiment=[free_space,timed_arrival]", "policies=[baseline@rotor_R3]", f"seed={seed}",
                   "tensorboard=false")
        w = evaluate(cfg, str(tmp_path / sub))
        return [json.loads(Path(w[k]).read_text())["figures"] for k in ("free_space", "timed_arrival")]

    a, b, c = run(3, "a"), run(3, "b"), run(4, "c")
    assert a == b
    assert a != c


def test_learned_policy_goes_through_the_same_protocols(tmp_path):
    from mmtorchrl.agents.checkpoint import save_checkpoint
    from mmtorchrl.agents.networks import Actor, NetConfig

    net = NetConfig(motor="rotor", encoder="mlp", mlp_hidden=[8])
    torch.manual_seed(0)
    actor = Actor(net)
    meta = dict(motor="rotor", R=3.0, world="free_space", task="navigation", W=30, lam=None)
    ck = tmp_path / "rotor.pt"
    save_checkpoint(ck, dict(net=net.to_dict(), actor=actor.state_dict(), meta=meta))
    cfg = _cfg("experiment=[policy_maps,free_space]", f"policies=[{ck},baseline@rotor_R3]", "tensorboard=false")
    w = evaluate(cfg, str(tmp_path / "out"))
    doc = json.loads(Path(w["free_space"]).read_text())
    labels = set(doc["figures"]["fig4b_transport"])
    assert labels == {"rotor R=3 (rotor)", "rotor R=3 (baseline)"}


def test_steering_law_and_its_asymmetry(tmp_path):
    """experiment=steering: a random actor is not mirror-symmetric, the same weights exported with
    --mirror are (asymmetry 0), and so is the steer baseline, whose law is w' = clip(phi / (w_max t_c))."""
    from mmtorchrl.agents.checkpoint import export_policy, save_checkpoint
    from mmtorchrl.agents.networks import Actor, NetConfig

    net = NetConfig(motor="full_control", encoder="mlp", mlp_hidden=[16])
    torch.manual_seed(1)
    meta = dict(motor="full_control", R=1.0, world="free_space", task="navigation", W=30, lam=None)
    raw = tmp_path / "raw.pt"
    save_checkpoint(raw, dict(net=net.to_dict(), actor=Actor(net).state_dict(), meta=meta))
    sym = export_policy(raw, tmp_path / "sym.pt", mirror=True)
    cfg = _cfg("experiment=steering", f"policies=[{raw},{sym},baseline@full_control]", "tensorboard=false",
               "evaluate.steering.points=31")
    w = evaluate(cfg, str(tmp_path / "out"))
    asym = json.loads(Path(w["steering"]).read_text())["figures"]["steering_asymmetry"]
    assert asym["full-control (raw)"]["mean"] > 1e-3
    assert asym["full-control (sym)"]["mean"] < 1e-6 and asym["full-control (baseline)"]["mean"] < 1e-6
    rows = [r.split(",") for r in (tmp_path / "out" / "steering" / "steering.csv").read_text().splitlines()[1:]]
    base = [(float(r[1]), float(r[2])) for r in rows if r[0] == "full-control (baseline)"]
    assert len(base) == 31
    for phi, w_ in base:  # the steer law, turn = w_max t_c = 2 rad for R = 1 (the ends +-pi: either sign)
        if abs(phi) < 3.0:
            assert w_ == pytest.approx(max(-1.0, min(1.0, phi / 2.0)), abs=1e-4), phi
    _png_ok(tmp_path / "out" / "steering" / "steering_law.png")


def test_bad_inputs_are_one_line_config_errors(tmp_path):
    for bad in (["experiment=fig9"], ["policies=[no/such/file.pt]"], ["policies=[baseline@boat]"],
                ["experiment=channels", "policies=[baseline@translator]", "evaluate.channels.worlds=[maze]"]):
        with pytest.raises(ConfigError) as e:
            evaluate(_cfg(*bad, "tensorboard=false"), str(tmp_path))
        assert "\n" not in str(e.value)
    # baseline and DP settings out of range (not a TypeError / ZeroDivisionError inside the rollout), a policy
    # listed twice (not merged into one label): refused before any rollout, naming the field
    for bad, msg in ((["policies=[baseline@translator]", "baseline.cone=abc"], "baseline.cone: must be a number in (0, pi]"),
                     (["policies=[baseline@rotor]", "baseline.turn_gain=-2"], "baseline.turn_gain: must be a number > 0"),
                     (["policies=[baseline@rotor]", "baseline.lookahead=0"], "baseline.lookahead: must be an integer >= 1"),
                     (["policies=[baseline:dp@full_control]", "dp.spacing=0"], "dp.spacing: must be a number > 0"),
                     (["policies=[free_rotor_R1,free_rotor_R1]"], "policies: 'free_rotor_R1' is listed more than once")):
        with pytest.raises(ConfigError) as e:
            evaluate(_cfg("experiment=free_space", *bad, "tensorboard=false"), str(tmp_path / "bad"))
        assert str(e.value).startswith(msg) and "\n" not in str(e.value), str(e.value)
    assert not (tmp_path / "bad").exists() or not list((tmp_path / "bad").rglob("results.json"))
    with pytest.raises(ConfigError):
        resolve_policies([])


@pytest.mark.slow
def test_channel_seeds_follow_the_world_name_not_its_list_position(all_run, tmp_path):
    """The cross channel evaluated alone draws the same noise as in the default two-world list."""
    out, _ = all_run
    both = json.loads((out / "channels" / "results.json").read_text())["figures"]
    w = evaluate(_cfg("experiment=channels", f"policies={POLICIES}", "evaluate.channels.worlds=[cross_channel]",
                      "tensorboard=false"), str(tmp_path))
    alone = json.loads(Path(w["channels"]).read_text())["figures"]
    assert set(alone) == {k for k in both if k.endswith("cross_channel")}
    for k in alone:
        assert alone[k] == both[k], k


@pytest.mark.slow
def test_localization_seeds_follow_the_value_of_lambda(all_run, tmp_path):
    """sigma at one lambda evaluated alone equals its entry in a longer list (the tiny list [0, 0.434])."""
    out, _ = all_run
    both = json.loads((out / "localization" / "results.json").read_text())["figures"]["fig4c_sigma_vs_lambda"]
    w = evaluate(_cfg("experiment=localization", f"policies={POLICIES}", "evaluate.localization.lambdas=[0.434]",
                      "tensorboard=false"), str(tmp_path))
    alone = json.loads(Path(w["localization"]).read_text())["figures"]["fig4c_sigma_vs_lambda"]
    for label, sig in alone.items():
        assert [s["lam"] for s in sig] == [0.434]
        assert sig[0] == [s for s in both[label] if s["lam"] == 0.434][0], label


def test_summary_statistics():
    s = summary(torch.tensor([1.0, 2.0, 3.0, float("nan")]))
    assert s["n"] == 3 and s["missing"] == 1 and s["mean"] == pytest.approx(2.0) and s["std"] == pytest.approx(1.0)
    assert s["ci95"][0] == pytest.approx(2.0 - 4.303 / 3 ** 0.5, rel=1e-3)
    p = proportion(0, 100)
    assert p["mean"] == 0 and p["ci95"][0] == pytest.approx(0.0, abs=1e-12) and 0 < p["ci95"][1] < 0.05


@pytest.mark.slow
def test_channel_period_time_per_column(all_run, capsys):
    """PeriodOccupancy counts each motor in the pixel its centre is nearest to, modulo the period (x clamped
    into the channel); in the channels protocol the time per column of each world sums to the time per period,
    period / (transport speed), the same runs' fig5e figure."""
    import csv

    from tensordict import TensorDict

    from mmtorchrl.eval.protocols import PeriodOccupancy

    occ = PeriodOccupancy(5, 4)
    pose = torch.tensor([[1.4, 0.2, 0.0], [1.6, 3.6, 1.0], [-3.0, -0.6, 0.0], [9.0, 9.4, 0.0]])
    occ(0, TensorDict(pose=pose, batch_size=[4]))
    expected = torch.zeros(5, 4, dtype=torch.float64)
    expected[1, 0] = expected[2, 0] = expected[0, 3] = expected[4, 1] = 1.0  # 3.6 -> 4 = column 0; -0.6 -> -1 = 3
    assert torch.equal(occ.counts, expected)
    # 4 motor-steps of t_c = 0.1 tau while the motors travelled 8a in all (2 periods): 0.2 tau per period
    torch.testing.assert_close(occ.time_per_column(0.1, 8.0), torch.tensor([0.1, 0.05, 0.0, 0.05], dtype=torch.float64))
    assert torch.isnan(occ.time_per_column(0.1, 0.0)).all()  # no net progress: no period to divide by

    out, _ = all_run
    figs = json.loads((out / "channels" / "results.json").read_text())["figures"]
    rows = list(csv.DictReader(open(out / "channels" / "channel_period.csv")))
    assert (out / "channels" / "fig5g_channel_period.png").exists()
    for world, period in (("square_channel", 32), ("cross_channel", 36)):
        for label, s in figs[f"fig5e_transport_{world}"].items():
            t = [float(r["tau_per_period"]) for r in rows if r["policy"] == label and r["world"] == world]
            assert len(t) == period and min(t) >= 0.0
            assert sum(t) == pytest.approx(period / (s["mean"] * 20.0), rel=1e-4)
    # python -m mmtorchrl.cli.table <dir> --period: one row per column and a sum row per world
    from mmtorchrl.cli import table

    assert table.main([str(out / "channels"), "--period"]) == 0
    printed = capsys.readouterr().out
    assert "square_channel: tau per column" in printed and "cross_channel: tau per column" in printed
    sums = [line for line in printed.splitlines() if line.startswith("| per period |")]
    assert len(sums) == 2
    first = rows[0]["policy"]
    expect = sum(float(r["tau_per_period"]) for r in rows if r["policy"] == first and r["world"] == "square_channel")
    assert sums[0].split("|")[2].strip() == f"{expect:.3f}"


def test_blind_policy_in_a_channel_gets_a_note(capsys):
    """A free-space policy (no sensor input) evaluated in a channel: one stderr line says it cannot
    see the walls; a channel policy and a baseline get none."""
    from mmtorchrl.eval.protocols import _note_if_blind

    blind, sees, base = resolve_policies(["free_translator", "cross_translator", "baseline@translator"])
    assert _note_if_blind(blind, ["cross_channel"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot see the walls" in err[0] and "world=free_space" in err[0]
    assert not _note_if_blind(sees, ["cross_channel"]) and not _note_if_blind(base, ["cross_channel"])
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_channel_first_passage_runs_the_same_100a_course_in_both_channels(tmp_path, monkeypatch):
    """The paper's Fig. 5f: 1000 runs (14,5,0) -> (14,105), square vs cross; the trajectory panels run to
    the paper's trajectory targets, (14,105) square and (14,115) cross."""
    from mmtorchrl.eval import protocols

    seen = []
    real = protocols.start_state

    def recording(env, start, goal):
        seen.append((env.world, env.periodic, env.num_envs, tuple(goal[0].tolist())))
        return real(env, start, goal)

    monkeypatch.setattr(protocols, "start_state", recording)
    histograms, draw = [], protocols.figures.first_passage

    def first_passage_figure(hists, *a, **kw):
        histograms.extend(hists)
        return draw(hists, *a, **kw)

    monkeypatch.setattr(protocols.figures, "first_passage", first_passage_figure)
    evaluate(_cfg("experiment=channels", "policies=[baseline@full_control]", "evaluate.channels.first_passage_runs=6",
                  "evaluate.channels.show=2"), str(tmp_path))
    assert sorted(w for _, w, _ in histograms) == ["cross_channel", "square_channel"]
    assert all(len(fa) == 6 for _, _, fa in histograms)  # the first-passage runs, not the trajectory runs
    finite = [(w, n, g) for w, periodic, n, g in seen if not periodic]
    assert ("square_channel", 6, (14.0, 105.0)) in finite and ("cross_channel", 6, (14.0, 105.0)) in finite
    assert ("cross_channel", 2, (14.0, 115.0)) in finite  # the cross channel's trajectory runs
    assert not any(w == "square_channel" and g != (14.0, 105.0) for w, _, g in finite)
    rows = (tmp_path / "channels" / "first_passage.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 6


def test_arrival_summary_accounts_for_runs_that_never_arrived():
    """The arrivals' mean alone favours a policy that fails more often: the summary also gives the
    mean with the never-arrived counted at the cap (a lower bound) and the median over all runs."""
    from mmtorchrl.eval.stats import arrival_summary
    from mmtorchrl.eval.tables import rows

    nan = float("nan")
    s = arrival_summary(torch.tensor([1.0, 2.0, 3.0, nan]), cap=10.0, unit="tau")
    assert s["n"] == 3 and s["missing"] == 1 and s["mean"] == pytest.approx(2.0)
    assert s["mean_capped"] == pytest.approx((1 + 2 + 3 + 10) / 4) and s["cap"] == 10.0
    assert s["median_all"] == pytest.approx(2.0) and s["median"] == pytest.approx(2.0)  # lower medians (torch's)
    assert s["arrived"]["mean"] == pytest.approx(0.75)
    assert arrival_summary(torch.tensor([1.0, nan, nan]), cap=5.0)["median_all"] is None  # most never arrived
    every = arrival_summary(torch.tensor([1.0, 3.0]), cap=5.0)
    assert every["mean_capped"] == pytest.approx(every["mean"]) and every["median_all"] == pytest.approx(1.0)
    assert every["median"] == float(torch.tensor([1.0, 3.0]).median())
    (row,) = rows({"figures": {"fig3_first_arrival_noise": {"translator": s}}})
    assert row[2] == "3 (1 never)" and "all runs (never = 10): mean ≥ 4.00, median 2.00" in row[4]


@pytest.mark.slow
def test_fig4c_tensorboard_scalars_are_logged_at_1000_lambda(all_run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, _ = all_run
    acc = EventAccumulator(str(out / "tensorboard"), size_guidance={"scalars": 0})
    acc.Reload()
    tags = [t for t in acc.Tags()["scalars"] if t.startswith("evaluate/localization/fig4c_sigma_vs_lambda/")]
    assert tags
    for t in tags:
        assert sorted(e.step for e in acc.Scalars(t)) == [0, 434]  # evaluate=tiny's lambdas 0 and 0.434


@pytest.mark.parametrize("override,field", [
    ("evaluate.local.runs=-1", "evaluate.local.runs"), ("seed=abc", "seed"), ("seed=-3", "seed"),
    ("progress=nope", "progress"), ("threads=0", "threads"),
    ("evaluate.localization.lambdas=[0.1,-1]", "evaluate.localization.lambdas[1]"),
    ("evaluate.localization.lambdas=[]", "evaluate.localization.lambdas"),  # ran nothing, wrote an empty figure
    ("evaluate.channels.transport_duration=0", "evaluate.channels.transport_duration"),
])
def test_bad_evaluation_numbers_name_the_evaluate_field(override, field, tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "eval"), version_base=None):
        cfg = compose(config_name="evaluate", overrides=["evaluate=tiny", "experiment=free_space", override])
    with pytest.raises(ConfigError) as info:
        evaluate(cfg, str(tmp_path))
    assert str(info.value).startswith(field + ":") and "\n" not in str(info.value)
    assert not any(tmp_path.iterdir())
