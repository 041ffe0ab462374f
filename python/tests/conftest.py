"""Shared set-up of the Python tests: the repository's paths and a private runtime folder
for Mesa (as the CLI makes one)."""

import os
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "scenarios" / "regulation.toml"

if not os.environ.get("XDG_RUNTIME_DIR"):
    runtime = tempfile.mkdtemp(prefix="hs-runtime-")
    os.chmod(runtime, 0o700)
    os.environ["XDG_RUNTIME_DIR"] = runtime


def cli_binary():
    """The command line the tests compare with: $HS_CLI, else the workspace's debug build
    (which `cargo test` leaves)."""
    path = Path(os.environ.get("HS_CLI", ROOT / "target" / "debug" / "homography-servo"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build the CLI first (cargo build) or set HS_CLI")
    return path


@pytest.fixture(scope="session")
def default_run():
    """The default scenario run whole, rendered (shared by the tests that only read it)."""
    import homography_servo as hs

    return hs.run(DEFAULT)
