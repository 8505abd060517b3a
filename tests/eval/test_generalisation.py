"""The generalisation benchmark (evaluate.py experiment=generalisation): its fixed map splits are
disjoint and training's default maps lie in the train split, the committed chip maps are their
drawings and have a free path, the protocol reports its documented keys for a baseline and a shipped
policy, and bad settings are one-line errors."""
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from mmtorchrl import ConfigError
from mmtorchrl.eval import chip_maps, splits
from mmtorchrl.eval.runner import evaluate
from mmtorchrl.names import EXPERIMENTS, FAMILIES
from mmtorchrl.physics.generators import endpoints, prepared
from mmtorchrl.physics.maps import load_map

ROOT = Path(__file__).resolve().parents[2]


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "eval"), version_base=None):
        return compose(config_name="evaluate", overrides=["evaluate=tiny", "progress=false", "tensorboard=false",
                                                          "experiment=generalisation", *overrides])


def test_splits_are_disjoint_and_training_default_maps_are_in_train():
    names = list(splits.SPLITS)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not set(splits.SPLITS[a]) & set(splits.SPLITS[b]), (a, b)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose(config_name="config", overrides=["world=random"])
    seed, count = int(cfg.world.seed), int(cfg.world.maps)
    assert splits.split_of(seed) == "train" and splits.split_of(seed + count - 1) == "train"
    test = splits.split_seeds("test", 20)
    assert test[0] == 20_000 and all(splits.split_of(s) == "test" for s in test)
    assert splits.split_of(15_000) is None


def test_the_benchmark_defaults_to_the_test_split_and_fixed_maps_no_training_names():
    for sizes in ("paper", "tiny"):
        g = _cfg(f"evaluate={sizes}").evaluate.generalisation
        assert g.split == "test" and set(g.families) == set(FAMILIES)
        assert set(g.fixed) <= set(splits.CHANNEL_WORLDS + splits.CHIP_MAPS)
    assert "generalisation" in EXPERIMENTS


@pytest.mark.parametrize("name", splits.CHIP_MAPS)
def test_chip_maps_are_their_drawings_and_have_a_free_path(name):
    assert set(chip_maps.MAPS) == set(splits.CHIP_MAPS)
    grid = load_map(splits.fixed_world(name))
    drawn = chip_maps.MAPS[name]()
    assert grid.shape == drawn.shape == (60, 90)
    assert np.array_equal(grid != 0, drawn != 0), "run python -m mmtorchrl.eval.chip_maps"
    ends = endpoints(grid, prepared(grid))
    assert ends is not None
    (sx, sy), (gx, gy) = ends
    assert sy <= 4 and gy >= 85  # the way in at y = 0, the way out at the last column
    assert 0.1 < grid.mean() < 0.8  # walls, and room between them


@pytest.mark.parametrize("override, words", [
    ("evaluate.generalisation.maps=0", "evaluate.generalisation.maps: must be an integer >= 1"),
    ("evaluate.generalisation.maps=5000", "evaluate.generalisation.maps: must be in [1, 1000]"),
    ("evaluate.generalisation.split=holdout", "evaluate.generalisation.split: unknown 'holdout'"),
    ("evaluate.generalisation.time_limit=-1", "evaluate.generalisation.time_limit: must be a number > 0"),
    ("evaluate.generalisation.show=-1", "evaluate.generalisation.show: must be an integer >= 0"),
    ("evaluate.generalisation.families=[mazes]", "evaluate.generalisation.families: unknown 'mazes'"),
    ("evaluate.generalisation.families=maze", "evaluate.generalisation.families: must be a list"),
    ("evaluate.generalisation.fixed=[nowhere.png]", "evaluate.generalisation.fixed: unknown 'nowhere.png'"),
    ("evaluate.generalisation.fixed=[chip,chip]", "evaluate.generalisation.fixed: 'chip' is listed more than once"),
    ("evaluate.generalisation.fixed=[] evaluate.generalisation.families=[]", "families and fixed are both empty"),
    ("evaluate.generalisation.channel_policies=[no_such_policy]",
     "evaluate.generalisation.channel_policies[0]: 'no_such_policy' is neither"),
])
def test_bad_settings_are_one_line_errors(override, words):
    with pytest.raises(ConfigError) as err:
        evaluate(_cfg(*override.split(), "policies=[baseline@full_control]"), "/nonexistent")
    assert words in str(err.value) and "\n" not in str(err.value)


def test_a_map_without_a_way_across_is_a_one_line_error(tmp_path):
    grid = np.zeros((40, 60), dtype=np.uint8)
    grid[:, 30:33] = 1  # a wall across the whole map
    path = tmp_path / "closed.npy"
    np.save(path, grid)
    with pytest.raises(ConfigError, match=r"closed.npy'? has no path where a motor fits"):
        evaluate(_cfg("policies=[baseline@full_control]", "evaluate.generalisation.families=[]",
                      f"evaluate.generalisation.fixed=[{path}]"), str(tmp_path / "out"))


@pytest.mark.slow
def test_protocol_reports_arrival_and_time_vs_planner(tmp_path):
    """A planner baseline and a shipped policy (whose planner reference the protocol adds) on one maze
    of the test split and the chip map: the documented keys, the planner's ratio to itself 1."""
    cfg = _cfg("policies=[baseline@full_control]", "evaluate.generalisation.fixed=[chip]",
               "evaluate.generalisation.families=[maze]",
               "evaluate.generalisation.channel_policies=[square_rotor_R1]")
    doc = json.loads(Path(evaluate(cfg, str(tmp_path))["generalisation"]).read_text())
    figs = doc["figures"]
    assert set(figs) == {"generalisation_maze", "generalisation_chip"}
    planner = "full-control (baseline)"
    for family, per in figs.items():
        assert set(per) == {planner, "rotor R=1 (square_rotor_R1)", "rotor R=1 (planner)"}, family
        for label, s in per.items():
            assert {"arrived", "mean", "median", "vs_planner", "planner", "maps", "cap"} <= set(s)
            assert s["n"] + s["missing"] == 2 and s["maps"] == 1  # tiny: 2 runs on 1 map per family
            assert 0 <= s["arrived"]["mean"] <= 1 and s["arrived"]["ci95"][0] <= s["arrived"]["mean"]
        assert per["rotor R=1 (square_rotor_R1)"]["planner"] == "rotor R=1 (planner)"
        assert per["rotor R=1 (planner)"]["spec"] == "baseline:planner@rotor_R1"
        own = per[planner]["vs_planner"]
        if own["n"]:
            assert own["mean"] == pytest.approx(1.0) and own["ratio_of_means"] == pytest.approx(1.0)
    # the planner reaches the goal of the chip within 8 tau (its course is ~6 tau at full speed)
    assert figs["generalisation_chip"][planner]["arrived"]["mean"] == 1.0
    with open(tmp_path / "generalisation" / "generalisation.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 2 * 2  # controllers x maps x runs
    for r in rows:
        if r["policy"] == planner:
            assert (r["arrival_tau"] == r["planner_tau"]) or math.isnan(float(r["arrival_tau"]))
    assert (tmp_path / "generalisation" / "generalisation_arrival.png").stat().st_size > 0
    for family in ("maze", "chip"):  # tiny: show=1, each controller's first run on each map
        assert (tmp_path / "generalisation" / f"generalisation_{family}.png").stat().st_size > 0
    assert OmegaConf.to_container(cfg.evaluate.generalisation)["split"] == doc["protocol"]["split"]


def test_the_added_planner_is_drawn_as_a_classical_controller():
    from mmtorchrl.eval.figures import line_style

    assert line_style("rotor R=1 (planner)") == line_style("rotor R=1 (baseline)")
    assert line_style("rotor R=1 (planner)") != line_style("rotor R=1 (square_rotor_R1)")


def test_the_results_table_shows_the_time_relative_to_the_planner():
    from mmtorchrl.eval.protocols import vs_planner
    from mmtorchrl.eval.stats import arrival_summary
    from mmtorchrl.eval.tables import rows

    nan = float("nan")
    times, planner = torch.tensor([2.0, 3.0, nan, 4.0]), torch.tensor([1.0, 2.0, 2.0, nan])
    s = arrival_summary(times, 10.0, unit="tau", planner="planner@full_control", vs_planner=vs_planner(times, planner))
    assert s["vs_planner"]["n"] == 2 and s["vs_planner"]["ratio_of_means"] == pytest.approx(5.0 / 3.0)
    (row,) = rows({"figures": {"generalisation_maze": {"policy": s}}})
    assert "vs planner@full_control: 1.75 [" in row[4] and "ratio of means 1.67x (2 pairs)" in row[4]


@pytest.fixture
def drawn_cells(monkeypatch):
    """What figures.save is handed: the tag and, per cell, whether it is drawn and its lines' (x, y) points."""
    from mmtorchrl.eval import figures

    seen, real = {}, figures.save

    def save(fig, path, writer=None, tag=None):
        seen.update(tag=tag, axes=[(ax.axison, [ln.get_xydata().copy() for ln in ax.lines]) for ax in fig.axes])
        return real(fig, path, writer, tag)

    monkeypatch.setattr(figures, "save", save)
    return seen


def test_map_trajectories_draws_a_row_per_controller_and_leaves_missing_cells_empty(tmp_path, drawn_cells):
    """The generalisation figure: controllers in rows, maps in columns, each trajectory on its map
    (y along the map drawn horizontally)."""
    from mmtorchrl.eval import figures

    grid = np.zeros((20, 30), dtype=np.uint8)
    grid[5:10, 12:15] = 1
    run = np.stack([np.full(40, 15.0), np.linspace(2, 28, 40), np.zeros(40)], -1)
    panels = [("planner", {"a": (grid, [run], (15.0, 28.0)), "b": (grid.T.copy(), [run[:, [1, 0, 2]]], (28.0, 15.0))}),
              ("policy", {"a": (grid, [run[:10]], (15.0, 28.0))})]
    figures.map_trajectories(panels, ["a", "b"], str(tmp_path / "t.png"), tag="generalisation_x")
    assert (tmp_path / "t.png").stat().st_size > 0 and drawn_cells["tag"] == "generalisation_x"
    axes = drawn_cells["axes"]
    assert len(axes) == 4 and [on for on, _ in axes] == [True, True, True, False]  # policy has no run on map b
    line, goal = axes[0][1]
    assert np.allclose(line, run[:, [1, 0]]) and np.allclose(goal, [[28.0, 15.0]])  # (y, x) drawn
    assert len(axes[2][1][0]) == 10  # the policy's run as given (cut at its arrival by the protocol)


def test_map_trajectories_wraps_many_maps_into_rows_of_at_most_five(tmp_path, drawn_cells):
    from mmtorchrl.eval import figures

    grid = np.zeros((20, 30), dtype=np.uint8)
    run = np.stack([np.full(5, 10.0), np.linspace(2, 28, 5)], -1)
    names = list("abcdefg")
    figures.map_trajectories([("p", {n: (grid, [run], (10.0, 28.0)) for n in names})], names, str(tmp_path / "t.png"))
    assert [on for on, _ in drawn_cells["axes"]] == [True] * 7 + [False] * 3  # 7 maps in two rows of 5, 3 empty
