"""Command-line helpers shared by train.py and evaluate.py."""
from __future__ import annotations

import functools
import sys

from mmtorchrl.errors import ConfigError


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


def checked(rule: str):
    """An argparse `type=` for a number within `rule` (a config_rules KINDS key: "int>=1", ">0", ...):
    argparse then answers a bad value with its usage and one `error:` line naming the flag."""
    import argparse

    from mmtorchrl.config_rules import KINDS, check_value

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


