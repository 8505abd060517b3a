"""Every command the README and docs/ show parses: train.py / evaluate.py overrides through the
same check train.py and evaluate.py run first (mmtorchrl.cli.overrides.check_overrides: group options, keys,
grammar), the argparse tools (python -m mmtorchrl..., benchmarks/*.py) through their own parsers.
Nothing is run. Commands with placeholders (<run dir>, ..., [--optional]) are skipped."""
from __future__ import annotations

import argparse
import glob
import importlib
import importlib.util
import os
import re
import shlex
import sys

import pytest

from mmtorchrl.cli.overrides import check_overrides

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
DOCS = [os.path.join(ROOT, "README.md"), os.path.join(ROOT, "outputs", "README.md"),
        *sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))]
# a python command and its arguments up to the end of the code span, line or shell operator
COMMAND = re.compile(r"(?:\.venv/bin/)?python3? ((?:train|evaluate)\.py|-m mmtorchrl[\w.]*|benchmarks/\w+\.py)"
                     r"((?:[^`\n|;&>#])*)")
PLACEHOLDER = re.compile(r"<|\.\.\.|…|\$|\[--")
HYDRA = {"train.py": ("conf", "config"), "evaluate.py": (os.path.join("conf", "eval"), "evaluate")}


def code_pieces(text: str):
    """The lines of fenced blocks (continued lines joined) and the inline code spans (a span may
    wrap onto the next line of the paragraph)."""
    parts = re.split(r"^```.*$", text, flags=re.M)
    for i, part in enumerate(parts):
        if i % 2:  # inside a fence
            yield from part.replace("\\\n", " ").splitlines()
        else:
            yield from (span.replace("\n", " ") for span in re.findall(r"`([^`]+)`", part))


def documented_commands():
    """(doc, program, args) for every command in the docs, once each."""
    seen = {}
    for path in DOCS:
        with open(path) as f:
            text = f.read()
        for piece in code_pieces(text):
            for m in COMMAND.finditer(piece):
                prog, rest = m.group(1), m.group(2).strip()
                if PLACEHOLDER.search(rest):
                    continue
                seen.setdefault((prog, rest), os.path.relpath(path, ROOT))
    return [(doc, prog, rest) for (prog, rest), doc in seen.items()]


COMMANDS = documented_commands()


def test_the_docs_show_commands_of_every_kind():
    progs = {p for _, p, _ in COMMANDS}
    assert {"train.py", "evaluate.py", "-m mmtorchrl.cli.ship", "-m mmtorchrl.cli.dp", "-m mmtorchrl.cli.runlog",
            "benchmarks/sim_throughput.py", "benchmarks/vs_sb3.py"} <= progs, progs
    assert len(COMMANDS) > 60  # the regex finds the commands: RESULTS.md alone shows more than 30


class _Parsed(Exception):
    pass


def _load_main(prog: str):
    if prog.startswith("-m "):
        return importlib.import_module(prog[3:]).main
    spec = importlib.util.spec_from_file_location(os.path.basename(prog)[:-3], os.path.join(ROOT, prog))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


@pytest.mark.parametrize("doc, prog, rest", COMMANDS, ids=[f"{d}:{p} {r}"[:90] for d, p, r in COMMANDS])
def test_documented_command_parses(doc, prog, rest, monkeypatch, capsys):
    args = shlex.split(rest)
    if prog in HYDRA:
        conf, name = HYDRA[prog]
        try:
            check_overrides(os.path.join(ROOT, conf), name, args)
        except SystemExit as e:
            pytest.fail(f"{doc}: `python {prog} {rest}` is refused: {capsys.readouterr().err.strip()} (exit {e.code})")
        return
    original = argparse.ArgumentParser.parse_args

    def parse_only(self, a=None, namespace=None):
        raise _Parsed(original(self, a, namespace))

    main = _load_main(prog)
    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_only)
    monkeypatch.setattr(sys, "argv", [prog.split()[-1], *args])
    try:
        main()
    except _Parsed:
        return
    except SystemExit as e:
        err = capsys.readouterr().err.strip()
        if not args and "the following arguments are required" in err:
            pytest.skip("the tool named in prose, without the arguments it needs: not a command line")
        pytest.fail(f"{doc}: `python {prog} {rest}` is refused: {err} (exit {e.code})")
    pytest.fail(f"{prog}: main() returned without parsing its arguments")


def _policy_entries():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    out = []
    for doc, prog, rest in COMMANDS:
        if prog != "evaluate.py":
            continue
        for o in OverridesParser.create().parse_overrides([a for a in shlex.split(rest) if "=" in a]):
            if o.key_or_group == "policies" and isinstance(o.value(), list):
                out += [(doc, str(p)) for p in o.value()]
    return out


def test_documented_policies_exist():
    """Every policies=[...] entry of a documented evaluate.py command is a baseline spec that parses or
    a shipped policy name (mmtorchrl.list_pretrained()); checkpoint paths are not checked."""
    from mmtorchrl import list_pretrained
    from mmtorchrl.names import parse_baseline

    entries = _policy_entries()
    assert len(entries) > 20
    shipped = set(list_pretrained())
    for doc, name in entries:
        if name.startswith("baseline"):
            parse_baseline(name)
        elif "/" not in name and not name.endswith(".pt"):
            assert name in shipped, f"{doc}: policy {name!r} is neither shipped ({', '.join(sorted(shipped))}) nor a path"
