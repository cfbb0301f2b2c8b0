"""Shared pytest set-up for the host tests: markers and the repository root."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]


def pytest_configure(config: pytest.Config) -> None:
    for name, doc in (
        ("unit", "fast tests without a rig"),
        ("rig", "tests that run the linked rig (firmware + plant in-process)"),
        ("lcm", "tests over the LCM link (firmware and simulator processes)"),
        ("can", "tests over the CAN link"),
        ("slow", "tests that take more than a few seconds"),
        ("wheel", "the distribution: builds the wheel, installs it into a temporary venv outside the checkout"),
        ("dask", "tests on a Dask cluster on localhost (LocalCluster; dask scheduler + workers)"),
    ):
        config.addinivalue_line("markers", f"{name}: {doc}")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository's top-level folder."""
    return REPO_ROOT
