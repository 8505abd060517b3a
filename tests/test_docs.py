"""The repository speaks of the project as it is, and its links work.

Per file (so a failure names it): no development history (sessions, issue numbers, dates, "was ...
before", "previously"), no citation of a document the repository does not hold (SPEC, ../shared/,
absolute paths), every relative link and `docs/*.md` reference points at a file of the repository and,
with `#anchor`, at one of its headings (GitHub's slugs), and every image shown exists.
The last tests plant each defect and check that its checker reports it.
"""
from __future__ import annotations

import glob
import os
import re

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
THIS = os.path.abspath(__file__)


def _rel(paths):
    return sorted({os.path.relpath(p, ROOT) for p in paths if os.path.isfile(p) and os.path.abspath(p) != THIS})


DOC_FILES = _rel([os.path.join(ROOT, "README.md"), os.path.join(ROOT, "CHANGELOG.md"),
                  os.path.join(ROOT, "outputs", "README.md"),
                  *glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True)])
CODE_FILES = _rel([*glob.glob(os.path.join(ROOT, "mmtorchrl", "**", "*.py"), recursive=True),
                   *glob.glob(os.path.join(ROOT, "conf", "**", "*.yaml"), recursive=True),
                   *glob.glob(os.path.join(ROOT, "tests", "**", "*.py"), recursive=True),
                   *glob.glob(os.path.join(ROOT, "benchmarks", "**", "*.py"), recursive=True),
                   *(os.path.join(ROOT, f) for f in ("train.py", "evaluate.py", "pyproject.toml",
                                                      "constraints.txt", os.path.join(".ci", "run")))])

MONTH = r"(?:Jan|Feb|Mar|Apr|May|Jun|Jul|Aug|Sep|Oct|Nov|Dec)[a-z]*\.?"
# Words that tell how the project got where it is. Everywhere, CHANGELOG.md included:
HISTORY = [
    (re.compile(r"\bsessions?\b", re.I), "a development session"),
    (re.compile(r"\bissues? ?#?\d+", re.I), "an issue number"),
]
# Everywhere but CHANGELOG.md, whose entries say what changed for users, version by version:
CHANGE = [
    (re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b"), "a date"),
    (re.compile(rf"\buntil (?:\d{{1,2}} {MONTH}|{MONTH} \d|20\d\d|now\b|commit\b|version\b|v?\d+\.\d+)", re.I),
     "'until <date>'"),
    (re.compile(r"\b(?:previously|formerly)\b", re.I), "'previously'"),
    (re.compile(r"(?<!\w)\(was\b", re.I), "'(was ...)'"),
    (re.compile(r"\bwas\b(?:[^.;:\n]|\.(?=\d)){0,60}?\bbefore\b", re.I), "'was ... before'"),
    (re.compile(r"\b(?:before|since|after) (?:commit|the (?:change|fix|rewrite|re-ship))\b", re.I),
     "'before/since <change>'"),
    (re.compile(r"\b(?:is|are|was|were) now\b", re.I), "'is now' (history)"),
]
# Documents a clone of the repository does not have.
OUTSIDE = [
    (re.compile(r"\bSPEC\b"), "cites SPEC (say what the reader needs, or link docs/PHYSICS.md)"),
    (re.compile(r"\.\./shared\b|\bTORCHRL_NOTES\b"), "points at ../shared/"),
    (re.compile(r"file://|(?<![\w.~-])/(?:work|home|Users|mnt)/\w"), "an absolute path on some machine"),
]

FENCE = re.compile(r"^```.*?^```[^\n]*$", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"(!?)\[(?:[^\]\n]|\][^(\n])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_SRC = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]+)\"", re.I)
# a repository document named in prose, a comment or a docstring: docs/X.md[#anchor], README.md, ...
DOC_REF = re.compile(r"(?<![\w/.-])(docs/[\w./-]*?\w\.md|outputs/README\.md|README\.md|CHANGELOG\.md)(#[\w-]*)?")
HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*#*[ \t]*$", re.M)


def _line(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def _blank(m: re.Match) -> str:
    """The match replaced by spaces, its newlines kept (positions and line numbers stay)."""
    return re.sub(r"[^\n]", " ", m.group(0))


def without_code(text: str) -> str:
    """Markdown text with fenced blocks and code spans blanked: what is left is prose and links."""
    return CODE_SPAN.sub(_blank, FENCE.sub(_blank, text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: its text lower-cased, punctuation other than - and _ dropped,
    spaces to -; code spans and links keep their text."""
    h = heading.replace("`", "")
    h = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", h)
    h = re.sub(r"<[^>]+>", "", h).strip().lower()
    return re.sub(r"[^\w\- ]", "", h).replace(" ", "-")


def anchors(path: str) -> set[str]:
    """The anchors of a Markdown file's headings; a repeated heading gets -1, -2, ... as on GitHub."""
    with open(path, encoding="utf-8") as f:
        text = FENCE.sub(_blank, f.read())
    seen: dict[str, int] = {}
    out = set()
    for m in HEADING.finditer(text):
        s = slug(m.group(2))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    out |= set(re.findall(r"<a\s+(?:name|id)=\"([^\"]+)\"", text))
    return out


def history_problems(text: str, changelog: bool = False) -> list[str]:
    rules = HISTORY if changelog else HISTORY + CHANGE
    return [f"line {_line(text, m.start())}: {why}: {m.group(0)!r}"
            for rx, why in rules for m in rx.finditer(text)]


def outside_problems(text: str) -> list[str]:
    return [f"line {_line(text, m.start())}: {why}: {m.group(0)!r}" for rx, why in OUTSIDE for m in rx.finditer(text)]


def _target_problem(root: str, base: str, target: str, what: str) -> str | None:
    """Why a relative `path[#anchor]` seen from folder `base` is broken, or None."""
    path, _, anchor = target.partition("#")
    if path.startswith("/"):
        return f"{what} {target!r} is an absolute path"
    full = os.path.normpath(os.path.join(base, path))
    if os.path.relpath(full, root).startswith(".."):
        return f"{what} {target!r} leaves the repository"
    if not os.path.exists(full):
        return f"{what} {target!r}: no such file"
    if anchor and full.endswith(".md") and anchor not in anchors(full):
        return f"{what} {target!r}: {os.path.relpath(full, root)} has no heading with that anchor"
    return None


def link_problems(root: str, rel: str, text: str) -> list[str]:
    """Broken links: Markdown links (relative to the file, as GitHub resolves them) in the prose of a
    Markdown file, and `docs/....md[#anchor]` references (relative to the repository root) anywhere."""
    here = os.path.dirname(os.path.join(root, rel))
    out = []
    refs = text
    if rel.endswith(".md"):
        own = os.path.join(root, rel)
        refs = LINK.sub(_blank, text)  # a link's target is checked once, as a link
        for m in LINK.finditer(without_code(text)):
            target = m.group(2)
            if m.group(1) or re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):
                continue  # images have their own check; URLs are not checked
            if target.startswith("#"):
                target = os.path.basename(own) + target
            why = _target_problem(root, here, target, "link")
            if why:
                out.append(f"line {_line(text, m.start())}: {why}")
    for m in DOC_REF.finditer(refs):
        why = _target_problem(root, root, m.group(1) + (m.group(2) or ""), "reference")
        if why:
            out.append(f"line {_line(text, m.start())}: {why}")
    return out


def image_problems(root: str, rel: str, text: str) -> list[str]:
    here = os.path.dirname(os.path.join(root, rel))
    prose = without_code(text)
    found = [(m.start(), m.group(2)) for m in LINK.finditer(prose) if m.group(1)]
    found += [(m.start(), m.group(1)) for m in HTML_SRC.finditer(prose)]
    out = []
    for pos, target in found:
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):
            continue
        full = os.path.normpath(os.path.join(here, target.partition("#")[0]))
        if target.startswith("/") or os.path.relpath(full, root).startswith(".."):
            out.append(f"line {_line(text, pos)}: image {target!r} is outside the repository")
        elif not os.path.isfile(full):
            out.append(f"line {_line(text, pos)}: image {target!r} does not exist")
    return out


def _read(rel: str) -> str:
    with open(os.path.join(ROOT, rel), encoding="utf-8") as f:
        return f.read()


def _fail(rel: str, problems: list[str]):
    if problems:
        pytest.fail(f"{rel}:\n  " + "\n  ".join(problems), pytrace=False)


@pytest.mark.parametrize("rel", DOC_FILES + CODE_FILES)
def test_no_development_history(rel):
    _fail(rel, history_problems(_read(rel), changelog=os.path.basename(rel) == "CHANGELOG.md"))


@pytest.mark.parametrize("rel", DOC_FILES + CODE_FILES)
def test_no_documents_outside_the_repository(rel):
    _fail(rel, outside_problems(_read(rel)))


@pytest.mark.parametrize("rel", DOC_FILES + CODE_FILES)
def test_links_and_anchors_resolve(rel):
    _fail(rel, link_problems(ROOT, rel, _read(rel)))


@pytest.mark.parametrize("rel", DOC_FILES)
def test_images_exist(rel):
    _fail(rel, image_problems(ROOT, rel, _read(rel)))


def test_the_scan_covers_the_repository():
    assert {"README.md", "CHANGELOG.md", os.path.join("docs", "PHYSICS.md"),
            os.path.join("docs", "EVALUATION.md")} <= set(DOC_FILES)
    assert {"train.py", "evaluate.py", "pyproject.toml", os.path.join("conf", "config.yaml"),
            os.path.join("mmtorchrl", "envs", "motor_env.py"), os.path.join("tests", "test_docs_commands.py"),
            os.path.join("benchmarks", "soak.py")} <= set(CODE_FILES)
    assert os.path.relpath(THIS, ROOT) not in CODE_FILES  # its own patterns would trip it


# --- the checkers catch what they are for -------------------------------------------------------


@pytest.mark.parametrize("heading, anchor", [
    ("Free space (Figs. 2–4)", "free-space-figs-24"),
    ("Channels (Fig. 5)", "channels-fig-5"),
    ("Timed arrival (Fig. 6)", "timed-arrival-fig-6"),
    ("What no controller can reach, and why", "what-no-controller-can-reach-and-why"),
    ("Soak: walls under long runs", "soak-walls-under-long-runs"),
    ("Update and collection speed — `python benchmarks/train_throughput.py`",
     "update-and-collection-speed--python-benchmarkstrain_throughputpy"),
    ("The obstacle force and the hard core ([Eq. 7](#x))", "the-obstacle-force-and-the-hard-core-eq-7"),
])
def test_slug_is_githubs(heading, anchor):
    assert slug(heading) == anchor


def test_repeated_headings_get_numbered_anchors(tmp_path):
    (tmp_path / "a.md").write_text("# A\n## Figures\ntext\n## Figures\n```\n# not a heading\n```\n")
    assert anchors(str(tmp_path / "a.md")) == {"a", "figures", "figures-1"}


@pytest.mark.parametrize("planted, why", [
    ("as in session 22 the policy", "a development session"),
    ("measured over several sessions", "a development session"),
    ("issue 2's targets", "an issue number"),
    ("see Issue #5", "an issue number"),
    ("run on 2026-12-18 with", "a date"),
    ("the default until 2026-12-15", "a date"),
    ("the default until Dec 15", "'until <date>'"),
    ("until 14 December the rule", "'until <date>'"),
    ("0.771 (was 0.765)", "'(was ...)'"),
    ("it was 0.918 before the re-ship", "'was ... before'"),
    ("previously the planner", "'previously'"),
    ("since the change the rows", "'before/since <change>'"),
    ("the cross course is now 100a", "'is now' (history)"),
])
def test_history_check_catches_each_pattern(planted, why):
    found = history_problems(f"Some text.\n{planted} and more.\n")
    assert found and any(why in p and p.startswith("line 2:") for p in found), found


@pytest.mark.parametrize("clean", [
    "no updates until the replay buffer holds 2000 transitions",
    "go in when arrival can no longer be early",
    "the checkpoint that was there is unchanged",
    "a run continues where it was, as it was launched",
    "observation_spec, action_spec, TaskSpec, spec.loader",
    "ids mmtorchrl/<Motor>-<World>-v0; outputs/<date>_<time>; ${now:%Y-%m-%d_%H-%M-%S}",
    "it stops before T_c, then waits until T_c",
])
def test_history_check_leaves_ordinary_words_alone(clean):
    assert history_problems(clean) == []


def test_changelog_may_say_what_changed_but_not_name_sessions():
    entry = "- `agent.mirror` removed (was unused); since 2026-12-15 the default.\n"
    assert history_problems(entry, changelog=True) == []
    assert history_problems(entry + "found in session 3\n", changelog=True)
    assert history_problems(entry)


@pytest.mark.parametrize("planted", ["the model of ../shared/SPEC.md", "SPEC's noise", "as SPEC gives them",
                                     "see /work/shared/notes", "file:///tmp/x.png", "TORCHRL_NOTES"])
def test_outside_check_catches(planted):
    assert outside_problems(f"x\n{planted}\n"), planted


def test_outside_check_leaves_specs_alone():
    assert outside_problems("env.observation_spec, a policy spec, spec_from_file_location, /tmp/x") == []


@pytest.fixture
def repo(tmp_path):
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    (tmp_path / "docs" / "figures" / "a.png").write_bytes(b"\x89PNG")
    (tmp_path / "docs" / "B.md").write_text("# B\n## Channels (Fig. 5)\n## Free space (Figs. 2–4)\n")
    (tmp_path / "README.md").write_text("# R\n## Install\n")
    return tmp_path


def test_a_broken_link_is_reported_once(repo):
    assert len(link_problems(str(repo), "README.md", "[docs/GONE.md](docs/GONE.md)")) == 1


def test_link_check_passes_good_links(repo):
    text = ("[b](docs/B.md#channels-fig-5) [top](#install) [web](https://example.org/x#y) "
            "docs/B.md#free-space-figs-24 and `[not a link](nowhere.md)`\n```\n[x](gone.md)\n```\n")
    assert link_problems(str(repo), "README.md", text) == []
    assert link_problems(str(repo), "docs/A.md", "[r](../README.md#install) [b](B.md)") == []


@pytest.mark.parametrize("text, why", [
    ("[gone](docs/GONE.md)", "no such file"),
    ("[bad anchor](docs/B.md#channels)", "no heading with that anchor"),
    ("[own anchor](#nowhere)", "no heading with that anchor"),
    ("[up](../shared/SPEC.md)", "leaves the repository"),
    ("[abs](/work/shared/SPEC.md)", "absolute path"),
    ("as in docs/SCALE.md, the sweeps", "no such file"),
    ("docs/B.md#what-it-took has the runs", "no heading with that anchor"),
])
def test_link_check_catches(repo, text, why):
    found = link_problems(str(repo), "README.md", f"# R\n## Install\n{text}\n")
    assert found and why in found[0] and found[0].startswith("line 3:"), found


def test_image_check(repo):
    good = "![a](figures/a.png) `![code](figures/none.png)`"
    assert image_problems(str(repo), "docs/A.md", good) == []
    assert "does not exist" in image_problems(str(repo), "docs/A.md", "![b](figures/b.png)")[0]
    assert "does not exist" in image_problems(str(repo), "docs/A.md", '<img src="figures/c.png">')[0]
    assert "outside" in image_problems(str(repo), "docs/A.md", "![c](../../x.png)")[0]
