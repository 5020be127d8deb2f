"""Type stubs of the native module ``boresight._boresight`` (see ``boresight``)."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, os.PathLike]
_Floats = npt.ArrayLike

class BoresightError(ValueError):
    """A library error with the command line's message (file, line, field)."""

class Catalog:
    """A star catalogue at one epoch (the bundled Hipparcos catalogue to V 7.5)."""

    @staticmethod
    def bundled() -> Catalog:
        """The bundled Hipparcos catalogue (epoch J1991.25, to V 7.5)."""
    def __len__(self) -> int: ...
    @property
    def epoch_year(self) -> float:
        """Epoch of the positions, Julian year."""
    def filter_magnitude(self, max_v: float) -> Catalog:
        """The stars with V at most ``max_v``."""
    def propagate_to(self, epoch_year: float) -> Catalog:
        """The catalogue propagated to ``epoch_year`` by its proper motions."""
    def stars(self) -> Dict[str, np.ndarray]:
        """Every star: ``hip`` (int64), ``ra_deg``, ``dec_deg``, ``v_mag``."""
    def cone(
        self, ra_deg: float, dec_deg: float, radius_deg: float, max_v: float = ...
    ) -> Dict[str, np.ndarray]:
        """The stars within ``radius_deg`` of (``ra_deg``, ``dec_deg``) with V at most
        ``max_v``, brightest first: ``hip``, ``ra_deg``, ``dec_deg``, ``v_mag``."""

class Identification:
    """The result of identifying one frame."""

    status: str
    """``solved``, ``undetermined`` (stars identified, attitude looser than the stated accuracy:
    quaternion and covariance given, ``solved`` false), ``too_few_stars``, ``no_match`` or
    ``ambiguous``."""
    reason: Optional[str]
    """Why the frame was not solved (None when solved)."""
    residual_rms_arcsec: Optional[float]
    false_match_probability: Optional[float]
    basis: Optional[str]
    """``verified`` or ``unique_triangle`` for a solution."""
    candidates: int
    """Surviving interpretations of an ambiguous frame."""
    time_us: float
    """Wall time of the identification itself (as ``boresight identify``'s ``time_us``); from
    ``identify_many`` with the noise pooled, both passes."""
    sigma_px: float
    """The one-axis centroid noise the stars were given, pixels (the solver's ``sigma_px``,
    times the pooled bound when ``identify_many`` pooled the noise)."""
    @property
    def pooled_noise(self) -> Optional["PooledNoise"]:
        """The noise ``identify_many`` pooled over its frames (the same for every frame of the
        call); None from ``identify``, with ``pool_noise=False``, or with too few degrees of
        freedom."""
    @property
    def solved(self) -> bool: ...
    @property
    def quaternion(self) -> Optional[np.ndarray]:
        """ICRS -> camera, scalar first, shape (4,)."""
    @property
    def covariance(self) -> Optional[np.ndarray]:
        """Attitude error covariance, small rotation in the camera frame, rad^2, (3, 3)."""
    @property
    def matched(self) -> np.ndarray:
        """(k, 2) int64: ``[centroid index, HIP number]`` per matched star."""

class PooledNoise:
    """The centroid noise ``Solver.identify_many`` pooled over its frames."""

    factor: float
    """The pooled noise over the solver's ``sigma_px`` (point estimate)."""
    factor_bound: float
    """Its upper 95 % bound: the factor the second pass applied to every star's sigma."""
    sigma_px: float
    """``factor`` times the solver's ``sigma_px``, pixels."""
    sigma_px_bound: float
    """``factor_bound`` times the solver's ``sigma_px``, pixels."""
    dof: float
    """Degrees of freedom of the kept frames."""
    frames: int
    """Frames kept (identified from four or more verified stars)."""
    trimmed: int
    """Frames left out (chi-square above its 99.9 % quantile)."""

class Solver:
    """Star identification for one pinhole camera against the bundled catalogue."""

    def __init__(
        self,
        fov_deg: float,
        width_px: int,
        height_px: int,
        *,
        mag_limit: float = 6.5,
        epoch_year: float = 2025.0,
        sigma_px: float = 0.1,
        scale_sigma: float = 2e-5,
        k1: float = 0.0,
        k2: float = 0.0,
    ) -> None: ...
    def identify(
        self,
        centroids: _Floats,
        flux: Optional[_Floats] = None,
        prior: Optional[Tuple[_Floats, float]] = None,
    ) -> Identification:
        """Identifies one frame: ``centroids`` (n, 2) pixels brightest first, ``flux``
        (n,), ``prior`` ``(quaternion, radius_deg)``."""
    def identify_many(
        self,
        frames: Sequence[_Floats],
        fluxes: Optional[Sequence[Optional[_Floats]]] = None,
        priors: Optional[Sequence[Optional[Tuple[_Floats, float]]]] = None,
        threads: Optional[int] = None,
        pool_noise: bool = True,
    ) -> List[Identification]:
        """Identifies many frames (one camera's) on every core (or ``threads``), the GIL
        released: with ``pool_noise``, the noise pooled over the frames and every frame
        identified again with it (each result's ``pooled_noise``); without, frame by frame
        as ``identify``."""
    @property
    def focal_px(self) -> float: ...
    def database_stats(self) -> Tuple[int, int, int, int, float]:
        """Stars, pairs, triangles, heap bytes, build seconds."""

class PlateResult:
    """The result of a plate solve."""

    image: str
    @property
    def status(self) -> str: ...
    @property
    def solved(self) -> bool: ...
    @property
    def quaternion(self) -> Optional[np.ndarray]: ...
    @property
    def centre_deg(self) -> Optional[Tuple[float, float]]: ...
    @property
    def fov_deg(self) -> Optional[float]: ...
    @property
    def focal_px(self) -> Optional[float]: ...
    @property
    def residual_rms_arcsec(self) -> Optional[float]: ...
    @property
    def centroids(self) -> int: ...
    @property
    def shape_px(self) -> Tuple[int, int]: ...
    @property
    def matched(self) -> Dict[str, np.ndarray]:
        """``hip``, ``v_mag``, ``x``, ``y`` (pixels), ``residual_arcsec``."""
    @property
    def wcs(self) -> Optional[Dict[str, Union[bool, int, float, str]]]:
        """The FITS WCS header of the solution (TAN, or TAN-SIP with the fitted distortion),
        as ``boresight solve-image --wcs`` writes it; ``None`` when not solved."""
    @property
    def wcs_source(self) -> str: ...

def solve_image(
    image: Union[_Path, np.ndarray],
    fov_deg: Optional[float] = None,
    *,
    fov_tolerance: float = 0.1,
    fov_min_deg: float = 5.0,
    fov_max_deg: float = 20.0,
    epoch_year: float = 2025.0,
    mag_limit: float = 6.5,
    match_mag_limit: float = 7.5,
    sigma_px: float = 0.15,
) -> PlateResult:
    """Plate-solves a PNG/TIFF path or a 2-D uint8/uint16 array."""

class Calibration:
    """The native calibration (``boresight.Calibration`` wraps it)."""

    @staticmethod
    def fit(
        system: _Path,
        tracker: _Floats,
        encoders: _Floats,
        camera: _Floats,
        model: str = "full",
        *,
        time_s: Optional[_Floats] = None,
        frame_id: Optional[List[int]] = None,
        terms: List[str] = ...,
        tracker_sigma_arcsec: Optional[_Floats] = None,
        camera_sigma_arcsec: Optional[_Floats] = None,
    ) -> Calibration: ...
    @staticmethod
    def fit_file(
        system: _Path, telemetry: _Path, model: str = "full", *, terms: List[str] = ...
    ) -> Calibration: ...
    @staticmethod
    def fit_csv_text(
        system: _Path,
        text: str,
        model: str = "full",
        *,
        source_name: str = "<dataframe>",
        terms: List[str] = ...,
    ) -> Calibration: ...
    @staticmethod
    def from_json(
        text: str, system: Optional[_Path] = None, *, source_name: str = "<json>"
    ) -> Calibration: ...
    @staticmethod
    def from_file(path: _Path, system: Optional[_Path] = None) -> Calibration: ...
    def to_json(self) -> str: ...
    def to_ron(self) -> str: ...
    @property
    def model(self) -> str: ...
    @property
    def parameters(self) -> Dict[str, float]: ...
    @property
    def sigmas(self) -> Dict[str, Optional[float]]: ...
    @property
    def covariance(self) -> Optional[np.ndarray]: ...
    @property
    def summary(self) -> Dict[str, Any]: ...
    @property
    def residuals(self) -> Dict[str, np.ndarray]: ...
    @property
    def gimbal_range(self) -> Optional[Dict[str, Tuple[float, float]]]:
        """The gimbal angles the calibration's used frames span, degrees (``None``: older file)."""
    def predict(
        self, tracker: _Floats, encoders: _Floats, time_s: Optional[_Floats] = None
    ) -> Dict[str, np.ndarray]: ...

def run_campaign(
    scenario: _Path,
    *,
    out: Optional[_Path] = None,
    frames: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    export_telemetry: Optional[_Path] = None,
    force: bool = True,
) -> Dict[str, Any]: ...
