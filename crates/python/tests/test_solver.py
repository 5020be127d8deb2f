"""Solver: identification of fields simulated here in NumPy (truth known), its statuses,
priors, errors, and identify_many against identify."""

import threading

import numpy as np
import pytest

import boresight
from conftest import fields, quat_angle_arcsec, quat_to_matrix

FOV, W, H = 10.0, 1024, 1024


def boresight_error_arcsec(a, b):
    """Angle between the camera +z axes (in ICRS) of two attitudes, arcsec."""
    za, zb = quat_to_matrix(a)[2], quat_to_matrix(b)[2]
    return float(np.degrees(np.arccos(min(1.0, za @ zb))) * 3600)


@pytest.fixture(scope="module")
def solver():
    return boresight.Solver(FOV, W, H, mag_limit=6.5, sigma_px=0.1)


@pytest.fixture(scope="module")
def frames():
    return fields(8, fov_deg=FOV, width=W, height=H, mag_limit=6.0, sigma_px=0.1, seed=7)


def test_identify_recovers_the_attitude_and_the_stars(solver, frames):
    for f in frames:
        r = solver.identify(f.centroids)
        assert r.status == "solved" and r.solved and r.reason is None
        # 0.1 px noise at 35 arcsec/px over >= 6 stars: the boresight to a few arcsec (20 is
        # 4x that), the roll about it to tens (120 is still 30x below a false match's error,
        # the 0.1 deg of SolutionCheck).
        assert boresight_error_arcsec(r.quaternion, f.q) < 20.0
        assert quat_angle_arcsec(r.quaternion, f.q) < 120.0
        assert r.quaternion[0] >= 0  # scalar first, w >= 0
        m = r.matched
        assert m.dtype == np.int64 and m.shape[1] == 2 and len(m) >= 3
        np.testing.assert_array_equal(m[:, 1], f.hip[m[:, 0]])


def test_covariance_contains_the_error(solver, frames):
    for f in frames:
        r = solver.identify(f.centroids)
        c = r.covariance
        assert c.shape == (3, 3)
        np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-20)
        assert np.all(np.linalg.eigvalsh(c) > 0)
        # The error as a small rotation in the camera frame: M_err = M_est M_true^T.
        e = quat_to_matrix(r.quaternion) @ quat_to_matrix(f.q).T
        phi = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
        # Mahalanobis^2 of a 3-D Gaussian exceeds 25 with probability 1.5e-5.
        assert phi @ np.linalg.solve(c, phi) < 25.0


def test_flux_and_prior(solver, frames):
    f = frames[0]
    with_flux = solver.identify(f.centroids, flux=f.flux)
    assert with_flux.solved
    assert boresight_error_arcsec(with_flux.quaternion, f.q) < 20.0
    near = solver.identify(f.centroids, prior=(f.q, 1.0))
    assert near.solved and boresight_error_arcsec(near.quaternion, f.q) < 20.0
    # A prior 30 degrees away with a 1 degree cone excludes the true attitude.
    turn = np.array([np.cos(np.radians(15)), np.sin(np.radians(15)), 0.0, 0.0])
    w1, x1, y1, z1 = turn
    w2, x2, y2, z2 = f.q
    far = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                    w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    refused = solver.identify(f.centroids, prior=(far, 1.0))
    assert not refused.solved and refused.reason


def test_statuses_of_frames_that_cannot_be_solved(solver):
    two = solver.identify([[100.0, 100.0], [500.0, 600.0]])
    assert two.status == "too_few_stars" and two.quaternion is None and two.covariance is None
    assert "2 stars" in two.reason
    assert two.matched.shape == (0, 2)
    rng = np.random.default_rng(3)
    noise = solver.identify(rng.uniform(0, 1024, size=(12, 2)))
    assert noise.status in ("no_match", "ambiguous") and noise.reason


def test_bad_input_is_an_exception_not_a_crash(solver):
    with pytest.raises(boresight.BoresightError, match=r"centroids: expected an array of shape \(n, 2\)"):
        solver.identify(np.zeros((5, 3)))
    with pytest.raises(boresight.BoresightError, match="flux: 2 values for 3 centroids"):
        solver.identify(np.zeros((3, 2)), flux=[1.0, 2.0])
    with pytest.raises(boresight.BoresightError, match="prior"):
        solver.identify(np.zeros((3, 2)), prior=([1.0, 0, 0, 0], -1.0))
    with pytest.raises(boresight.BoresightError, match="prior quaternion"):
        solver.identify(np.zeros((3, 2)), prior=([2.0, 0, 0, 0], 1.0))
    with pytest.raises(boresight.BoresightError):
        solver.identify([[np.nan, 1.0], [2.0, 3.0], [4.0, 5.0]])
    with pytest.raises(boresight.BoresightError):
        boresight.Solver(0.0, 1024, 1024)
    with pytest.raises(boresight.BoresightError, match="sigma_px"):
        boresight.Solver(10.0, 1024, 1024, sigma_px=-1.0)


@pytest.mark.parametrize("threads", [None, 1, 2])
def test_identify_many_equals_identify(solver, frames, threads):
    # Without pooling, frame by frame: bit for bit the answers of `identify`.
    inputs = [f.centroids for f in frames] + [np.zeros((2, 2))]
    fluxes = [f.flux for f in frames] + [None]
    many = solver.identify_many(inputs, fluxes=fluxes, threads=threads, pool_noise=False)
    assert len(many) == len(inputs)
    for x, flux, r in zip(inputs, fluxes, many):
        one = solver.identify(x, flux=flux)
        assert r.status == one.status
        assert r.pooled_noise is None and r.sigma_px == 0.1
        if one.solved:
            np.testing.assert_array_equal(r.quaternion, one.quaternion)
            np.testing.assert_array_equal(r.matched, one.matched)


@pytest.fixture(scope="module")
def noisy():
    # 0.5 px of centroid noise, 5 times the solver's 0.1 px; 3 or more stars to V 6 in the
    # 10 degree field (a few hundred frames: a second or two).
    return fields(300, fov_deg=FOV, width=W, height=H, mag_limit=6.0, sigma_px=0.5, seed=18, min_stars=3)


@pytest.mark.parametrize("threads", [1, 2])
def test_identify_many_pools_the_noise_and_solves_more(solver, noisy, threads):
    # Oracle: the noise put in, 0.5 px = 5 times the 0.1 px given. Pooled over the frames of
    # 4 or more stars (thousands of degrees of freedom, a standard error near 1 %), the factor
    # is within 5 % of 5; identified again at the pool's bound, more frames are solved than
    # frame by frame (measured 2026-12-25: see docs/python.md), every one with stars of its
    # field (two stars of a close pair may trade centroids at 0.5 px) and its true attitude
    # to 120 arcsec (0.5 px is 18 arcsec a star).
    inputs = [f.centroids for f in noisy]
    alone = solver.identify_many(inputs, threads=threads, pool_noise=False)
    pooled = solver.identify_many(inputs, threads=threads)
    assert len(pooled) == len(alone) == len(inputs)
    p = pooled[0].pooled_noise
    assert p is not None and all(r.pooled_noise is not None for r in pooled)
    assert abs(p.factor - 5.0) < 0.25, p
    assert p.factor < p.factor_bound < 1.05 * p.factor and p.dof >= 100 and p.frames >= 20, p
    assert abs(p.sigma_px - 0.1 * p.factor) < 1e-12 and abs(pooled[0].sigma_px - p.sigma_px_bound) < 1e-12
    assert p.frames + p.trimmed <= len(inputs)
    n_alone = sum(r.solved for r in alone)
    n_pooled = sum(r.solved for r in pooled)
    print(f"0.5 px given 0.1 px, {len(inputs)} frames: solved {n_alone} alone, {n_pooled} pooled; {p!r}")
    assert n_pooled >= n_alone + 0.1 * len(inputs), (n_alone, n_pooled)
    for f, r in zip(noisy, pooled):
        if r.status in ("solved", "undetermined"):
            assert set(r.matched[:, 1]) <= set(f.hip), (r.matched, f.hip)
            assert boresight_error_arcsec(r.quaternion, f.q) < 120.0


def test_pooling_at_the_given_noise_changes_no_answer(solver, frames):
    # Frames at the 0.1 px the solver is given: the pool finds 1 (within 20 %: 8 frames, about
    # a hundred degrees of freedom), or too few degrees of freedom for a pool; either way
    # every frame keeps its status and its stars, and its attitude to within its own sigma.
    inputs = [f.centroids for f in frames] * 2
    pooled = solver.identify_many(inputs)
    p = pooled[0].pooled_noise
    assert p is None or abs(p.factor - 1.0) < 0.2, p
    for x, r in zip(inputs, pooled):
        one = solver.identify(x)
        assert r.status == one.status
        np.testing.assert_array_equal(r.matched, one.matched)
        assert quat_angle_arcsec(r.quaternion, one.quaternion) < 10.0


def test_every_array_layout_gives_the_same_answer(solver, frames):
    # float64 C-contiguous arrays are copied directly; every other layout (Fortran order, a
    # strided view, lists) goes through NumPy's conversion: the same frame, the same
    # answer, bit for bit (and a read-only array is read like any other).
    f = next(f for f in frames if len(f.centroids) >= 6)
    c, flux = f.centroids, f.flux
    wide = np.zeros((len(c), 4))
    wide[:, ::2] = c
    # (The Fortran-ordered array once came back with its columns interleaved: NumPy calls
    # it contiguous too.)
    layouts = [
        np.asfortranarray(c),
        wide[:, ::2],
        c.tolist(),
        np.array(c, order="C", copy=True),
    ]
    layouts[-1].flags.writeable = False
    reference = solver.identify(c, flux=flux)
    assert reference.solved
    for x in layouts:
        for r in (solver.identify(x, flux=list(flux)), solver.identify_many([x], fluxes=[flux[::1]])[0]):
            assert r.status == reference.status
            np.testing.assert_array_equal(r.quaternion, reference.quaternion)
            np.testing.assert_array_equal(r.matched, reference.matched)
    # A strided flux view is read as its values, not as the memory under it.
    strided = np.repeat(flux, 2)[::2]
    np.testing.assert_array_equal(
        solver.identify(c, flux=strided).quaternion, reference.quaternion
    )


def test_time_us_is_the_identification_inside_the_call(solver, frames):
    # One thread: each frame's identification lies inside the call, so their times sum to
    # less than its wall time (a property of the clock, not a speed).
    import time

    inputs = [f.centroids for f in frames] * 20
    start = time.perf_counter()
    results = solver.identify_many(inputs, threads=1)
    wall_us = (time.perf_counter() - start) * 1e6
    times = np.array([r.time_us for r in results])
    assert np.all(np.isfinite(times)) and np.all(times > 0.0)
    assert times.sum() < wall_us
    assert solver.identify(inputs[0]).time_us > 0.0


def test_identify_many_errors_name_the_frame(solver, frames):
    with pytest.raises(boresight.BoresightError, match="fluxes: 1 entries for 2 frames"):
        solver.identify_many([frames[0].centroids, frames[1].centroids], fluxes=[None])
    with pytest.raises(boresight.BoresightError, match="frame 1"):
        solver.identify_many([frames[0].centroids, np.zeros((4, 3))])
    with pytest.raises(boresight.BoresightError, match="frame 0"):
        solver.identify_many([[[np.nan, 0.0], [1.0, 1.0], [2.0, 2.0]]])


def test_identify_many_releases_the_gil(solver, frames):
    work = [f.centroids for f in frames] * 300
    started, done = threading.Event(), threading.Event()

    def run():
        started.set()
        solver.identify_many(work)
        done.set()

    worker = threading.Thread(target=run)
    count = 0
    worker.start()
    started.wait()
    while not done.is_set():
        count += 1
    worker.join()
    # Holding the GIL, the native call would not let this loop run while it works (the
    # worker keeps the GIL from `started.set()` into the call); released, the loop runs
    # throughout the 2,400 identifications (tens of thousands of iterations at least).
    assert count > 5000
