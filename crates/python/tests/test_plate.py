"""solve_image: an image rendered here in NumPy (stars as Gaussian spots at the projected
catalogue positions) is solved at its attitude; the WCS maps the matched stars onto their
centroids (a gnomonic projection written here, and astropy's when it is installed); the WCS is the
header the command line's `solve-image --wcs` writes for the same image."""

import os
import pathlib

import numpy as np
import pytest

import boresight
from conftest import cli, fields, quat_angle_arcsec, unit_vectors

FOV, W, H = 8.0, 1024, 768


def render(field, width, height, seed=5):
    """16-bit image: background 200 with noise, each star a Gaussian of sigma 1.2 px."""
    rng = np.random.default_rng(seed)
    img = 200.0 + rng.normal(scale=3.0, size=(height, width))
    yy, xx = np.mgrid[0:height, 0:width] + 0.5  # pixel centres at i + 0.5
    for (x, y), v in zip(field.exact, field.v_mag):
        amp = 40000.0 * 10 ** (-0.4 * (v - 2.0))
        amp = min(amp, 50000.0)
        r = 8
        sl = (slice(max(0, int(y) - r), int(y) + r), slice(max(0, int(x) - r), int(x) + r))
        img[sl] += amp * np.exp(-((xx[sl] - x) ** 2 + (yy[sl] - y) ** 2) / (2 * 1.2**2))
    return np.clip(img, 0, 65535).astype(np.uint16)


@pytest.fixture(scope="module")
def solved():
    field = fields(1, fov_deg=FOV, width=W, height=H, mag_limit=6.5, sigma_px=0.0, seed=11, min_stars=12)[0]
    return field, boresight.solve_image(render(field, W, H), fov_deg=FOV)


def test_a_rendered_image_is_solved_at_its_attitude(solved):
    field, r = solved
    assert r.status == "solved" and r.solved, r
    assert r.shape_px == (W, H)
    # Centre within 30 arcsec (the plate-solving target) and the field to 0.1 %.
    assert quat_angle_arcsec(r.quaternion, field.q) < 30.0
    assert r.fov_deg == pytest.approx(FOV, rel=1e-3)
    m = r.matched
    assert len(m["hip"]) >= 10
    assert set(m["hip"]) <= set(field.hip)


def gnomonic_pixels(wcs, ra_deg, dec_deg):
    """FITS pixel coordinates of (ra, dec) under a TAN header: the standard coordinates at
    CRVAL, then the inverse of the CD matrix (Calabretta & Greisen 2002, written here)."""
    a0, d0 = np.radians(wcs["CRVAL1"]), np.radians(wcs["CRVAL2"])
    a, d = np.radians(ra_deg), np.radians(dec_deg)
    cos_c = np.sin(d0) * np.sin(d) + np.cos(d0) * np.cos(d) * np.cos(a - a0)
    xi = np.cos(d) * np.sin(a - a0) / cos_c
    eta = (np.cos(d0) * np.sin(d) - np.sin(d0) * np.cos(d) * np.cos(a - a0)) / cos_c
    cd = np.array([[wcs["CD1_1"], wcs["CD1_2"]], [wcs["CD2_1"], wcs["CD2_2"]]])
    uv = np.linalg.solve(cd, np.degrees(np.stack([xi, eta])))
    return uv[0] + wcs["CRPIX1"], uv[1] + wcs["CRPIX2"]


def test_the_wcs_maps_the_stars_onto_their_centroids(solved):
    _, r = solved
    wcs = r.wcs
    assert r.wcs_source == "plate-fit"
    # A pinhole image: the principal point is undetermined at 8 degrees and held at the
    # centre; k1 is determined (its sigma at the corner is 0.1 px), so it is kept and written
    # as SIP terms, consistent with zero (about 0.35 sigma): the plain TAN projection below
    # still maps the stars within a pixel.
    assert (wcs["CTYPE1"], wcs["CTYPE2"]) in (("RA---TAN", "DEC--TAN"), ("RA---TAN-SIP", "DEC--TAN-SIP"))
    assert (wcs["CRPIX1"], wcs["CRPIX2"]) == (W / 2 + 0.5, H / 2 + 0.5)
    assert (wcs["NAXIS"], wcs["NAXIS1"], wcs["NAXIS2"]) == (2, W, H)
    assert (wcs["CRVAL1"], wcs["CRVAL2"]) == pytest.approx(r.centre_deg, abs=1e-9)
    stars = boresight.Catalog.bundled().propagate_to(2025.0).stars()
    index = {h: i for i, h in enumerate(stars["hip"])}
    i = np.array([index[h] for h in r.matched["hip"]])
    px, py = gnomonic_pixels(wcs, stars["ra_deg"][i], stars["dec_deg"][i])
    # FITS pixel = our coordinate + 0.5; the centroids sit within a few tenths of a pixel.
    err = np.hypot(px - (r.matched["x"] + 0.5), py - (r.matched["y"] + 0.5))
    assert err.max() < 1.0, err


def test_astropy_reads_the_wcs_the_same_way(solved):
    astropy_wcs = pytest.importorskip("astropy.wcs", reason="astropy is not installed (optional)")
    _, r = solved
    w = astropy_wcs.WCS(r.wcs)
    stars = boresight.Catalog.bundled().propagate_to(2025.0).stars()
    index = {h: i for i, h in enumerate(stars["hip"])}
    i = np.array([index[h] for h in r.matched["hip"]])
    # origin 1: FITS pixel numbers.
    px, py = w.all_world2pix(stars["ra_deg"][i], stars["dec_deg"][i], 1)
    err = np.hypot(px - (r.matched["x"] + 0.5), py - (r.matched["y"] + 0.5))
    assert err.max() < 1.0, err


def write_fits(path, image):
    """A 16-bit FITS primary image, written here: BITPIX 16 with BZERO 32768 (unsigned), rows
    in the array's order (FITS row j is the array's row j - 1, as the project reads them)."""
    cards = [
        "SIMPLE  =                    T",
        "BITPIX  =                   16",
        "NAXIS   =                    2",
        f"NAXIS1  = {image.shape[1]:>20}",
        f"NAXIS2  = {image.shape[0]:>20}",
        "BZERO   =              32768.0",
        "BSCALE  =                  1.0",
        "END",
    ]
    header = "".join(c.ljust(80) for c in cards).encode("ascii")
    header += b" " * (-len(header) % 2880)
    data = (image.astype(np.int32) - 32768).astype(">i2").tobytes()
    data += b"\0" * (-len(data) % 2880)
    path.write_bytes(header + data)


def fits_cards(path):
    """The keyword = value cards of a header-only FITS file, values as Python types."""
    raw = path.read_bytes()
    out = {}
    for i in range(0, len(raw), 80):
        card = raw[i : i + 80].decode("ascii")
        key = card[:8].strip()
        if key == "END":
            break
        if card[8:10] != "= ":
            continue
        value = card[10:].split(" /")[0].strip()
        if value.startswith("'"):
            out[key] = value.strip("'").strip()
        elif value in ("T", "F"):
            out[key] = value == "T"
        elif any(ch in value for ch in ".E"):
            out[key] = float(value)
        else:
            out[key] = int(value)
    return out


def test_the_wcs_is_the_command_lines(solved, tmp_path):
    field, from_array = solved
    image = tmp_path / "field.fits"
    write_fits(image, render(field, W, H))
    r = boresight.solve_image(str(image), fov_deg=FOV)
    assert r.solved
    # The same pixels by path and by array: the same solution.
    assert quat_angle_arcsec(r.quaternion, from_array.quaternion) < 1e-6
    cli("solve-image", str(image), "--fov-deg", str(FOV), "--out", str(tmp_path / "s.json"))
    header = fits_cards(tmp_path / "s.wcs")
    assert header["NAXIS"] == 0  # the command line's file is header-only
    wcs = r.wcs
    for key, value in header.items():
        if key in ("SIMPLE", "BITPIX", "NAXIS", "EXTEND"):
            continue
        # Reals are written with 17 significant digits: they read back to the bit.
        assert wcs[key] == value, key
    assert set(wcs) - set(header) == {"NAXIS1", "NAXIS2"}


def test_uint8_arrays_and_unsolvable_images():
    flat = np.full((200, 300), 10, dtype=np.uint8)
    r = boresight.solve_image(flat, fov_deg=5.0)
    assert r.status == "too_few_stars" and not r.solved
    assert r.wcs is None and r.quaternion is None
    assert len(r.matched["hip"]) == 0


def test_bad_images_are_errors(tmp_path):
    with pytest.raises(boresight.BoresightError, match="expected a path or a 2-D uint8 or uint16 array"):
        boresight.solve_image(np.zeros((10, 10), dtype=np.float32))
    missing = tmp_path / "missing.png"
    with pytest.raises(boresight.BoresightError, match="missing.png"):
        boresight.solve_image(missing)
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"not an image at all")
    with pytest.raises(boresight.BoresightError, match="garbage.png"):
        boresight.solve_image(str(garbage), fov_deg=5.0)
    with pytest.raises(boresight.BoresightError, match="fov_tolerance"):
        boresight.solve_image(np.zeros((10, 10), dtype=np.uint16), fov_deg=5.0, fov_tolerance=2.0)


def real_sky_dir():
    d = os.environ.get("BORESIGHT_REAL_SKY")
    return pathlib.Path(d) if d else pathlib.Path(__file__).resolve().parents[4] / "shared" / "real-sky"


def test_a_real_sky_image_from_its_path():
    d = real_sky_dir()
    if not (d / "reference.json").is_file():
        pytest.skip(f"no real-sky images in {d} (set BORESIGHT_REAL_SKY)")
    import json

    name, ref = next(iter(json.loads((d / "reference.json").read_text())["images"].items()))
    r = boresight.solve_image(d / name, fov_deg=ref["fov_horizontal_deg"])
    assert r.solved, r
    c = unit_vectors(np.array([r.centre_deg[0], ref["centre_ra_deg"]]), np.array([r.centre_deg[1], ref["centre_dec_deg"]]))
    # The reference solution's centre within 30 arcsec (docs/starid.md's target).
    assert np.degrees(np.arccos(min(1.0, c[0] @ c[1]))) * 3600 < 30.0
