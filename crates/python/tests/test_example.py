"""The example (plan, export, calibrate, plot) run as a notebook would run it."""

import importlib.util
import pathlib

import numpy as np
import pytest

from conftest import CHAIN

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "plan_and_calibrate.py"


def test_the_example_plans_calibrates_and_plots(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("example", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.main(["--scenario", str(CHAIN), "--frames", "300", "--out", str(tmp_path)])
    printed = capsys.readouterr().out
    assert "campaign pytest-chain: 300 frames" in printed
    # Every chain parameter within 5 sigma of the injected truth.
    assert all(abs(z) < 5 for z in result["z"].values()), result["z"]
    assert (tmp_path / "calibration.json").is_file()
    assert result["residuals"]["residual_arcsec"].shape == (300, 3)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert result["plot"] is None and "matplotlib is not installed" in printed
    else:
        png = result["plot"].read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
