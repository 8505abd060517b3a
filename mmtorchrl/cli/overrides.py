"""Checks of train.py / evaluate.py command lines before Hydra starts, and the command line of a resume."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from mmtorchrl.envs.world_names import is_map_path
from mmtorchrl.errors import shown


def check_overrides(config_dir: str, config_name: str, argv: list[str] | None = None):
    """Exit with one line on stderr (status 2) for a command line that Hydra would refuse with a
    message of several lines (its options, search path, grammar link): an option that a config
    group does not have (`motor=hovercraft`, `-m world=square_channel,foo`), a key the config does
    not have (`train.log.progress=false`), a malformed override (`agent.mlp_hidden=[1,`); and one
    that Hydra accepts but that does nothing: `key={}` on a node with keys, which Hydra merges into
    it rather than clearing it (`'imitation.demonstrator_params={}'` kept a recipe's rule). Call it
    before the @hydra.main function. Group options come from Hydra's config repository over
    `config_dir` (plugins' groups such as hydra/launcher included); keys from composing
    `config_name` with the overrides (the first value of each sweep). Anything else is left to Hydra.
    Returns that composed config (what the script's main gets, less Hydra's node), or None where it
    left the command line to Hydra."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import (
        ConfigCompositionException,
        HydraException,
        OverrideParseException,
    )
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
        from mmtorchrl.agents.checkpoint import reused_run_dir

        print(f"error: {reused_run_dir(where)}", file=sys.stderr)
        raise SystemExit(2)
    if multirun and where.is_dir():
        runs = sorted(p.parent.parent.name for p in where.glob("*/checkpoints/last.pt"))
        if runs:
            print(f"error: hydra.sweep.dir: {str(where)!r} already holds runs with checkpoints ({', '.join(runs[:3])}"
                  f"{', ...' if len(runs) > 3 else ''}); choose another hydra.sweep.dir, or resume a run with "
                  f"resume=<its dir>", file=sys.stderr)
            raise SystemExit(2)


def _launch_keys(parsed) -> tuple:
    return parsed.key_or_group, parsed.package


def _saved_overrides(path) -> tuple[list[str], "Path | None"]:
    """The overrides a run was launched with, from its checkpoint (or, for a checkpoint that does not
    hold them, its run dir's .hydra/overrides.yaml), and the run dir the checkpoint belongs to."""
    from pathlib import Path

    from omegaconf import OmegaConf

    from mmtorchrl.agents.checkpoint import load_checkpoint

    ck = load_checkpoint(path, mmap=True)
    source = Path(ck["path"]).resolve()
    run_dir = source.parent.parent if source.parent.name == "checkpoints" else None
    saved = ck.get("overrides")
    if saved is None and run_dir is not None:
        try:
            saved = [str(o) for o in OmegaConf.load(run_dir / ".hydra" / "overrides.yaml")]
        except (OSError, ValueError):
            saved = []
    keep = [str(o) for o in saved or [] if not str(o).lstrip("+~").startswith(("resume=", "hydra.", "hydra/"))]
    return keep, run_dir


def resume_argv(argv: list[str]) -> list[str]:
    """The command line of `train.py resume=<run dir or checkpoint> [overrides]` as the run was
    launched: the overrides saved with the run first, then this command's, which replace a saved one
    of the same key (`collector.total_frames=...` extends a run); the run continues in its own dir
    (hydra.run.dir, without a second .hydra/ record). A command line without resume= is returned as
    it is. A missing, corrupt or unsafe checkpoint is a one-line ConfigError."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    try:
        given = [(a, parser.parse_overrides([a])[0]) for a in argv if "=" in a and not a.startswith("-")]
    except HydraException:
        return argv  # check_overrides has said what is wrong with it
    resume = [o.value() for _, o in given if o.key_or_group == "resume" and not o.is_delete()]
    if not resume or resume[-1] in (None, "") or any(a in ("-m", "--multirun") for a in argv):
        return argv
    saved, run_dir = _saved_overrides(resume[-1])
    mine = {_launch_keys(o): a for a, o in given}
    merged = []
    for a in saved:
        try:
            o = parser.parse_overrides([a])[0]
        except HydraException:
            continue
        if _launch_keys(o) not in mine:
            merged.append(a)
        elif a.startswith("+") and not mine[_launch_keys(o)].startswith("+"):  # a key the run added to the config
            mine[_launch_keys(o)] = "++" + mine[_launch_keys(o)].lstrip("+")
    flags = [a for a in argv if not ("=" in a and not a.startswith("-"))]
    merged += [mine[_launch_keys(o)] for _, o in given]
    if run_dir is not None and ("hydra.run.dir", None) not in mine:
        merged += [f"hydra.run.dir={run_dir}", "hydra.output_subdir=null"]
    return flags + merged


def check_init_policy(composed) -> None:
    """agent.init_policy names a policy file, a run or a shipped policy (names.check_policy_spec), not a
    classical controller; what the file holds is checked when the trainer loads it."""
    from omegaconf import OmegaConf

    from mmtorchrl.names import check_policy_spec

    spec = OmegaConf.select(composed, "agent.init_policy")
    if spec is not None:
        check_policy_spec(spec, "agent.init_policy", baselines=False)


def check_evaluate_names(composed) -> None:
    """evaluate.py's protocol names and policy specs (names.experiment_names, names.check_policy_spec),
    checked before torch is imported; what a policy file holds is checked when it loads."""
    from omegaconf import OmegaConf

    from mmtorchrl.names import check_policy_spec, experiment_names

    experiment = composed.get("experiment")
    experiment_names(OmegaConf.to_container(experiment) if OmegaConf.is_config(experiment) else experiment)
    policies = composed.get("policies")
    if OmegaConf.is_list(policies):
        for i, spec in enumerate(policies):
            check_policy_spec(spec, f"policies[{i}]")
    generalisation = OmegaConf.select(composed, "evaluate.generalisation")
    if generalisation is not None:
        from mmtorchrl.eval.splits import check_settings

        check_settings(generalisation)
