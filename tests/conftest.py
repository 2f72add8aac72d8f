"""Shared fixtures: where the public test data lives (../shared/data beside the checkout)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """../shared/data next to the repository (CI lays a copy there); ANTNAV_SHARED_DATA overrides."""
    env = os.environ.get("ANTNAV_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    raise FileNotFoundError("public test data not found: put ../shared/data beside the checkout "
                            "or set ANTNAV_SHARED_DATA")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    return shared_data_dir()

