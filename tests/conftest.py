"""Shared fixtures: the shipped vehicle and its models are built once per session."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from flexlaunch_env.model.vehicle import Vehicle, load_vehicle


@pytest.fixture(scope="session")
def vehicle() -> Vehicle:
    return load_vehicle()


@pytest.fixture(scope="session", autouse=True)
def sb3_log_folder(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """SB3's ``learn`` without a logger of its own makes a folder for its logs (``$SB3_LOGDIR``,
    else a new ``SB3-<date>`` in the system's temp folder, one per call, left behind): pointed
    into pytest's temp folder, a test run leaves none in /tmp."""
    before = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))
    yield
    if before is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = before
