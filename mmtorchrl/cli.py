"""Command-line helpers shared by train.py and evaluate.py."""
from __future__ import annotations

import functools
import os
import sys

from .physics.motors import ConfigError, shown


def one_line_errors(fn):
    """Turn a ConfigError (bad user input) into one line on stderr and exit status 2, instead of a
    traceback. Apply it under @hydra.main so Hydra's own config errors keep their messages."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            raise SystemExit(2) from None

    return wrapper


def check_overrides(config_dir: str, config_name: str, argv: list[str] | None = None):
    """Exit with one line on stderr (status 2) for a command line that Hydra would refuse with a
    message of several lines (its options, search path, grammar link): an option that a config
    group does not have (`motor=hovercraft`, `-m world=square_channel,foo`), a key the config does
    not have (`train.log.progress=false`), a malformed override (`agent.mlp_hidden=[1,`); and one
    that Hydra accepts but that does nothing: `key={}` on a node with keys, which Hydra merges into
    it rather than clearing it (`'collector.demo_baseline_params={}'` kept a recipe's rule). Call it
    before the @hydra.main function. Group options come from Hydra's config repository over
    `config_dir` (plugins' groups such as hydra/launcher included); keys from composing
    `config_name` with the overrides (the first value of each sweep). Anything else is left to Hydra.
    Returns that composed config (what the script's main gets, less Hydra's node), or None where it
    left the command line to Hydra."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, HydraException, OverrideParseException
    from omegaconf import OmegaConf

    def fail(msg):
        print(f"error: {msg}", file=sys.stderr)
        raise SystemExit(2)

    args = [a for a in (sys.argv[1:] if argv is None else argv)
            if ("=" in a or a.startswith("~")) and not a.startswith("-")]  # ~key: a delete needs no value
    parser, overrides = OverridesParser.create(), []
    for a in args:
        try:
            overrides += parser.parse_overrides([a])
        except (OverrideParseException, ValueError) as exc:  # ValueError: a number of over 4300 digits
            why = _cut(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
            fail(f"{_cut(a)}: malformed override ({why}); "
                 f"grammar: https://hydra.cc/docs/advanced/override_grammar/basic/")
        except HydraException:
            return None
    if not overrides:
        return None
    with initialize_config_dir(config_dir=os.path.abspath(config_dir), version_base=None):
        loader = GlobalHydra.instance().config_loader()
        single, groups = [], []  # one value per override (the first of a sweep), and the group picks
        for ovr in overrides:
            key = ovr.key_or_group
            try:
                is_group = loader.repository.group_exists(key)
            except OSError as exc:  # a name too long for a file: Hydra cannot compose with it either
                fail(f"{_cut(key)}: no such config key or group ({exc.strerror})")
            if ovr.is_sweep_override():
                if ovr.value_type.name not in ("CHOICE_SWEEP", "SIMPLE_CHOICE_SWEEP", "RANGE_SWEEP"):
                    continue  # glob and interval (optuna) sweeps: no list of values to pick from
                picked = list(ovr.sweep_string_iterator())
            else:
                picked = [ovr.get_value_element_as_str()] if not ovr.is_delete() else []
            prefix = ovr.input_line[: len(ovr.input_line) - len(ovr.input_line.lstrip("+~"))]
            package = f"@{ovr.package}" if ovr.package is not None else ""
            line = f"{prefix}{key}{package}={picked[0]}" if picked else ovr.input_line
            if is_group:
                options = loader.get_group_options(key)
                unknown = [p for p in picked if p not in options and p != "null"]
                if unknown:  # options named _x are pieces shared by others (conf/experiment/_base.yaml)
                    allowed = ", ".join(sorted(o for o in options if not o.startswith("_")))
                    from .envs.worlds import is_map_path

                    hint = f" (a map file: world=map world.name={unknown[0]})" if key == "world" and is_map_path(
                        unknown[0]) else ""
                    fail(f"{key}: unknown option {shown(unknown[0])}; allowed: {allowed}{hint}")
                groups.append(line)
            single.append(line)
        try:
            cfg = compose(config_name=config_name, overrides=single)
        except ConfigCompositionException as exc:
            missing = getattr(exc.__cause__, "full_key", None)
            if not missing:
                fail(_cut(" ".join(x.strip() for x in str(exc).splitlines() if x.strip()), 300))  # Hydra's lines are sentences
            parent = missing.rpartition(".")[0]
            try:
                node = OmegaConf.select(compose(config_name=config_name, overrides=groups), parent) if parent else None
            except HydraException:
                node = None
            keys = f"; keys of {parent or 'the config'}: {', '.join(map(str, node.keys()))}" if hasattr(node, "keys") else ""
            leaf = missing.rpartition(".")[2]
            try:  # the same key elsewhere (device=cuda for env.device=cuda) is likelier than a new one
                full = OmegaConf.to_container(compose(config_name=config_name, overrides=groups), resolve=False)
            except HydraException:
                full = {}
            near = [p for p in _key_paths(full) if p.rpartition(".")[2] == leaf and p != missing]
            hint = f" (did you mean {' or '.join(near[:3])}?)" if near else f" (a new key: +{missing}=...)"
            fail(_cut(f"{missing}: no such config key{keys}{hint}", 300))
        except HydraException:
            return None
        if OmegaConf.select(cfg, "world") is not None and OmegaConf.is_missing(cfg.world, "name"):
            fail("world.name: world=map needs the map file: world=map world.name=path/to/map.png (or .npy)")
        for ovr in overrides:  # `key={}` merges into the node instead of clearing it: a silent no-op
            if ovr.is_sweep_override() or ovr.is_delete() or not isinstance(ovr.value(), dict) or ovr.value():
                continue
            node = OmegaConf.select(cfg, ovr.key_or_group)
            if OmegaConf.is_dict(node) and len(node):
                names = ", ".join(map(str, node.keys()))
                fail(f"{ovr.key_or_group}={{}}: Hydra merges it into {ovr.key_or_group} instead of clearing it, so its "
                     f"keys stay ({names}); remove one with ~{ovr.key_or_group}.<key>, or set it: "
                     f"{ovr.key_or_group}.<key>=...")
    return cfg


def _cut(text: str, limit: int = 80) -> str:
    """Command-line text for a one-line message: a long one cut (a 10 000-character override stays short)."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _key_paths(node, prefix: str = "") -> list[str]:
    """Dotted paths of every key in a nested dict (hydra's own node left out)."""
    out = []
    for k, v in (node.items() if isinstance(node, dict) else []):
        if k == "hydra" and not prefix:
            continue
        path = f"{prefix}{k}"
        out.append(path)
        out += _key_paths(v, path + ".")
    return out


def reused_run_dir(where, key: str = "hydra.run.dir") -> str:
    """The one-line refusal of a fresh run into a dir that holds checkpoints (this module's check
    before Hydra starts, and the Trainer's for runs built without train.py)."""
    return (f"{key}: {str(where)!r} already holds a run's checkpoints; resume={where} continues that run, "
            f"or choose another {key}")


def check_run_dir(argv: list[str] | None = None) -> None:
    """Exit with one line (status 2) before Hydra starts when a fresh run (no `resume=`) names a
    `hydra.run.dir` that already holds `checkpoints/last.pt`, or a multirun names a `hydra.sweep.dir`
    with such runs in it. The trainer refuses those too, but only after Hydra has rewritten the old
    run's `.hydra/` (its config and the overrides that resume hints are built from)."""
    from pathlib import Path

    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    args = sys.argv[1:] if argv is None else argv
    try:  # Hydra's own reading of the overrides: +/++ prefixes, quotes, null
        overrides = OverridesParser.create().parse_overrides([a for a in args if "=" in a and not a.startswith("-")])
    except HydraException:
        return  # check_overrides has said what is wrong with it
    given = {o.key_or_group: o.value() for o in overrides if not o.is_delete() and not o.is_sweep_override()}
    if given.get("resume") not in (None, ""):
        return
    multirun = any(a in ("-m", "--multirun") for a in args) or str(given.get("hydra.mode", "")).upper() == "MULTIRUN"
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    where = given.get(key)
    if not isinstance(where, str) or not where or "${" in where:
        return
    where = Path(where)
    if not multirun and (where / "checkpoints" / "last.pt").exists():
        print(f"error: {reused_run_dir(where)}", file=sys.stderr)
        raise SystemExit(2)
    if multirun and where.is_dir():
        runs = sorted(p.parent.parent.name for p in where.glob("*/checkpoints/last.pt"))
        if runs:
            print(f"error: hydra.sweep.dir: {str(where)!r} already holds runs with checkpoints ({', '.join(runs[:3])}"
                  f"{', ...' if len(runs) > 3 else ''}); choose another hydra.sweep.dir, or resume a run with "
                  f"resume=<its dir>", file=sys.stderr)
            raise SystemExit(2)


def checked(rule: str):
    """An argparse `type=` for a number within `rule` (a config_rules KINDS key: "int>=1", ">0", ...):
    argparse then answers a bad value with its usage and one `error:` line naming the flag."""
    import argparse

    from .config_rules import KINDS, check_value

    def parse(text):
        try:
            value = float(text)
            value = int(value) if KINDS[rule][0] and value.is_integer() else value
            check_value("value", value, rule)
        except (ValueError, ConfigError):
            raise argparse.ArgumentTypeError(f"must be {KINDS[rule][2]}, got {text!r}") from None
        return value

    parse.__name__ = rule
    return parse


def one_line_main(main, argv=None):
    """Run a command's `main(argv)` under `one_line_errors`: bad input (a ConfigError, or a Hydra error
    from overrides passed through) becomes one `error:` line on stderr and exit status 2."""
    from hydra.errors import HydraException

    try:
        wrapped = one_line_errors(main)
        return wrapped(argv) if argv is not None else wrapped()
    except HydraException as exc:
        print(f"error: {str(exc).splitlines()[0]}", file=sys.stderr)
        raise SystemExit(2) from None
