"""Size limits of the code outside tests/ (CONTRIBUTING.md): no function over 60 lines and no
class over 300 lines, counted from the ``def``/``class`` line (decorators left out) to the
last line of the body, docstring included."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ("host", "protocol", "virtual_axes", "benchmarks")
MAX_FUNCTION_LINES = 60
MAX_CLASS_LINES = 300


def oversized(path: Path, root: Path = ROOT) -> list[str]:
    """Every function and class of one file over its limit, as ``file:line name (N lines)``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            limit = MAX_FUNCTION_LINES
        elif isinstance(node, ast.ClassDef):
            limit = MAX_CLASS_LINES
        else:
            continue
        lines = node.end_lineno - node.lineno + 1
        if lines > limit:
            found.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({lines} lines, "
                         f"at most {limit})")
    return found


def _python_files() -> list[Path]:
    return sorted(p for d in CHECKED for p in (ROOT / d).rglob("*.py"))


@pytest.mark.parametrize("package", CHECKED)
def test_functions_and_classes_within_their_limits(package: str) -> None:
    bad = [e for p in _python_files() if p.relative_to(ROOT).parts[0] == package
           for e in oversized(p)]
    assert bad == []


def test_the_check_sees_a_long_function_and_class(tmp_path: Path) -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    methods = "".join(f"    def m{i}(self):\n        return {i}\n\n"
                      for i in range(MAX_CLASS_LINES // 3 + 1))
    sample = tmp_path / "sample.py"
    sample.write_text(f"def long():\n{body}\n\ndef short():\n    return 1\n\n\n"
                      f"class Big:\n{methods}")
    found = oversized(sample, tmp_path)
    assert [e.split(" ")[1] for e in found] == ["long", "Big"]
