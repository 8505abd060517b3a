"""Bad input, systematically: every leaf of train.py's and evaluate.py's composed configs, given
values that are wrong for it (wrong type, out of range, nan/inf, empty lists, unicode, 10 000-character
values), plus unknown keys, group options, malformed grammar and malformed map files (the keywords of
MotorEnv and the gymnasium envs: tests/envs/test_env_keywords.py). Each must end in one
`error: <field>: ...` line and exit status 2 (a ConfigError in library code), with no traceback and
nothing written into the run dir.

The in-process path is the scripts' own: `mmtorchrl.cli.check_overrides` (grammar, keys, group
options; train.py and evaluate.py call it before Hydra starts), the config composed with the
override, then under `one_line_errors` what the script's main builds before any work:
`Trainer(cfg, run_dir)` (train.py) or `mmtorchrl.eval.runner.evaluate` up to its
`prepare(cfg)` (evaluate.py). A value override is applied to one composed default config with
Hydra's own override parser and `ConfigLoaderImpl`'s override step (a full compose costs ~0.2 s:
hundreds of cases would take minutes); `test_applied_override_is_what_compose_gives` checks that
this is what composing with the override gives, and the slow tests run the scripts themselves.
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import json
import os
import shutil
import subprocess
import sys

import pytest
from hydra import compose, initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from mmtorchrl import ConfigError
from mmtorchrl.cli.common import one_line_errors
from mmtorchrl.cli.overrides import check_overrides
from mmtorchrl.config_rules import CHOICES, EVALUATE_RULES, POINTS, TRAIN_RULES

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CONF, EVAL_CONF = os.path.join(ROOT, "conf"), os.path.join(ROOT, "conf", "eval")
LONG = 10_000  # characters of a "very long" value


def _nullable(rules: dict, prefix: str) -> dict:
    """A dataclass's RULES as config leaves that default to null (null: the dataclass's default)."""
    return {f"{prefix}.{k}": (f"{r}|null" if isinstance(r, str) else r + (None,)) for k, r in rules.items()}


def _kinds():
    from mmtorchrl.agents.factories import LOSSES
    from mmtorchrl.agents.hindsight import STRATEGIES
    from mmtorchrl.agents.networks import ENCODERS
    from mmtorchrl.controllers.dp import DPSettings
    from mmtorchrl.controllers.params import BaselineParams
    from mmtorchrl.envs.tasks import TASKS
    from mmtorchrl.physics.motors import MOTOR_TYPES

    # leaves config_rules does not list: checked where they are used before any work (MotorEnv, TaskSpec,
    # the network, loss and hindsight factories). "world" and "device" are kinds of this module (below).
    train_other = {
        "motor.name": MOTOR_TYPES, "world.name": "world", "world.periodic": "bool",
        "task.name": TASKS, "task.threshold": ">0", "task.T_c": ">=0",
        "agent.loss": LOSSES, "agent.encoder": ("auto", *ENCODERS), "replay.her_strategy": STRATEGIES,
        "env.num_envs": "int>=1", "env.lam": ">=0|null", "env.brownian": "bool",
        "env.translational_noise": "bool|null", "env.rotational_noise": "bool|null",
        "env.max_steps": "int>=1|null", "env.sensor_size": "int>=2", "env.device": "device",
        "env.min_target_distance": ">=threshold|null", "env.backend": ("auto", "torch", "numba"),
    }
    train = {**TRAIN_RULES, **_nullable(DPSettings.RULES, "imitation.dp"), **train_other,
             "imitation.demonstrator_params": BaselineParams.RULES}  # an empty dict of optional fields
    evaluate = {**EVALUATE_RULES, **_nullable(BaselineParams.RULES, "baseline"), **_nullable(DPSettings.RULES, "dp"),
                "experiment": "experiment", "policies": "policies",
                "evaluate.generalisation.families": "families", "evaluate.generalisation.fixed": "fixed maps",
                "evaluate.generalisation.channel_policies": "policy list"}
    return train, evaluate


TRAIN_KINDS, EVALUATE_KINDS = _kinds()

# Leaves given no generated bad values, and why.
EXCLUDED = {
    "resume": "a checkpoint path: checkpoint (.pt) loading has its own tests (tests/agents/test_checkpoint_safety.py)",
    "train.logger.project": "a name (wandb's project, mlflow's experiment): any value is one",
    "agent.init_policy": "a policy spec, like resume a path: tests/agents/test_init_policy.py",
}

UNICODE = ["'π'", "'ü'", "'🚀'"]  # quoted: unquoted, they are malformed overrides (MALFORMED below)


def bad_values(kind, i: int = 0) -> list[str]:
    """Override values (Hydra grammar) that `kind` refuses, one of each class (wrong type, out of range,
    non-finite, unicode, 10 000 characters, null where not allowed); where a class has several
    variants, the i-th (leaf i of a config gets variant i). `kind`: a config_rules rule, a tuple of
    allowed strings (None among them: null allowed) or one of the kinds of SPECIAL. Out of range:
    below the rule's bound and, for integers, beyond int64 (they overflow inside torch); a huge finite
    float is not generated where a rule has no upper bound (a learning rate of 1e300 is a choice, not
    a malformed value), and a float where a float goes is no error."""
    def pick(*variants):
        return variants[i % len(variants)]

    uni, long = pick(*UNICODE), pick("x" * LONG, "'" + "é" * LONG + "'")
    if isinstance(kind, tuple):
        out = [pick("nope", "''", kind[0].upper()), pick("1", "true"), pick(f"[{kind[0]}]", f"{{x: {kind[0]}}}"),
               uni, long]
        return out + ([] if None in kind else ["null"])
    if kind in POINTS:
        n = POINTS[kind][0]
        return ["null", "5", pick("abc", "true"), "[]", "[" + ",".join(["1"] * (n + 1)) + "]",
                "[" + ",".join([pick("nan", "inf", "abc")] + ["0"] * (n - 1)) + "]", f"[{uni}" + ",0" * (n - 1) + "]",
                long]
    if kind.startswith("list of "):
        inner = kind[len("list of "):]
        inner = CHOICES.get(inner, inner)
        flat = [v for v in bad_values(inner, i) if not v.startswith(("[", "{")) and v != "null"][:3]
        return ["null", "[]", pick("5", "abc"), *(f"[{v}]" for v in flat)]
    base, _, null = kind.partition("|")
    out = [] if null else ["null"]
    if base in SPECIAL:
        return out + SPECIAL[base]
    if base == "bool":
        return out + [pick("maybe", "yes", "off"), pick("1", "0"), pick("[true]", "{x: true}"), uni, long]
    out += [pick("abc", "''"), "true", pick("[1]", "{x: 1}"), pick("nan", "inf", "-inf"), uni, long]
    if base.startswith("int"):
        low = int(base[len("int>="):]) if ">=" in base else None
        out += ["1.5", pick("1e30", str(2**63), str(-2**63))] + ([str(low - 1)] if low is not None else [])
    else:
        out += {">0": ["0", "-1"], ">=0": ["-1e-9"], "(0,1]": ["0", "1.5"], "[0,1]": ["-0.5", "1.5"],
                "[0,1)": ["-0.5", "1"], "(0,pi]": ["0", "4"], ">=threshold": ["0.5", "-1"]}.get(base, [])
    return out


SPECIAL = {  # kinds of leaves that take a name or a path
    "world": ["moon", "''", "1", "[free_space]", *UNICODE, "x" * LONG, "/no/such/map.png", "no_such.npy"],
    "device": ["tpu", "cuda:x", "''", "1", "[cpu]", *UNICODE, "x" * LONG],
    "experiment": ["nope", "[]", "[free_space,nope]", "1", *UNICODE, "x" * LONG, "[[free_space]]"],
    "policies": ["[]", "no_such_policy", "[baseline@hovercraft]", "[baseline:nope]", "1", "[1]", *UNICODE,
                 "x" * LONG, "[baseline@full_control,baseline@full_control]", "{x: 1}"],
    # evaluate.generalisation's lists (mmtorchrl.eval.splits.check_settings; [] is none, null an error)
    "families": ["[mazes]", "maze", "[maze,maze]", "1", "[1]", "{x: 1}", "['π']", "x" * LONG],
    "fixed maps": ["[moon]", "[no_such.png]", "chip", "[chip,chip]", "1", "[[chip]]", "{x: 1}", "['🚀']", "x" * LONG],
    "policy list": ["[no_such_policy]", "[baseline@hovercraft]", "square_full_control", "1", "{x: 1}", "['ü']",
                    "x" * LONG],
}


def _compose(conf: str, name: str, overrides=()):
    with initialize_config_dir(config_dir=conf, version_base=None):
        return compose(config_name=name, overrides=list(overrides))


def leaves(node, prefix: str = ""):
    """Dotted paths of every leaf (a value, a list or an empty dict) of a config."""
    for k in node.keys():
        child, path = node._get_node(k), f"{prefix}{k}"
        if OmegaConf.is_dict(child) and len(child):
            yield from leaves(child, path + ".")
        else:
            yield path


def value_cases(cfg, kinds: dict) -> list[tuple[str, str]]:
    """(override, field) for every leaf of `cfg` and every bad value of its kind. Every leaf must have
    a kind or be EXCLUDED: a new config key cannot slip by."""
    out = []
    for i, key in enumerate(leaves(cfg)):
        if key in EXCLUDED:
            continue
        assert key in kinds, f"{key}: give it a kind (TRAIN_KINDS / EVALUATE_KINDS) or a reason in EXCLUDED"
        if isinstance(kinds[key], dict):  # an empty dict of optional fields: each one added (+key.field=...)
            out.append((f"+{key}.nope=1", key))
            out += [(f"+{key}.{k}={v}", f"{key}.{k}") for j, (k, rule) in enumerate(kinds[key].items())
                    for v in bad_values(rule, i + j) if v != "null"]
        else:
            out += [(f"{key}={v}", key) for v in bad_values(kinds[key], i)]
    return out


@functools.lru_cache(maxsize=None)
def _parsed(prefix: str, value: str):
    """The parsed override `<prefix>k=<value>` (a 10 000-character value takes 50 ms to lex; how a value
    parses does not depend on its key)."""
    return OverridesParser.create().parse_overrides([f"{prefix}k={value}"])[0]


def apply_override(base, override: str):
    """`base` with one command-line override applied, as Hydra's compose applies it."""
    prefix = override[: len(override) - len(override.lstrip("+~"))]
    key, _, value = override[len(prefix):].partition("=")
    parsed = dataclasses.replace(_parsed(prefix, value), key_or_group=key, input_line=override)
    cfg = copy.deepcopy(base)
    ConfigLoaderImpl._apply_overrides_to_config([parsed], cfg)
    return cfg


def refusal(fn, capsys) -> str:
    """Run fn under one_line_errors, as the scripts' main runs; the message of its one `error:` line
    (exit status 2, no traceback). Any other outcome fails with what happened."""
    capsys.readouterr()
    try:
        one_line_errors(fn)()
    except SystemExit as e:
        err = capsys.readouterr().err
        lines = [x for x in err.splitlines() if x.strip()]
        assert e.code == 2 and len(lines) == 1 and lines[0].startswith("error: "), f"exit {e.code}: {err[:500]}"
        assert "Traceback" not in err and len(lines[0]) < 600, err[:600]
        return lines[0][len("error: "):]
    raise AssertionError("accepted")


def script_refusal(conf: str, name: str, argv: list[str], capsys) -> str:
    """check_overrides as the script runs it before Hydra: its one `error:` line, exit status 2."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        check_overrides(conf, name, argv)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert e.value.code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err[:500]
    assert "Traceback" not in err and len(lines[0]) < 600, err[:600]
    return lines[0][len("error: "):]


def names_field(msg: str, key: str) -> bool:
    """The message starts with the field: the key, an element of it (key[i]), for a group's name
    (motor.name) the group, or for a keyword (sensor_size) the config field it sets (env.sensor_size)."""
    head = msg.split(":", 1)[0].split(" ", 1)[0].split("[", 1)[0]
    return head == key or key == head + ".name" or head.rpartition(".")[2] == key


def _short(text: str) -> str:
    return text if len(text) < 100 else f"{text[:80]}... ({len(text)} characters)"


def run_value_cases(cases, build, capsys, conf: str, name: str, run_dir) -> list[str]:
    """Each (override, field) through the script's path; the failures, described."""
    failures = []
    for override, field in cases:
        try:
            cfg = apply_override(BASES[name], override)
        except Exception:  # Hydra refuses it while composing: check_overrides (a real compose) must say so
            try:
                script_refusal(conf, name, [override], capsys)
            except Exception as e:
                failures.append(f"{_short(override)}: {type(e).__name__}: {_short(str(e))}")
            continue
        try:
            msg = refusal(lambda: build(cfg), capsys)
            if not names_field(msg, field):
                failures.append(f"{_short(override)}: does not start with {field}: {_short(msg)}")
        except Exception as e:
            failures.append(f"{_short(override)}: {type(e).__name__}: {_short(str(e))}")
        written = sorted(os.listdir(run_dir))
        if written:
            failures.append(f"{_short(override)}: wrote {written}")
            for p in written:
                shutil.rmtree(os.path.join(run_dir, p), ignore_errors=True)
    return failures


BASES = {"config": _compose(CONF, "config"), "evaluate": _compose(EVAL_CONF, "evaluate")}
TRAIN_CASES = value_cases(BASES["config"], TRAIN_KINDS)
EVALUATE_CASES = value_cases(BASES["evaluate"], EVALUATE_KINDS)


def test_the_cases_cover_every_leaf_with_every_class():
    assert len(TRAIN_CASES) > 600 and len(EVALUATE_CASES) > 500, (len(TRAIN_CASES), len(EVALUATE_CASES))
    for cases in (TRAIN_CASES, EVALUATE_CASES):
        values = [o.partition("=")[2] for o, _ in cases]
        for cls in ("null", "true", "[]", "nan", *UNICODE, "1.5", "-1", "0"):
            assert cls in values, cls
        assert any(len(v) >= LONG for v in values)


@pytest.mark.slow
def test_every_bad_training_value_is_refused_before_any_work(capsys, tmp_path):
    from mmtorchrl.agents.trainer import Trainer

    failures = run_value_cases(TRAIN_CASES, lambda cfg: Trainer(cfg, run_dir=tmp_path), capsys, CONF, "config",
                               tmp_path)
    assert not failures, f"{len(failures)} of {len(TRAIN_CASES)}:\n" + "\n".join(failures[:30])


@pytest.mark.slow
def test_every_bad_evaluation_value_is_refused_before_any_work(capsys, tmp_path, monkeypatch):
    from mmtorchrl.eval import runner as report

    def accepted(*args, **kwargs):
        raise AssertionError("accepted: the protocol would run")

    monkeypatch.setattr(report, "run_experiment", accepted)
    failures = run_value_cases(EVALUATE_CASES, lambda cfg: report.evaluate(cfg, str(tmp_path)), capsys, EVAL_CONF,
                               "evaluate", tmp_path)
    assert not failures, f"{len(failures)} of {len(EVALUATE_CASES)}:\n" + "\n".join(failures[:30])


def test_applied_override_is_what_compose_gives():
    """apply_override (the fast path above) gives the config that composing with the override gives
    (check_overrides returns it), for a spread of the generated cases."""
    for name, conf, cases in (("config", CONF, TRAIN_CASES), ("evaluate", EVAL_CONF, EVALUATE_CASES)):
        sample = cases[:: len(cases) // 2][:2] + [c for c in cases if c[0].startswith("+")][:1]
        for override, _ in sample:
            composed = check_overrides(conf, name, [override])
            assert composed is not None, override
            applied = apply_override(BASES[name], override)
            same = [json.dumps(OmegaConf.to_container(c), sort_keys=True) for c in (applied, composed)]  # nan == nan
            assert same[0] == same[1], override


# ---- the command line itself: unknown keys and options, malformed grammar -------------------------

def _structural(cfg, groups: list[str], every_node: bool = False) -> list[str]:
    """Unknown group options, unknown keys at the top, in a node (each node: every_node), below a
    leaf and in a nested node, from the config."""
    nodes = [k for k in cfg.keys() if OmegaConf.is_dict(cfg[k]) and k != "hydra"]
    out = [f"{g}=nope" for g in groups] + [f"{groups[0]}='🚀'", f"{groups[0]}={'x' * LONG}"]
    out += ["nope=1", f"{'k' * LONG}=1", f"~{nodes[0]}.nope"]
    out += [f"{k}.nope=1" for k in (nodes if every_node else nodes[:1])]
    deep = next(k for k in leaves(cfg) if k.count(".") >= 2)
    out += [f"{deep.rpartition('.')[0]}.nope=1", f"{deep}.below=1"]
    return out


MALFORMED = ["motor.R=π", "motor.R=ü", "motor.R=🚀", "agent.mlp_hidden=[1,", "motor.R=" + "9" * LONG,
             "=1", "motor.R=[1,2", "motor.R='unclosed", "motor=rotor,,", "agent.mlp_hidden={a:}"]


TRAIN_GROUPS = ["motor", "world", "task", "agent", "replay", "collector", "experiment", "hydra/launcher"]
TRAIN_LINES = ([[o] for o in _structural(BASES["config"], TRAIN_GROUPS)] + [[o] for o in MALFORMED]
               + [["+motor.R=2"], ["imitation.demonstrator_params={}", "experiment=cross_translator"],
                  ["-m", "motor.R=1,3", "motor.nope=1"], ["world=map"], ["agent.mlp_hidden={x: 1}"]])
EVALUATE_LINES = ([[o] for o in _structural(BASES["evaluate"], ["evaluate", "hydra/launcher"])]
                  + [["seed=π"], ["policies=[a,"], ["seed=" + "9" * LONG], ["evaluate.free_space.goal={x: 1}"]])


@pytest.mark.parametrize("argv", TRAIN_LINES, ids=lambda a: _short(" ".join(a))[:60])
def test_train_command_line_errors_are_one_line(argv, capsys):
    script_refusal(CONF, "config", argv, capsys)


@pytest.mark.parametrize("argv", EVALUATE_LINES, ids=lambda a: _short(" ".join(a))[:60])
def test_evaluate_command_line_errors_are_one_line(argv, capsys):
    script_refusal(EVAL_CONF, "evaluate", argv, capsys)


@pytest.mark.slow
def test_an_unknown_key_in_every_node_is_one_line(capsys):
    """X.nope=1 for every node X of both configs (each costs three composes: the fast tests do one)."""
    for conf, name in ((CONF, "config"), (EVAL_CONF, "evaluate")):
        for argv in _structural(BASES[name], ["motor"] if name == "config" else ["evaluate"], every_node=True):
            if argv.endswith(".nope=1") and argv.count(".") == 1:
                assert script_refusal(conf, name, [argv], capsys).startswith(argv.partition("=")[0] + ":"), argv


# ---- the scripts themselves ------------------------------------------------------------------------

def run_script(script: str, args: list[str], tmp_path) -> str:
    """Run train.py / evaluate.py with `args` and hydra.run.dir=<tmp>/run: exit status 2, one stderr line
    `error: ...`, no traceback; the run dir holds nothing but Hydra's own record (.hydra/*.yaml,
    complete, and its log): no checkpoints, no TensorBoard, no results. Returns the message."""
    import yaml

    run = tmp_path / "run"
    r = subprocess.run([sys.executable, script, *args, f"hydra.run.dir={run}"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    files = [p for p in run.rglob("*") if p.is_file()] if run.exists() else []
    for p in files:
        rel = p.relative_to(run).as_posix()
        assert (rel.startswith(".hydra/") and rel.endswith(".yaml")) or rel.endswith(".log"), rel
        if rel.endswith(".yaml"):
            assert yaml.safe_load(p.read_text()) is not None, rel  # written whole
    return lines[0][len("error: "):]


@pytest.mark.slow
@pytest.mark.parametrize("script, args, field", [
    ("train.py", ["agent.tau=nan"], "agent.tau"),  # a value: refused where the Trainer is built
    ("train.py", ["env.num_envs=" + "9" * LONG], "env.num_envs="),  # over Python's 4300 digits: the grammar
    ("evaluate.py", ["evaluate=tiny", "experiment=free_space", "evaluate.free_space.goal=[1]"],
     "evaluate.free_space.goal"),  # refused before the TensorBoard writer starts
    ("evaluate.py", ["device=tpu"], "device"),
])
def test_scripts_refuse_as_the_in_process_path_does(script, args, field, tmp_path):
    msg = run_script(script, args, tmp_path)
    assert msg.startswith(field), msg


# ---- malformed map files: world=map world.name=<file>, MotorEnv(world=<file>) ---------------------

class _Touch:
    """Unpickling this creates `path`: a map loader that unpickled would leave the file behind."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        import pathlib

        return pathlib.Path.touch, (pathlib.Path(self.path),)


def _bad_map_files(tmp) -> dict:
    """{file name: (what the error says, MotorEnv keywords)} of the malformed map files, written to tmp."""
    import numpy as np
    from PIL import Image

    rng = np.random.default_rng(0)
    real = np.zeros((64, 64), np.uint8)
    real[:16] = rng.integers(1, 256, (16, 64))  # a wall of noise (every value nonzero): an incompressible PNG
    Image.fromarray(real).save(tmp / "real.png")
    assert (tmp / "real.png").stat().st_size > 1000  # its first 100 bytes are a truncated image
    (tmp / "zero.png").write_bytes(b"")
    (tmp / "zero.npy").write_bytes(b"")
    (tmp / "truncated.png").write_bytes((tmp / "real.png").read_bytes()[:100])
    (tmp / "text.png").write_text("obstacles: none\n")
    (tmp / "text.npy").write_text("0 1 0\n")
    np.save(tmp / "pickled.npy", np.array([_Touch(tmp / "unpickled")], dtype=object), allow_pickle=True)
    np.save(tmp / "cube.npy", np.zeros((5, 5, 5)))
    np.save(tmp / "row.npy", np.zeros(40))
    np.save(tmp / "scalar.npy", np.zeros(()))
    np.save(tmp / "no_rows.npy", np.zeros((0, 5)))
    np.save(tmp / "complex.npy", np.zeros((20, 20), complex))
    np.save(tmp / "letters.npy", np.array([["a", "b"], ["c", "d"]]))
    np.save(tmp / "nan.npy", np.full((20, 20), np.nan))
    np.save(tmp / "wall.npy", np.ones((30, 30), np.uint8))
    Image.fromarray(np.full((30, 30), 255, np.uint8)).save(tmp / "wall.png")
    sieve = np.ones((30, 30), np.uint8)
    sieve[::2, ::2] = 0  # free pixels everywhere, none 2a from every obstacle: no disc of radius a fits
    np.save(tmp / "sieve.npy", sieve)
    corridor = np.ones((30, 30), np.uint8)
    corridor[10:13, :] = 0  # 3 px wide: its middle is 2a from the walls' centres, less than a motor needs inside
    np.save(tmp / "corridor.npy", corridor)
    for k in (4, 5):  # a k x k free pocket: the motor fits in a spot 0.35a (k=4) or 1.77a (k=5) across
        pocket = np.ones((30, 30), np.uint8)
        pocket[12:12 + k, 12:12 + k] = 0
        np.save(tmp / f"pocket{k}.npy", pocket)
    return {
        "zero.png": ("is empty (0 bytes)", {}), "zero.npy": ("is empty (0 bytes)", {}),
        "truncated.png": ("could not be read (OSError: image file is truncated)", {}),
        "text.png": ("is not a PNG image", {}), "text.npy": ("is not a NumPy array", {}),
        "pickled.npy": ("holds Python objects (an object array), which are not unpickled", {}),
        "cube.npy": ("must be a 2-D array", {}), "row.npy": ("must be a 2-D array", {}),
        "scalar.npy": ("must be a 2-D array", {}), "no_rows.npy": ("must be a 2-D array", {}),
        "complex.npy": ("must hold real numbers or bools", {}), "letters.npy": ("must hold real numbers or bools", {}),
        "nan.npy": ("contains NaN or inf", {}),
        "wall.npy": ("no free space where a motor", {}), "wall.png": ("no free space where a motor", {}),
        "sieve.npy": ("no free space where a motor", {}), "corridor.npy": ("no free space where a motor", {}),
        "pocket4.npy": ("spans 0.35a, less than env.min_target_distance = 1a", {}),
        "pocket5.npy": ("spans 1.77a, less than env.min_target_distance = 3a", dict(min_target_distance=3.0)),
    }


def test_malformed_map_files_are_one_line_errors(tmp_path, capsys):
    """Each file through MotorEnv, the gymnasium env and train.py's path (world=map world.name=<file>, then
    the Trainer); evaluate.py takes no map files (its channel worlds are named)."""
    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.envs import MotorEnv
    from mmtorchrl.envs.gym import MotorGymEnv

    maps, run = tmp_path / "maps", tmp_path / "run"
    maps.mkdir()
    run.mkdir()
    cases = _bad_map_files(maps)
    base = check_overrides(CONF, "config", ["world=map", f"world.name={maps / 'real.png'}"])
    Trainer(base, run_dir=run)  # the real map trains: the files below differ from it in one thing each
    failures = []
    for name, (says, kw) in cases.items():
        path = str(maps / name)
        overrides = [f"world.name={path}"] + [f"env.{k}={v}" for k, v in kw.items()]
        cfg = base
        for o in overrides:
            cfg = apply_override(cfg, o)
        for via, build in (("MotorEnv", lambda: MotorEnv(world=path, num_envs=4, **kw)),
                           ("MotorGymEnv", lambda: MotorGymEnv(world=path, **kw)),
                           ("train.py", lambda: Trainer(cfg, run_dir=run))):
            try:
                msg = refusal(build, capsys)
                if not (msg.startswith("world: ") and says in msg):
                    failures.append(f"{name} via {via}: {_short(msg)}")
            except Exception as e:
                failures.append(f"{name} via {via}: {type(e).__name__}: {_short(str(e))}")
    assert not failures, "\n".join(failures)
    assert not (maps / "unpickled").exists()  # the object array was refused, never unpickled
    assert not any(run.iterdir())
    with initialize_config_dir(config_dir=EVAL_CONF, version_base=None):
        ev = compose(config_name="evaluate", overrides=[f"evaluate.channels.worlds=[{maps / 'real.png'}]"])
    from mmtorchrl.eval.runner import prepare

    assert refusal(lambda: prepare(ev), capsys).startswith("evaluate.channels.worlds[0]: unknown")


def test_a_small_free_region_never_starts_an_episode_at_its_target(tmp_path):
    """pocket5's region (1.77a across) holds a start and a target 1a apart, but most random candidates miss
    it: the fallback still keeps every episode's start at least min_target_distance from its target; the
    evaluation set is held to train.eval.min_distance the same way."""
    import numpy as np

    from mmtorchrl.agents.trainer import Trainer
    from mmtorchrl.envs import MotorEnv

    _bad_map_files(tmp_path)
    env = MotorEnv(world=str(tmp_path / "pocket5.npy"), num_envs=512, seed=3)
    assert 1.7 < env.prepared_map.span()[0] < 1.8
    for _ in range(3):
        td = env.reset()
        dist = (td["pose"][:, :2] - td["desired_goal"]).norm(dim=-1).numpy()
        assert dist.min() >= 1.0 and np.isfinite(dist).all()
        assert not td["terminated"].any()
    cfg = check_overrides(CONF, "config", ["world=map", f"world.name={tmp_path / 'pocket5.npy'}", "env.num_envs=4",
                                           "train.eval.min_distance=3", "train.eval.num_episodes=8"])
    with pytest.raises(ConfigError, match=r"^world: .* spans 1\.77a, less than train\.eval\.min_distance = 3a"):
        Trainer(cfg, run_dir=tmp_path / "run")


@pytest.mark.slow
def test_train_script_refuses_a_malformed_map_file(tmp_path):
    (tmp_path / "maze.png").write_bytes(b"")
    msg = run_script("train.py", ["world=map", f"world.name={tmp_path / 'maze.png'}"], tmp_path)
    assert msg.startswith("world: map file") and "is empty (0 bytes)" in msg, msg
