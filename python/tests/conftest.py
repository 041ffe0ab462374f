"""Shared paths and helpers of the package's tests."""

import csv
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "scenarios" / "regulation.toml"


def cli_binary():
    """The CLI built by `cargo test` / `cargo build` (or $HOMOGRAPHY_SERVO_CLI)."""
    if "HOMOGRAPHY_SERVO_CLI" in os.environ:
        return Path(os.environ["HOMOGRAPHY_SERVO_CLI"])
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "homography-servo"
        if p.exists():
            return p
    pytest.fail("no CLI binary: run `cargo build` first (or set HOMOGRAPHY_SERVO_CLI)")


def run_cli(*args):
    """Run the CLI; returns its exit status."""
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "error")
    return subprocess.run([str(cli_binary()), *map(str, args)], env=env).returncode


def read_csv(path):
    """telemetry.csv as column name → list of cells (strings)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {h: [r[i] for r in body] for i, h in enumerate(header)}


def assert_columns_equal_csv(columns, path):
    """Every array equals its CSV column to the last printed digit (empty cell = NaN)."""
    cells = read_csv(path)
    assert list(columns) == list(cells), "same columns, same order"
    for name, values in columns.items():
        assert values.dtype == np.float64, name
        printed = cells[name]
        assert len(values) == len(printed), name
        for i, (v, c) in enumerate(zip(values, printed)):
            if c == "":
                assert math.isnan(v), f"{name}[{i}] = {v}, the CSV has no value"
            else:
                assert v == float(c), f"{name}[{i}] = {v!r}, the CSV prints {c}"


def assert_same_telemetry(a, b):
    """Two telemetry dicts with the same columns and values (NaN where the other has NaN)."""
    assert list(a) == list(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
