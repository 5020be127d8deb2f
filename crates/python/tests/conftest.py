"""Shared fixtures of the Python tests: the command line's binary, a small exported
campaign (telemetry with its truth), and simulated star fields written here in NumPy, apart
from the library (the oracle for identification and plate solving)."""

from __future__ import annotations

import os
import pathlib
import subprocess

import numpy as np
import pytest

import boresight

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[2]
CHAIN = HERE / "data" / "chain.ron"


def cli_binary() -> pathlib.Path:
    """The `boresight` binary: $BORESIGHT_BIN, else the workspace's release build (which
    `cargo xtask ci` has built before the Python step)."""
    path = pathlib.Path(os.environ.get("BORESIGHT_BIN", ROOT / "target" / "release" / "boresight"))
    if not path.is_file():
        pytest.fail(f"the boresight binary is not at {path}: build it (cargo build --release -p boresight) or set BORESIGHT_BIN")
    return path


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Runs the command line; returns the finished process (stdout and stderr as text)."""
    done = subprocess.run([str(cli_binary()), *args], capture_output=True, text=True)
    if check and done.returncode != 0:
        raise AssertionError(f"boresight {' '.join(args)} failed: {done.stderr}")
    return done


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> pathlib.Path:
    """The small chain campaign exported as telemetry by the command line."""
    root = tmp_path_factory.mktemp("chain")
    cli("campaign", str(CHAIN), "--out", str(root / "campaign"), "--export-telemetry", str(root / "export"))
    return root / "export"


# ---- an independent star-field simulator (NumPy only) ----


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a scalar-first unit quaternion (v_to = M v_from)."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_angle_arcsec(a: np.ndarray, b: np.ndarray) -> float:
    """The rotation angle between two attitudes, arcsec."""
    d = abs(float(np.dot(a / np.linalg.norm(a), b / np.linalg.norm(b))))
    return float(np.degrees(2 * np.arccos(min(1.0, d))) * 3600)


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def unit_vectors(ra_deg: np.ndarray, dec_deg: np.ndarray) -> np.ndarray:
    ra, dec = np.radians(ra_deg), np.radians(dec_deg)
    return np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], axis=1)


class Field:
    """The catalogue stars a pinhole sees at an attitude, projected in NumPy."""

    def __init__(self, stars, q, fov_deg, width, height, mag_limit, sigma_px, rng):
        m = quat_to_matrix(q)
        v = unit_vectors(stars["ra_deg"], stars["dec_deg"]) @ m.T
        f = (width / 2) / np.tan(np.radians(fov_deg) / 2)
        front = v[:, 2] > 0
        x = np.full(len(v), np.nan)
        y = np.full(len(v), np.nan)
        x[front] = width / 2 + f * v[front, 0] / v[front, 2]
        y[front] = height / 2 + f * v[front, 1] / v[front, 2]
        inside = front & (x > 2) & (x < width - 2) & (y > 2) & (y < height - 2) & (stars["v_mag"] <= mag_limit)
        order = np.argsort(stars["v_mag"][inside], kind="stable")
        self.hip = stars["hip"][inside][order]
        self.v_mag = stars["v_mag"][inside][order]
        self.exact = np.stack([x[inside][order], y[inside][order]], axis=1)
        self.centroids = self.exact + rng.normal(scale=sigma_px, size=self.exact.shape)
        self.flux = 10 ** (-0.4 * (self.v_mag - 10.0))
        self.q = q
        self.focal_px = f


def fields(n, fov_deg=10.0, width=1024, height=1024, mag_limit=6.0, sigma_px=0.1, seed=1, min_stars=6, epoch=2025.0):
    """`n` simulated fields with at least `min_stars` stars each (seeded)."""
    stars = boresight.Catalog.bundled().propagate_to(epoch).stars()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        field = Field(stars, random_quaternion(rng), fov_deg, width, height, mag_limit, sigma_px, rng)
        if len(field.hip) >= min_stars:
            out.append(field)
    return out
