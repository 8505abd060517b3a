"""Package attributes loaded on first use (PEP 562), so that importing a package stays cheap:
`import mmtorchrl` does not import torch until a name that needs it is used."""
from __future__ import annotations

import importlib


def lazy_exports(package: str, exports: dict[str, str]):
    """(`__getattr__`, `__dir__`) for a package whose public names live in submodules:
    `exports` maps each name to the module that defines it."""

    def __getattr__(name):
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(exports)

    return __getattr__, __dir__
