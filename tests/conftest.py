"""The `fuzz` marker: the long fuzzing campaign runs only when asked for (`-m fuzz`); a run
without `-m` deselects it (reported as deselected, not skipped)."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "fuzz: the long fuzzing campaign (run with -m fuzz)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if "fuzz" in (config.option.markexpr or ""):
        return
    keep = [i for i in items if i.get_closest_marker("fuzz") is None]
    dropped = [i for i in items if i.get_closest_marker("fuzz") is not None]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep
