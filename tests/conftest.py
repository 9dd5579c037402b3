"""Shared fixtures: the real-data root and hypothesis profiles."""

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


@pytest.fixture
def data() -> Path:
    return require_data()
