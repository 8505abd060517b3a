"""docs/TRAINING.md's configuration reference and recipe table match conf/: every leaf key of the composed default
config and of every group option is documented with its value as written in conf/ (interpolations such as
${motor.max_steps} unresolved), the reference names no key that does not exist, and each recipe's row lists exactly the
group choices and settings by which `experiment=<recipe>` differs from its groups' defaults. Composes with Hydra's
compose API; nothing is trained or imported from torch."""
from __future__ import annotations

import os
import re

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
CONF = os.path.join(ROOT, "conf")
DOC = os.path.join(ROOT, "docs", "TRAINING.md")
GROUPS = ["motor", "world", "task", "agent", "replay", "collector", "imitation"]
ABSENT = "–"


def options(group: str) -> list[str]:
    folder = os.path.join(CONF, *group.split("/"))
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith(".yaml") and not f.startswith("_"))


def leaves(node, prefix: str = "") -> dict:
    """Flattened {dotted key: value}; an empty dict is a leaf of its own."""
    if isinstance(node, dict) and (node or not prefix):
        out = {}
        for k, v in node.items():
            out.update(leaves(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: node}


def parse_value(cell: str):
    """A documented value: `null`, `true`, numbers, [lists], {dicts}, or a bare string (`???`, `${...}`)."""
    text = cell.strip().strip("`").strip()
    if text in ("null", "~"):
        return None
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    if text[:1] in "[{":
        return yaml.safe_load(text)
    return text


def same(doc, conf) -> bool:
    if isinstance(doc, bool) or isinstance(conf, bool):
        return isinstance(doc, bool) and isinstance(conf, bool) and doc == conf
    return doc == conf


@pytest.fixture(scope="module")
def composed():
    """compose(overrides) -> (raw leaves without hydra, hydra's runtime choices)."""
    GlobalHydra.instance().clear()
    cache = {}
    with initialize_config_dir(config_dir=CONF, version_base=None):
        def get(*overrides: str):
            if overrides not in cache:
                cfg = compose("config", overrides=list(overrides), return_hydra_config=True)
                choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
                raw = OmegaConf.to_container(cfg, resolve=False)
                raw.pop("hydra")
                cache[overrides] = leaves(raw), choices
            return cache[overrides]

        yield get
    GlobalHydra.instance().clear()


def _section(text: str, heading: str) -> str:
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else len(text)]


def _table_rows(block: str) -> tuple[list[str], list[list[str]]]:
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    cells = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines]
    return cells[0], [r for r in cells[2:]]


def reference_tables() -> dict[str, tuple[list[str], list[list[str]]]]:
    """{group or top-level node named first in a ### heading: (header, rows)} of the configuration reference."""
    with open(DOC) as f:
        ref = _section(f.read(), "Configuration reference")
    tables = {}
    for part in re.split(r"\n### ", ref)[1:]:
        heading, _, body = part.partition("\n")
        named = re.match(r"`([^`]+)`", heading)
        if named:  # a subsection without a code-span name (the comparison with Table 1) is prose
            tables[named.group(1)] = _table_rows(body)
    return tables


TABLES = reference_tables()
TOP = [name for name in TABLES if name not in GROUPS and name != "hydra/launcher"]  # env, train, ship and resume


def _key(cell: str) -> str:
    m = re.fullmatch(r"`([^`]+)`", cell)
    assert m, f"reference key cell {cell!r} is not one code span"
    return m.group(1)


def test_the_reference_covers_every_group_and_top_level_node():
    assert set(GROUPS + ["hydra/launcher"]) <= set(TABLES), sorted(TABLES)
    assert {"env", "train"} <= set(TOP), TOP


def test_top_level_keys_and_defaults(composed):
    conf, _ = composed()
    expected = {k: v for k, v in conf.items() if k.split(".")[0] not in GROUPS}
    documented = {}
    for name in TOP:
        header, rows = TABLES[name]
        assert header == ["key", "default", "meaning"], header
        for row in rows:
            key = _key(row[0])
            assert key not in documented, f"{key} documented twice"
            documented[key] = row[1]
            assert row[-1], f"{key}: no meaning given"
    assert set(documented) - set(expected) == set(), f"documented keys that do not exist: {set(documented) - set(expected)}"
    assert set(expected) - set(documented) == set(), f"undocumented keys: {sorted(set(expected) - set(documented))}"
    for key, cell in documented.items():
        assert same(parse_value(cell), expected[key]), f"{key}: documented {cell}, conf/ has {expected[key]!r}"


@pytest.mark.parametrize("group", GROUPS)
def test_group_options_keys_and_values(composed, group):
    header, rows = TABLES[group]
    assert header[0] == "key" and header[-1] == "meaning", header
    assert header[1:-1] == options(group), f"{group}: columns {header[1:-1]} != options {options(group)}"
    per_option = {}
    for opt in options(group):
        conf, _ = composed(f"{group}={opt}")
        per_option[opt] = {k: v for k, v in conf.items() if k.split(".")[0] == group}
    rows_by_key = {_key(r[0]): r for r in rows}
    assert len(rows_by_key) == len(rows), f"{group}: a key documented twice"
    every_key = set().union(*per_option.values())
    assert set(rows_by_key) - every_key == set(), f"{group}: documented keys that do not exist: {set(rows_by_key) - every_key}"
    assert every_key - set(rows_by_key) == set(), f"{group}: undocumented keys: {sorted(every_key - set(rows_by_key))}"
    for key, row in rows_by_key.items():
        assert row[-1], f"{key}: no meaning given"
        for opt, cell in zip(header[1:-1], row[1:-1]):
            if key in per_option[opt]:
                assert same(parse_value(cell), per_option[opt][key]), \
                    f"{key} ({group}={opt}): documented {cell}, conf/ has {per_option[opt][key]!r}"
            else:
                assert cell == ABSENT, f"{key} ({group}={opt}) does not exist, documented as {cell}"


def test_launcher_options_keys_and_values():
    """hydra/launcher: the keys our files set (the plugins' other schema fields are theirs to document)."""
    header, rows = TABLES["hydra/launcher"]
    opts = options("hydra/launcher")
    assert header[1:-1] == opts, header
    files = {}
    for opt in opts:
        with open(os.path.join(CONF, "hydra", "launcher", opt + ".yaml")) as f:
            node = yaml.safe_load(f)
        node.pop("defaults")
        files[opt] = {f"hydra.launcher.{k}": v for k, v in leaves(node).items()}
    rows_by_key = {_key(r[0]): r for r in rows}
    every_key = set().union(*files.values())
    assert set(rows_by_key) == every_key, (set(rows_by_key) ^ every_key)
    for key, row in rows_by_key.items():
        assert row[-1], f"{key}: no meaning given"
        for opt, cell in zip(opts, row[1:-1]):
            if key in files[opt]:
                assert same(parse_value(cell), files[opt][key]), f"{key} ({opt}): documented {cell}, conf/ has {files[opt][key]!r}"
            else:
                assert cell == ABSENT, f"{key} ({opt}) does not exist, documented as {cell}"


def recipe_rows() -> dict[str, list[str]]:
    with open(DOC) as f:
        section = _section(f.read(), "Recipes of the shipped policies")
    table = section[section.index("\n| recipe |"):]
    header, rows = _table_rows(table[:table.find("\n\n", 1)] if "\n\n" in table[1:] else table)
    assert header[:3] == ["recipe", "groups", "settings"], header
    return {_key(r[0]): r for r in rows}


def recipe_diff(composed, recipe: str) -> tuple[dict, dict]:
    """(group choices other than the default's, settings that differ from those groups' own values)."""
    conf, choices = composed(f"experiment={recipe}")
    _, default_choices = composed()
    base, _ = composed(*(f"{g}={choices[g]}" for g in GROUPS))
    groups = {g: choices[g] for g in GROUPS if choices[g] != default_choices[g]}
    settings = {k: v for k, v in conf.items() if k not in base or not same(v, base[k])}
    lost = [k for k in base if k not in conf and not any(c.startswith(k + ".") for c in conf)]
    assert not lost, f"{recipe} drops {lost}"
    return groups, settings


def test_every_recipe_has_a_row():
    assert set(recipe_rows()) == set(options("experiment"))


@pytest.mark.slow  # composes every recipe
@pytest.mark.parametrize("recipe", options("experiment"))
def test_recipe_row_lists_what_the_recipe_changes(composed, recipe):
    row = recipe_rows()[recipe]
    groups, settings = recipe_diff(composed, recipe)
    doc_groups = dict(span.split("=", 1) for span in re.findall(r"`([^`=]+=[^`]+)`", row[1]))
    assert doc_groups == groups, f"{recipe}: groups documented {doc_groups}, conf/ {groups}"
    doc_settings = dict(span.split("=", 1) for span in re.findall(r"`([^`=]+=[^`]+)`", row[2]))
    assert set(doc_settings) == set(settings), \
        f"{recipe}: settings documented but not set {set(doc_settings) - set(settings)}, set but not documented " \
        f"{set(settings) - set(doc_settings)}"
    for key, cell in doc_settings.items():
        assert same(parse_value(cell), settings[key]), f"{recipe}: {key} documented {cell}, conf/ has {settings[key]!r}"
    assert row[3], f"{recipe}: no reason given"


def test_parse_value_tells_values_apart():
    assert parse_value("`null`") is None and parse_value("`true`") is True and parse_value("`0`") == 0
    assert parse_value("`1.0e-6`") == 1e-6 and parse_value("`[256, 256]`") == [256, 256]
    assert parse_value("`${motor.max_steps}`") == "${motor.max_steps}" and parse_value("`{}`") == {}
    assert not same(parse_value("`1`"), True) and not same(parse_value("`0.001`"), 0.01)
