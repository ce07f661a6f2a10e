"""Where the tests find the repository and the `dsmpc` command line."""

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def dsmpc_bin() -> str:
    """The command line to compare with: $DSMPC_BIN, else the workspace's
    build, else `dsmpc` on PATH. Missing, the comparisons fail: they are
    what the package promises."""
    given = os.environ.get("DSMPC_BIN")
    candidates = [given] if given else [str(ROOT / "target" / p / "dsmpc") for p in ("debug", "release")]
    for c in candidates + [shutil.which("dsmpc") or ""]:
        if c and Path(c).is_file():
            return c
    pytest.fail("no dsmpc command line to compare with: set DSMPC_BIN or run `cargo build`")
