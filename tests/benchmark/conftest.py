"""Shared by the benchmark tests: the tiny suite run once, in this process."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ortho_gym.cli import main

from .suites import write_suite

#: Bootstrap replications in the tests.
REPS = 200


def numbers(out_dir: Path) -> dict[str, Any]:
    """The content of ``aggregate.json``."""
    return dict(json.loads((out_dir / "aggregate.json").read_text(encoding="utf-8")))


@pytest.fixture(scope="session")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny suite run once through the CLI, in this process."""
    root = tmp_path_factory.mktemp("tiny")
    suite = write_suite(root)
    out = root / "out"
    status = main(["benchmark", "--suite", str(suite), "--out", str(out), "--reps", str(REPS)])
    assert status == 0
    return out
