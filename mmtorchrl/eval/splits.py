"""The fixed map splits of the generalisation benchmark, and the fixed maps beside them.

Generated maps (world=random, mmtorchrl/physics/generators.py) are named by family and seed. Per
family the seeds are split into disjoint ranges:

- train: 0 - 9999 (world.seed and world.seed + world.maps - 1 of training; the default world.seed 0);
- validation: 10000 - 10999 (choosing among trained policies or settings);
- test: 20000 - 20999 (what `evaluate.py experiment=generalisation` runs by default: its first
  evaluate.generalisation.maps seeds).

The same seed draws a different map in each family, and the generator is a pure function of its
settings, so a split names the same maps on every machine. Beside the generated maps the benchmark
runs fixed maps: the paper's square and cross channels and the hand-drawn chip-like maps committed in
mmtorchrl/eval/maps/ (`mmtorchrl.eval.chip_maps`), none of which a world=random training sees, or any
.png/.npy map file. Light (no torch): evaluate.py checks its settings before torch loads.
"""
from __future__ import annotations

import os

from mmtorchrl.errors import ConfigError, shown
from mmtorchrl.names import FAMILIES

SPLITS = {"train": range(0, 10_000), "validation": range(10_000, 11_000), "test": range(20_000, 21_000)}
CHANNEL_WORLDS = ("square_channel", "cross_channel")
CHIP_MAPS = ("serpentine", "zigzag", "chip")  # mmtorchrl/eval/maps/<name>.png
MAPS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "maps")


def split_of(seed: int) -> str | None:
    """The split a generated map's seed belongs to (None: in none of them)."""
    return next((name for name, seeds in SPLITS.items() if int(seed) in seeds), None)


def held_out_warning(world) -> str | None:
    """A warning line when a training's generated maps (world=random: seeds world.seed .. world.seed +
    world.maps - 1) reach into the validation or test split, whose maps the benchmark counts as unseen."""
    if not hasattr(world, "get") or world.get("name") != "random":
        return None
    try:
        first, count = int(world.get("seed", 0)), int(world.get("maps", 1))
    except (TypeError, ValueError):
        return None  # the range checks answer that
    last = first + count - 1
    hit = [name for name, seeds in SPLITS.items() if name != "train" and first <= seeds.stop - 1 and last >= seeds.start]
    if not hit:
        return None
    span = " and ".join(f"{h} ({SPLITS[h].start}-{SPLITS[h].stop - 1})" for h in hit)
    return (f"warning: world.seed {first} .. {last} trains on maps of the generalisation benchmark's "
            f"{span} split{'s' if len(hit) > 1 else ''}; its figures for this policy are then not on unseen maps (training seeds: 0-9999)")


def split_seeds(split: str, count: int) -> list:
    """The first `count` map seeds of `split` (one-line ConfigError beyond its size)."""
    if split not in SPLITS:
        raise ConfigError(f"evaluate.generalisation.split: unknown {shown(split)}; allowed: {', '.join(SPLITS)}")
    seeds = SPLITS[split]
    if not 1 <= int(count) <= len(seeds):
        raise ConfigError(f"evaluate.generalisation.maps: must be in [1, {len(seeds)}] (the {split} split's "
                          f"size), got {shown(count)}")
    return list(seeds[: int(count)])


def fixed_world(name: str) -> str:
    """The world of a fixed map: a channel world, a committed chip map's file, or a .png/.npy path."""
    if name in CHANNEL_WORLDS:
        return name
    if name in CHIP_MAPS:
        return os.path.join(MAPS_DIR, f"{name}.png")
    if str(name).lower().endswith((".png", ".npy")) and os.path.isfile(name):
        return str(name)
    raise ConfigError(f"evaluate.generalisation.fixed: unknown {shown(name)}; allowed: "
                      f"{', '.join(CHANNEL_WORLDS + CHIP_MAPS)} or an existing .png/.npy map file")


def fixed_label(name: str) -> str:
    """A fixed map's family name in the tables: its name, or a map file's stem."""
    return os.path.splitext(os.path.basename(name))[0] if str(name).lower().endswith((".png", ".npy")) else name


def check_settings(cfg) -> None:
    """evaluate.generalisation's lists (the numbers are config_rules.EVALUATE_RULES'): families of
    generated maps and fixed maps, not both empty, each known and given once; its extra policies a
    list of policy specs."""
    from omegaconf import OmegaConf

    from mmtorchrl.names import check_policy_spec

    def listed(key):
        value = cfg.get(key)
        if not (OmegaConf.is_list(value) or isinstance(value, (list, tuple))):
            raise ConfigError(f"evaluate.generalisation.{key}: must be a list ([] for none), got {shown(value)}")
        return [str(v) for v in value]

    families, fixed = listed("families"), listed("fixed")
    for key, names in (("families", families), ("fixed", fixed)):
        twice = sorted({str(n) for n in names if names.count(n) > 1})
        if twice:
            raise ConfigError(f"evaluate.generalisation.{key}: {shown(twice[0])} is listed more than once")
    for f in families:
        if f not in FAMILIES:
            raise ConfigError(f"evaluate.generalisation.families: unknown {shown(f)}; allowed: {', '.join(FAMILIES)}")
    for name in fixed:
        fixed_world(str(name))
    if not families and not fixed:
        raise ConfigError("evaluate.generalisation: families and fixed are both empty; give at least one map")
    labels = [fixed_label(str(n)) for n in fixed]
    clash = sorted({n for n in labels if labels.count(n) > 1 or n in FAMILIES})
    if clash:
        raise ConfigError(f"evaluate.generalisation.fixed: two maps would share the name {shown(clash[0])}; "
                          f"rename one of the files")
    for i, spec in enumerate(listed("channel_policies")):
        field = f"evaluate.generalisation.channel_policies[{i}]"
        try:
            check_policy_spec(spec, field)
        except ConfigError as exc:  # a baseline's own message names the policy, not the field
            raise ConfigError(str(exc) if str(exc).startswith(field) else f"{field}: {exc}") from None
