"""Command-line helpers shared by train.py and evaluate.py."""
from __future__ import annotations

import functools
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
