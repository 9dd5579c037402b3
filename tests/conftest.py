"""Shared fixtures: the real-data root, hypothesis profiles, and the test tiers.

Tiers (one folder each; every test gets its folder's marker, so ``-m unit`` works too):
``unit`` (pure and fast, in-process), ``property`` (hypothesis: C++ kernels against their
NumPy twins; its own tier so the sanitizer build runs it alone), ``integration`` (CLI
subprocesses, the demo, Dask clusters, kill and resume, the README's quickstart),
``realdata`` (meshes from ``SPECTRALPOSE_DATA``). ``scripts/test unit`` runs one tier.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parents[1]

settings.register_profile(
    "ci", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") == "true" else "dev")


def data_root() -> Path:
    """``SPECTRALPOSE_DATA`` or ``<repo>/../shared/data``."""
    return Path(os.environ.get("SPECTRALPOSE_DATA", REPO.parent / "shared" / "data"))


def require_data(*relative: str) -> Path:
    """The data root, after checking the given files exist: fail under CI, skip elsewhere."""
    root = data_root()
    missing = [r for r in relative if not (root / r).exists()]
    if not root.is_dir() or missing:
        what = f"{root} (missing: {', '.join(missing) or 'the folder'})"
        if os.environ.get("CI") == "true":
            pytest.fail(f"real data not found: {what}; set SPECTRALPOSE_DATA", pytrace=False)
        pytest.skip(f"real data not found: {what}")
    return root


TIERS = ("unit", "property", "integration", "realdata")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark each test with its tier (its folder under tests/); a test outside one fails."""
    tests = REPO / "tests"
    for item in items:
        parts = item.path.resolve().relative_to(tests).parts
        tier = parts[0] if len(parts) > 1 else None
        if tier not in TIERS:
            raise pytest.UsageError(
                f"{item.nodeid}: a test outside the tiers (tests/{{{','.join(TIERS)}}}/); "
                "move it into one"
            )
        item.add_marker(getattr(pytest.mark, tier))


@pytest.fixture
def data() -> Path:
    return require_data()
