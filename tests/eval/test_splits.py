"""A training on generated maps is warned when its seeds reach the benchmark's held-out splits."""
from omegaconf import OmegaConf

from mmtorchrl.eval.splits import held_out_warning


def _world(**kw):
    return OmegaConf.create({"name": "random", "seed": 0, "maps": 1, **kw})


def test_training_seeds_are_quiet_and_held_out_ones_are_named():
    assert held_out_warning(_world()) is None and held_out_warning(_world(seed=9936, maps=64)) is None
    assert held_out_warning(OmegaConf.create({"name": "square_channel"})) is None
    line = held_out_warning(_world(seed=9990, maps=64))  # 9990 .. 10053: the validation split's first maps
    assert line.startswith("warning: world.seed 9990 .. 10053 ") and "validation (10000-10999)" in line
    assert "test" not in line.split("benchmark's")[1].split("split")[0]
    both = held_out_warning(_world(seed=10500, maps=10000))
    assert "validation (10000-10999) and test (20000-20999) splits;" in both and "\n" not in both
