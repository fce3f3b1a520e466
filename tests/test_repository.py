"""The repository speaks of the product alone: no reference to a file outside it (a notes file
of the machine it was written on, an absolute path into someone's home or work folder) and no
issue-tracker numbers in prose; every doc a text cites exists in the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("host", "protocol", "virtual_axes", "tests", "docs", "benchmarks", "configs", ".ci")
TOP_FILES = ("README.md", "CONTRIBUTING.md", "pyproject.toml")
SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".cfg", ".json", ""}

OUTSIDE = [
    (re.compile(r"\bNOTES\.md\b"), "a notes file that is not in the repository"),
    (re.compile(r"\bTEAM\.md\b"), "a team file that is not in the repository"),
    (re.compile(r"(?<![\w.])/(?:work|home|root|Users)/[\w.-]+"), "an absolute path outside"),
    (re.compile(r"\.\./+shared\b|\bshared/(?:NOTES|STYLE|seed)\b"), "a folder beside the checkout"),
]
ISSUE = re.compile(
    r"(?i)\b(?:issues?|bugs?|tickets?|PRs?|pull requests?)\s*(?:#\s*)?\d+\b"
    r"|\b(?:fix(?:es|ed)?|see|closes?|in|per|from)\s+#\d+\b"
)
# our docs are lower case; Klipper's docs/Code_Overview.md is another project's
DOC_LINK = re.compile(r"\b(docs/[a-z0-9_/-]+\.md)\b")


def _files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", *SCANNED,
                             *TOP_FILES], cwd=ROOT, capture_output=True, text=True, check=True)
    paths = [ROOT / line for line in listed.stdout.splitlines()]
    return [p for p in paths if p.is_file() and p.suffix in SUFFIXES and p.name != ".gitignore"]


def _problems(text: str) -> list[str]:
    found = [f"{why}: {m.group(0)!r}" for pattern, why in OUTSIDE for m in pattern.finditer(text)]
    for line in text.splitlines():
        if "://" in line:  # a URL may carry a tracker number: it cites, it does not narrate
            line = re.sub(r"\S+://\S+", "", line)
        found += [f"an issue number: {m.group(0)!r}" for m in ISSUE.finditer(line)]
    return found


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_reference_outside_the_repository(path: Path) -> None:
    if path == Path(__file__):
        pytest.skip("this file spells the patterns")
    text = path.read_text(encoding="utf-8", errors="replace")
    assert _problems(text) == []
    missing = sorted({d for d in DOC_LINK.findall(text) if not (ROOT / d).is_file()})
    assert missing == [], f"cites docs that do not exist: {missing}"


# The samples are assembled from pieces so that this file itself names no outside file.
_NOTES, _SHARED, _TEAM = "NOTES" + ".md", ".." + "/shared", "TEAM" + ".md"


@pytest.mark.parametrize("text", [
    f"see {_NOTES} for the timings",
    f"as measured in /work/shared/{_NOTES}",
    f"(docs/{_TEAM})",
    "Target (" + "issue" + " 4): <= 20 ms",
    "fixed in #" + "145",
    f"read {_SHARED}/STYLE.md",
])
def test_the_check_sees_each_kind(text: str) -> None:
    assert _problems(text)


@pytest.mark.parametrize("text", [
    "[5 PDOs](#5-pdo-mappings-and-byte-layouts)",
    "CiA 402 transition 11",
    "see https://github.com/canopen-python/canopen/issues/145",
    "docs/testing.md: own-frame echo",
    "color #ff8800",
    "name: laser tracker AT960 #1234        # optional free text",
])
def test_the_check_lets_product_text_pass(text: str) -> None:
    assert _problems(text) == []
