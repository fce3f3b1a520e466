"""The Pareto counts of the report say when the archive cap, not the front, set the count."""

from __future__ import annotations

from dockctl.host.study.report import _pareto_counts


def _row(size: int, cap: int) -> dict:
    return {"cell": {"archive_size": cap}, "result": {"pareto_size": size}}


def test_a_full_archive_is_named_with_its_cap() -> None:
    text = _pareto_counts([_row(500, 500), _row(500, 500), _row(431, 500)])
    assert text.startswith("500.000")
    assert "archive was full (cap 500) in 2 of 3 runs" in text


def test_counts_below_the_cap_or_unbounded_are_plain() -> None:
    assert "full" not in _pareto_counts([_row(79, 500), _row(52, 500)])
    assert "full" not in _pareto_counts([_row(900, 0), _row(700, 0)])
