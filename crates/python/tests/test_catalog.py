"""Catalog: the bundled catalogue and its cone search against a brute-force NumPy search."""

import numpy as np
import pytest

import boresight
from conftest import unit_vectors


@pytest.fixture(scope="module")
def catalog():
    return boresight.Catalog.bundled()


def test_bundled_catalogue_columns(catalog):
    stars = catalog.stars()
    n = len(catalog)
    assert n > 20000  # the Hipparcos catalogue to V 7.5 has about 25,000 stars
    assert catalog.epoch_year == pytest.approx(2000.0)  # the bundled file is at J2000
    assert set(stars) == {"hip", "ra_deg", "dec_deg", "v_mag"}
    assert all(len(v) == n for v in stars.values())
    assert stars["hip"].dtype == np.int64
    assert np.all((stars["ra_deg"] >= 0) & (stars["ra_deg"] < 360))
    assert np.all(np.abs(stars["dec_deg"]) <= 90)
    assert stars["v_mag"].max() <= 7.5


@pytest.mark.parametrize("centre", [(10.0, 20.0, 3.0), (250.0, -60.0, 10.0), (0.5, 89.0, 5.0), (180.0, 0.0, 0.5)])
def test_cone_equals_brute_force(catalog, centre):
    ra, dec, radius = centre
    stars = catalog.stars()
    c = unit_vectors(np.array([ra]), np.array([dec]))[0]
    cos = unit_vectors(stars["ra_deg"], stars["dec_deg"]) @ c
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    # Stars within 1e-9 deg of the edge could go either way in floating point.
    sure = set(stars["hip"][angle < radius - 1e-9])
    maybe = set(stars["hip"][angle <= radius + 1e-9])
    found = catalog.cone(ra, dec, radius)
    got = set(found["hip"])
    assert sure <= got <= maybe
    assert np.all(np.diff(found["v_mag"]) >= 0), "brightest first"


def test_cone_magnitude_limit(catalog):
    all_ = catalog.cone(100.0, 30.0, 8.0)
    bright = catalog.cone(100.0, 30.0, 8.0, max_v=5.0)
    assert set(bright["hip"]) == set(all_["hip"][all_["v_mag"] <= 5.0])
    assert len(bright["hip"]) < len(all_["hip"])


def test_filter_and_propagate(catalog):
    bright = catalog.filter_magnitude(4.0)
    assert 0 < len(bright) < len(catalog)
    assert bright.stars()["v_mag"].max() <= 4.0
    # Groombridge 1830 (HIP 57939, V 6.4) moves 7.06 arcsec a year (pm 4.00, -5.81 arcsec/yr):
    # about 176 arcsec from J2000 to J2025 (to 2 %; its radial velocity changes it less).
    before = catalog.stars()
    after = catalog.propagate_to(2025.0).stars()
    i = int(np.nonzero(before["hip"] == 57939)[0][0])
    a = unit_vectors(before["ra_deg"][i : i + 1], before["dec_deg"][i : i + 1])[0]
    b = unit_vectors(after["ra_deg"][i : i + 1], after["dec_deg"][i : i + 1])[0]
    moved = np.degrees(np.arccos(np.clip(a @ b, -1, 1))) * 3600
    assert moved == pytest.approx(7.06 * 25.0, rel=0.02)


@pytest.mark.parametrize("args", [(0.0, 95.0, 1.0), (0.0, 0.0, -1.0), (float("nan"), 0.0, 1.0), (0.0, 0.0, 200.0)])
def test_bad_cones_are_errors(catalog, args):
    with pytest.raises(boresight.BoresightError):
        catalog.cone(*args)
