"""Command-line helpers shared by train.py and evaluate.py."""
from __future__ import annotations

import functools
import os
import sys

from .physics.motors import ConfigError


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


def check_group_choices(config_dir: str, argv: list[str] | None = None) -> None:
    """Exit with one line on stderr (status 2) when a command-line override picks an option that a
    config group does not have (`motor=hovercraft`, `-m world=square_channel,foo`): Hydra's own
    message for it is several lines (the options and its search path). Call it before the
    @hydra.main function; the options come from Hydra's config repository over `config_dir` (its
    plugins' groups such as hydra/launcher included). Anything else, a malformed override too, is
    left to Hydra."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    args = [a for a in (sys.argv[1:] if argv is None else argv) if "=" in a and not a.startswith("-")]
    try:
        overrides = OverridesParser.create().parse_overrides(args)
    except HydraException:
        return
    if not overrides:
        return
    with initialize_config_dir(config_dir=os.path.abspath(config_dir), version_base=None):
        loader = GlobalHydra.instance().config_loader()
        for ovr in overrides:
            group = ovr.key_or_group
            if ovr.is_delete() or not loader.repository.group_exists(group):
                continue
            if ovr.is_sweep_override():
                if not ovr.is_choice_sweep() or ovr.value_type.name == "GLOB_CHOICE_SWEEP":
                    continue
                picked = list(ovr.sweep_string_iterator())
            else:
                picked = [ovr.get_value_element_as_str()]
            options = loader.get_group_options(group)
            unknown = [p for p in picked if p not in options and p != "null"]
            if unknown:  # options named _x are pieces shared by others (conf/experiment/_base.yaml)
                allowed = ", ".join(sorted(o for o in options if not o.startswith("_")))
                print(f"error: {group}: unknown option {unknown[0]!r}; allowed: {allowed}", file=sys.stderr)
                raise SystemExit(2)
