"""The plotting example (matplotlib is optional for users; the test command installs it)."""

import runpy

import pytest

from conftest import ROOT

def test_plot_run_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    example = runpy.run_path(str(ROOT / "python" / "examples" / "plot_run.py"))
    out = tmp_path / "errors.png"
    example["main"](["--projected", "--out", str(out)])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
