"""run_campaign: the command's campaign from Python (presets and files), its summary and frame
table, determinism, and the command line's messages for bad scenarios."""

import json

import numpy as np
import pytest

import boresight
from conftest import CHAIN, cli


def columns(frames):
    """The frame table as a dict of arrays, whether it came as a DataFrame or a dict."""
    if isinstance(frames, dict):
        return frames
    return {c: frames[c].to_numpy() for c in frames.columns}


def test_a_preset_s_summary_and_frames():
    r = boresight.run_campaign("paper-3.1.1", frames=200, seed=4)
    assert r.folder is None
    assert r.summary["name"] == "paper-3.1.1" and r.summary["frames"] == 200
    t = columns(r.frames)
    assert len(t["frame"]) == 200
    np.testing.assert_array_equal(np.asarray(t["frame"], dtype=float), np.arange(200))
    assert np.asarray(t["tracker_qw"], dtype=float).dtype == np.float64


def test_the_outputs_are_the_command_line_s(tmp_path):
    ours = boresight.run_campaign(CHAIN, out=tmp_path / "py", frames=100, dataframe=False)
    cli("campaign", str(CHAIN), "--out", str(tmp_path / "cli"), "--frames", "100")
    theirs = tmp_path / "cli" / "pytest-chain"
    assert (tmp_path / "py" / "pytest-chain" / "frames.csv").read_bytes() == (theirs / "frames.csv").read_bytes()
    assert ours.summary == json.loads((theirs / "summary.json").read_text())
    assert ours.folder.endswith("pytest-chain")
    assert isinstance(ours.frames, dict) and isinstance(ours.frames["status"], list)


def test_threads_do_not_change_the_frames():
    one = columns(boresight.run_campaign(CHAIN, frames=150, threads=1, dataframe=False).frames)
    two = columns(boresight.run_campaign(CHAIN, frames=150, threads=2, dataframe=False).frames)
    for name, column in one.items():
        np.testing.assert_array_equal(np.asarray(column), np.asarray(two[name]))


def test_bad_scenarios_are_the_command_line_s_errors(tmp_path):
    with pytest.raises(boresight.BoresightError, match="no preset of that name") as e:
        boresight.run_campaign("paper-9.9")
    done = cli("campaign", "paper-9.9", "--out", str(tmp_path / "x"), check=False)
    assert str(e.value) in done.stderr
    bad = tmp_path / "bad.ron"
    bad.write_text(CHAIN.read_text().replace("frames: 400", "frames: many"))
    with pytest.raises(boresight.BoresightError, match=r"bad.ron:\d+") as e:
        boresight.run_campaign(bad)
    done = cli("campaign", str(bad), "--out", str(tmp_path / "y"), check=False)
    assert str(e.value).splitlines()[0] in done.stderr
    with pytest.raises(boresight.BoresightError, match="--frames"):
        boresight.run_campaign(CHAIN, frames=0)
