"""The documentation's own checks.

- Every tracked text file is free of words about how the project was made: work sessions,
  helper agents, issue and specification numbers of documents a user does not have, and absolute
  paths of the machines it was made on (``offending_lines``).
- Every relative link in a tracked Markdown file leads to a file of the repository
  (``dead_links``).
- docs/cli.md is what ``docs/make_cli_docs.py`` makes from the click definitions, so an option
  added without regenerating it fails here.

Run ``python -m pytest tests/test_docs.py -q``.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Phrases that tell how the project was made, or point at documents and machines a user does not
# have. Case-insensitive; "helper" alone is ordinary code vocabulary (tests/cli_helpers.py), so
# only the agent senses of it are listed.
PATTERNS: dict[str, re.Pattern[str]] = {
    "session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "helper agent": re.compile(
        r"\bhelper(?:'s)? (?:session|agent|audit)s?\b|\bsub-?agents?\b", re.IGNORECASE
    ),
    "issue number": re.compile(r"\bissues? #?\d+", re.IGNORECASE),
    "spec number": re.compile(r"\bspec(?:ification)?[ -]\d+", re.IGNORECASE),
    "spec document": re.compile(
        r"\bspec\.md\b|shared/docs|\bspec sections?\b|\bpaper and spec\b|\bthe spec\b",
        re.IGNORECASE,
    ),
    "machine path": re.compile(r"(?<![\w.$~-])/(?:work|root|tmp)/(?=[\w.$-])"),
}

# Files whose text is about the patterns themselves.
SELF = {"tests/test_docs.py"}

# Files that are not text (the scan skips any file with a NUL byte as well).
BINARY_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".pdf", ".h5", ".hdf5", ".pt", ".npz", ".npy"}

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def offending_lines(text: str) -> list[tuple[int, str, str]]:
    """(line number, pattern name, line) for every line of ``text`` that a pattern matches."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        for name, pattern in PATTERNS.items():
            if pattern.search(line):
                found.append((number, name, line.strip()))
    return found


def markdown_links(text: str) -> list[str]:
    """The link targets of a Markdown text, outside code blocks and code spans."""
    targets = []
    in_fence = False
    for line in text.splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        line = re.sub(r"`[^`]*`", "", line)
        for match in LINK.finditer(line):
            targets.append(match.group(1) or match.group(2))
    return targets


def dead_links(md_path: Path, root: Path = ROOT) -> list[str]:
    """Relative link targets in ``md_path`` that name no file or folder of the work tree.
    Web links, mail links and pure anchors are not checked; a link's own anchor is dropped."""
    dead = []
    for target in markdown_links(md_path.read_text(encoding="utf-8")):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        if not path:
            continue
        resolved = (md_path.parent / path).resolve()
        if not resolved.exists() or root.resolve() not in (resolved, *resolved.parents):
            dead.append(target)
    return dead


def tracked_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.decode()
    return [name for name in out.split("\0") if name and (ROOT / name).is_file()]


def tracked_text_files() -> list[tuple[str, str]]:
    files = []
    for name in tracked_files():
        if Path(name).suffix.lower() in BINARY_SUFFIXES:
            continue
        data = (ROOT / name).read_bytes()
        if b"\0" in data:
            continue
        try:
            files.append((name, data.decode("utf-8")))
        except UnicodeDecodeError:
            continue
    return files


# -- the checks on planted text: the scan below relies on these -----------------------------


@pytest.mark.parametrize(
    "planted",
    [
        "made in session 3",
        "Sessions 20 and 21 made it",
        "the session's machine",
        "a helper session found it",
        "a subagent wrote it",
        "as issue 4 asks",
        "see issue #12",
        "spec 7 says so",
        "(spec 10)",
        "python x.py --workdir /work/paper",
        "cp /tmp/a.txt .",
        "ls /root/x",
        "../shared/docs/spec.md",
        "the defaults are spec sections 1-5",
        "paper and spec: one Q_D",
    ],
)
def test_offending_lines_catch_planted_text(planted):
    assert offending_lines(f"fine line\n{planted}\n")[0][0] == 2


@pytest.mark.parametrize(
    "clean",
    [
        "tests/cli_helpers.py holds the CLI test helpers",
        "a helper function",
        "$WORKDIR/runs/run1",
        "uavtl-work/cities/highrise-seed0.h5",
        "the spectral density",
        "an issue tracker",
        "docs/model.md, section 9",
        "https://example.org/work/paper",
        "env.spec.id == ENV_ID",
    ],
)
def test_offending_lines_pass_ordinary_text(clean):
    assert offending_lines(clean) == []


def test_dead_links_catch_a_planted_link(tmp_path):
    (tmp_path / "real.md").write_text("# real\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](real.md) [ok too](real.md#real) [web](https://example.org/x.md) [anchor](#top)\n"
        "[gone](missing.md) ![figure](figures/none.png)\n"
        "`[not a link](nowhere.md)`\n```\n[in a block](nowhere.md)\n```\n",
        encoding="utf-8",
    )
    assert dead_links(page, root=tmp_path) == ["missing.md", "figures/none.png"]


# -- the repository ---------------------------------------------------------------------------


def test_no_tracked_file_tells_how_the_project_was_made():
    offences = [
        f"{name}:{number}: [{kind}] {line[:160]}"
        for name, text in tracked_text_files()
        if name not in SELF
        for number, kind, line in offending_lines(text)
    ]
    assert not offences, "\n".join(offences)


def test_no_dead_relative_links_in_markdown():
    dead = [
        f"{name}: {target}"
        for name in tracked_files()
        if name.endswith(".md")
        for target in dead_links(ROOT / name)
    ]
    assert not dead, "\n".join(dead)


def test_cli_reference_is_generated():
    made = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "make_cli_docs.py")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    committed = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert made == committed, (
        "docs/cli.md is stale: run `python docs/make_cli_docs.py > docs/cli.md`"
    )


@pytest.mark.parametrize(
    "page, limit",
    [
        ("README.md", 8_000),
        ("docs/results.md", 30_000),
        ("docs/performance.md", 10_000),
        ("docs/training.md", 20_000),
        ("CONTRIBUTING.md", 5_000),
    ],
)
def test_reference_pages_stay_short(page, limit):
    assert len((ROOT / page).read_bytes()) <= limit
