"""pyproject.toml says what an install needs: every range it declares admits the version pinned in
constraints.txt, every declared package is pinned, every third-party package the library imports is
declared, and requires-python is exactly the Pythons that all the pinned packages support."""
import ast
import platform
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _pins() -> dict:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep, f"constraints.txt: {line!r} is not a name==version pin"
            pins[canonicalize_name(name)] = Version(version.strip())
    return pins


PINS = _pins()


def _declared():
    """(where, Requirement) for the dependencies and every optional extra."""
    yield from (("dependencies", Requirement(r)) for r in PROJECT["dependencies"])
    for extra, reqs in PROJECT.get("optional-dependencies", {}).items():
        yield from ((f"optional-dependencies.{extra}", Requirement(r)) for r in reqs)


def test_every_declared_package_is_pinned_within_its_range():
    errors = []
    for where, req in _declared():
        name = canonicalize_name(req.name)
        if name not in PINS:
            errors.append(f"{req.name} ({where}): not pinned in constraints.txt")
        elif not req.specifier.contains(PINS[name], prereleases=True):
            errors.append(f"{req.name} ({where}): constraints.txt pins {PINS[name]}, outside pyproject's "
                          f"'{req.specifier}'")
    assert not errors, "\n".join(errors)


def test_every_imported_third_party_package_is_declared():
    """Each top-level module that mmtorchrl/, train.py and evaluate.py import, outside the standard
    library and the package itself, belongs to a distribution named in `dependencies`."""
    declared = {canonicalize_name(Requirement(r).name) for r in PROJECT["dependencies"]}
    owners = metadata.packages_distributions()
    missing = {}
    for f in [*sorted((ROOT / "mmtorchrl").rglob("*.py")), ROOT / "train.py", ROOT / "evaluate.py"]:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            for top in {m.split(".")[0] for m in mods} - set(sys.stdlib_module_names) - {"mmtorchrl"}:
                dists = {canonicalize_name(d) for d in owners.get(top, [top])}
                if not dists & declared:
                    missing.setdefault(top, f"{f.relative_to(ROOT)}:{node.lineno} (from {', '.join(sorted(dists))})")
    assert not missing, "imported but not in pyproject.toml dependencies: " + "; ".join(
        f"{m}: {where}" for m, where in sorted(missing.items()))


def _pinned_requires_python():
    """{name: (pinned version, Requires-Python)} of the pinned packages installed here, and the
    names of those not installed (e.g. torch's Linux-only GPU packages elsewhere)."""
    found, absent = {}, []
    for name, pin in PINS.items():
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            absent.append(name)
            continue
        assert Version(dist.version) == pin, (f"{name}: constraints.txt pins {pin} but {dist.version} is installed "
                                              "(install with `pip install -c constraints.txt ...`)")
        found[name] = (pin, SpecifierSet(dist.metadata.get("Requires-Python") or ""))
    return found, absent


# packages named only by optional extras (wandb, mlflow): not installed by `pip install -e .`
EXTRAS_ONLY = ({canonicalize_name(Requirement(r).name) for reqs in PROJECT.get("optional-dependencies", {}).values()
                for r in reqs} - {canonicalize_name(Requirement(r).name) for r in PROJECT["dependencies"]})
PYTHONS = [Version(f"3.{minor}.{micro}") for minor in range(0, 21) for micro in range(0, 25)]


def test_requires_python_admits_this_python_and_none_that_a_pinned_package_refuses():
    ours = SpecifierSet(PROJECT["requires-python"])
    assert ours.contains(platform.python_version()), (f"requires-python '{ours}' refuses the Python running "
                                                      f"the tests, {platform.python_version()}")
    found, _ = _pinned_requires_python()
    assert "numpy" in found and "torch" in found, "the pinned numpy and torch are not installed"
    too_wide = [f"Python {v}: requires-python '{ours}' admits it, {name} {pin} needs '{spec}'"
                for v in PYTHONS if ours.contains(v) for name, (pin, spec) in found.items() if not spec.contains(v)]
    assert not too_wide, "\n".join(too_wide[:10])


def test_requires_python_refuses_no_python_that_every_pinned_package_supports():
    ours = SpecifierSet(PROJECT["requires-python"])
    found, absent = _pinned_requires_python()
    absent = [n for n in absent if n not in EXTRAS_ONLY]  # an optional extra's package: installed with it
    if absent:  # their Requires-Python is unknown here, and may be what makes ours tighter
        pytest.skip(f"pinned but not installed here: {', '.join(sorted(absent))}")
    too_narrow = [f"Python {v}: every pinned package supports it, requires-python '{ours}' refuses it"
                  for v in PYTHONS if not ours.contains(v) and all(s.contains(v) for _, s in found.values())]
    assert not too_narrow, "\n".join(too_narrow[:10])
