"""Calibration: fits on the command line's exported telemetry (truth known), from a file,
arrays and a DataFrame; the files round-trip with the command line's byte for byte;
predictions equal `boresight predict`'s; errors carry the command line's messages."""

import csv
import io
import json
import re

import numpy as np
import pytest

import boresight
from conftest import cli, quat_angle_arcsec

CHAIN = ["base_x", "base_y", "base_z", "nonorthogonality", "mounting_x", "mounting_y", "mounting_z"]


def read_csv(path):
    """The telemetry CSV as a dict of float columns (empty cells NaN), comments skipped."""
    lines = [l for l in path.read_text().splitlines() if not l.startswith("#")]
    rows = list(csv.reader(lines))
    header, body = rows[0], rows[1:]
    return {h: np.array([float(r[i]) if r[i] else np.nan for r in body]) for i, h in enumerate(header)}


def arrays(t):
    q = lambda p: np.stack([t[f"{p}_q{c}"] for c in "wxyz"], axis=1)
    s = lambda p: np.stack([t[f"{p}_sigma_{c}_arcsec"] for c in ("x", "y", "roll")], axis=1)
    return q("tracker"), np.stack([t["outer_deg"], t["inner_deg"]], axis=1), q("camera"), s("tracker"), s("camera")


@pytest.fixture(scope="module")
def fitted(exported):
    return boresight.Calibration.fit(exported / "system.ron", str(exported / "telemetry.csv"))


def test_the_full_model_recovers_the_folded_truth(exported, fitted):
    truth = json.loads((exported / "truth.json").read_text())["folded_chain"]
    injected = [*truth["base_arcsec"], truth["nonorthogonality_arcsec"], *truth["mounting_arcsec"]]
    assert list(fitted.parameters) == CHAIN
    for name, value in zip(CHAIN, injected):
        # Each parameter within 5 of its sigmas (the sigmas are checked honest by the Rust
        # suite; 5 sigma fails with probability 6e-7).
        assert abs(fitted.parameters[name] - value) < 5 * fitted.sigmas[name], name
    assert fitted.model == "full"
    assert fitted.summary["used"] == 400


def test_covariance_is_the_sigmas_and_correlations(fitted):
    c = fitted.covariance
    s = np.array([fitted.sigmas[n] for n in CHAIN])
    assert c.shape == (7, 7)
    np.testing.assert_allclose(np.sqrt(np.diag(c)), s, rtol=1e-12)
    np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-12 * c.max())
    assert np.all(np.linalg.eigvalsh(c) > 0)


def test_arrays_and_dataframe_give_the_file_s_calibration(exported, fitted):
    t = read_csv(exported / "telemetry.csv")
    tracker, encoders, camera, ts, cs = arrays(t)
    from_arrays = boresight.Calibration.fit(
        exported / "system.ron", tracker, encoders, camera, time_s=t["time_s"],
        frame_id=t["frame_id"].astype(int), tracker_sigma_arcsec=ts, camera_sigma_arcsec=cs,
    )
    # The arrays are the same numbers (written and read back exactly): the same fit.
    assert from_arrays.parameters == fitted.parameters
    assert from_arrays.sigmas == fitted.sigmas
    pd = pytest.importorskip("pandas", reason="pandas is optional")
    df = pd.read_csv(exported / "telemetry.csv", comment="#")
    from_df = boresight.Calibration.fit(exported / "system.ron", df)
    assert from_df.parameters == fitted.parameters


def test_the_json_is_the_command_line_s_byte_for_byte(exported, tmp_path):
    telemetry = str(exported / "telemetry.csv")
    out = tmp_path / "cal"
    cli("calibrate", "--system", str(exported / "system.ron"), "--telemetry", telemetry, "--out", str(out))
    ours = boresight.Calibration.fit(exported / "system.ron", telemetry)
    assert ours.to_json() == (out / "calibration.json").read_text()
    assert ours.to_ron() == (out / "calibration.ron").read_text()
    # And the command line's files read back and write out unchanged.
    for name in ("calibration.json", "calibration.ron"):
        text = (out / name).read_text()
        back = boresight.Calibration.from_json(text)
        assert back.to_json() == (out / "calibration.json").read_text()
        assert boresight.Calibration.from_file(out / name).parameters == ours.parameters


def test_predictions_equal_boresight_predict(exported, fitted, tmp_path):
    cal = tmp_path / "calibration.json"
    cal.write_text(fitted.to_json())
    pred = tmp_path / "pred.csv"
    cli("predict", "--calibration", str(cal), "--system", str(exported / "system.ron"),
        "--telemetry", str(exported / "telemetry.csv"), "--out", str(pred))
    theirs = read_csv(pred)
    t = read_csv(exported / "telemetry.csv")
    tracker, encoders, _, _, _ = arrays(t)
    ours = boresight.Calibration.from_file(cal, system=exported / "system.ron").predict(tracker, encoders, t["time_s"])
    q = np.stack([theirs[f"camera_q{c}"] for c in "wxyz"], axis=1)
    # The same computation; the CSV carries every digit.
    np.testing.assert_allclose(ours["quaternion"], q, rtol=0, atol=1e-15)
    assert ours["quaternion"].shape == (400, 4)
    # The distance beyond the calibrated gimbal range, as the command line's column.
    np.testing.assert_allclose(ours["outside_range_deg"], theirs["outside_range_deg"], rtol=0, atol=1e-12)
    assert np.all(ours["boresight_sigma_arcsec"] > 0)
    truth = json.loads((exported / "truth.json").read_text())["frames"]
    errors = [quat_angle_arcsec(ours["quaternion"][i], np.array(f["camera_ideal"])) for i, f in enumerate(truth)]
    # The full model predicts the ideal camera to a few arcsec (tracker noise 2, 2, 15).
    assert np.sqrt(np.mean(np.square(errors))) < 20.0


def test_poses_beyond_the_calibrated_gimbal_range_are_marked(fitted, exported):
    r = fitted.gimbal_range
    used = fitted.residuals
    outer = used["outer_deg"] if isinstance(used, dict) else used["outer_deg"].to_numpy()
    inner = used["inner_deg"] if isinstance(used, dict) else used["inner_deg"].to_numpy()
    weight = used["weight"] if isinstance(used, dict) else used["weight"].to_numpy()
    # The range is that of the used frames (the export's angles do not cross +-180).
    assert r["outer_deg"] == (outer[weight > 0].min(), outer[weight > 0].max())
    assert r["inner_deg"] == (inner[weight > 0].min(), inner[weight > 0].max())
    (o0, o1), (i0, i1) = r["outer_deg"], r["inner_deg"]
    mid_o, mid_i = 0.5 * (o0 + o1), 0.5 * (i0 + i1)
    encoders = np.array([[mid_o, mid_i], [o1, i0], [o1 + 5.0, mid_i], [mid_o, i0 - 3.0], [o0 - 2.0, i1 + 4.0]])
    tracker = np.tile([1.0, 0.0, 0.0, 0.0], (len(encoders), 1))
    # Distances beyond the range, degrees: 0 inside and on the edge, the larger axis's.
    want = [0.0, 0.0, 5.0, 3.0, 4.0]
    got = fitted.predict(tracker, encoders, np.zeros(len(encoders)))["outside_range_deg"]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_residuals(fitted):
    r = fitted.residuals
    n = fitted.summary["used"]
    if isinstance(r, dict):
        assert r["residual_arcsec"].shape == (n, 3)
        x = r["residual_arcsec"][:, 0]
    else:
        assert len(r) == n
        x = r["residual_x_arcsec"].to_numpy()
    assert np.sqrt(np.mean(x**2)) == pytest.approx(fitted.summary["rms_arcsec"][0], rel=1e-9)


def error_of(*args):
    """The command line's error message (after `error: `)."""
    done = cli(*args, check=False)
    assert done.returncode != 0
    return done.stderr.strip().splitlines()[0].removeprefix("error: ")


def test_errors_carry_the_command_line_s_messages(exported, tmp_path):
    system = exported / "system.ron"
    bad = (exported / "calibration-bad.json")
    good = boresight.Calibration.fit(system, str(exported / "telemetry.csv")).to_json()
    bad.write_text(good.replace('"model": "Full"', '"model": "Fuller"'))
    with pytest.raises(boresight.BoresightError) as e:
        boresight.Calibration.from_file(bad)
    cli_message = error_of("predict", "--calibration", str(bad), "--system", str(system),
                           "--telemetry", str(exported / "telemetry.csv"), "--out", str(tmp_path / "p.csv"))
    assert str(e.value) in cli_message and re.search(r"calibration-bad.json:\d+:\d+", str(e.value))
    with pytest.raises(boresight.BoresightError, match="missing.ron"):
        boresight.Calibration.fit(tmp_path / "missing.ron", np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(boresight.BoresightError, match="model \"fancy\""):
        boresight.Calibration.fit(system, str(exported / "telemetry.csv"), model="fancy")


def test_bad_rows_name_the_line_and_column(exported):
    t = read_csv(exported / "telemetry.csv")
    tracker, encoders, camera, _, _ = arrays(t)
    system = exported / "system.ron"
    tracker = tracker.copy()
    tracker[5] *= 1.5
    with pytest.raises(boresight.BoresightError, match=r"<arrays>:7: column `tracker_qw\.\.tracker_qz`: .*quaternion norm"):
        boresight.Calibration.fit(system, tracker, encoders, camera)
    encoders = encoders.copy()
    encoders[0, 0] = 500.0
    with pytest.raises(boresight.BoresightError, match=r"<arrays>:2: column `outer_deg`"):
        boresight.Calibration.fit(system, arrays(t)[0], encoders, camera)
    with pytest.raises(boresight.BoresightError, match=r"encoders: 2 rows for 400 tracker rows"):
        boresight.Calibration.fit(system, arrays(t)[0], encoders[:2], camera)
    with pytest.raises(boresight.BoresightError, match=r"tracker: expected an array of shape \(n, 4\)"):
        boresight.Calibration.fit(system, np.zeros((3, 3)), encoders[:3], camera[:3])


def test_predict_needs_the_system(fitted):
    back = boresight.Calibration.from_json(fitted.to_json())
    with pytest.raises(boresight.BoresightError, match="system"):
        back.predict(np.array([[1.0, 0, 0, 0]]), np.zeros((1, 2)))
