"""Fixtures: ``amble serve`` subprocesses, ended after their tests."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from serving import Served


@pytest.fixture
def serve(tmp_path: Path) -> Iterator:
    """serve(*args, token=None) starts amble serve; every one started is ended after the test."""
    started: list[Served] = []

    def start(*args: object, token: str | None = None) -> Served:
        started.append(Served(tmp_path, *args, token=token))
        return started[-1]

    yield start
    for s in started:
        s.kill()


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """One server for a module's tests: three agents on the sim in the sidewalk scene (it has objects)."""
    s = Served(tmp_path_factory.mktemp("serve"), "--agents", 3, "--agent", "happy,sad,neutral", "--seed", 3,
               "--backend", "sim", "--scene", "sidewalk", "--no-panel")
    yield s
    s.kill()
