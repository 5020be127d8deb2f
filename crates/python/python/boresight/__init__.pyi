"""Type stubs of ``boresight`` (the package; its native part is ``_boresight.pyi``)."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._boresight import (
    BoresightError as BoresightError,
    Catalog as Catalog,
    Identification as Identification,
    PlateResult as PlateResult,
    PooledNoise as PooledNoise,
    Solver as Solver,
    solve_image as solve_image,
)

__version__: str
TELEMETRY_COLUMNS: Tuple[str, ...]

_Path = Union[str, os.PathLike]

class Calibration:
    """A calibration: parameters, covariance, residuals, predictions and its file."""

    @staticmethod
    def fit(
        system: _Path,
        tracker: Any,
        encoders: Optional[npt.ArrayLike] = None,
        camera: Optional[npt.ArrayLike] = None,
        model: str = "full",
        *,
        time_s: Optional[npt.ArrayLike] = None,
        frame_id: Optional[npt.ArrayLike] = None,
        terms: Sequence[str] = (),
        tracker_sigma_arcsec: Optional[npt.ArrayLike] = None,
        camera_sigma_arcsec: Optional[npt.ArrayLike] = None,
    ) -> Calibration:
        """Calibrates on arrays, a pandas DataFrame of the telemetry CSV's columns, or a
        telemetry CSV path."""
    @staticmethod
    def from_json(text: str, system: Optional[_Path] = None) -> Calibration: ...
    @staticmethod
    def from_file(path: _Path, system: Optional[_Path] = None) -> Calibration: ...
    def to_json(self) -> str: ...
    def to_ron(self) -> str: ...
    @property
    def model(self) -> str: ...
    @property
    def parameters(self) -> Dict[str, float]:
        """Estimated parameters by name, arcsec."""
    @property
    def sigmas(self) -> Dict[str, Optional[float]]: ...
    @property
    def covariance(self) -> Optional[np.ndarray]:
        """arcsec^2, in the order of ``parameters``."""
    @property
    def summary(self) -> Dict[str, Any]: ...
    @property
    def residuals(self) -> Any:
        """A DataFrame when pandas is installed, else a dict of arrays."""
    @property
    def gimbal_range(self) -> Optional[Dict[str, Tuple[float, float]]]: ...
    def predict(
        self,
        tracker: npt.ArrayLike,
        encoders: npt.ArrayLike,
        time_s: Optional[npt.ArrayLike] = None,
    ) -> Dict[str, np.ndarray]: ...

class CampaignResult:
    summary: Dict[str, Any]
    frames: Any
    """A DataFrame when pandas is installed, else a dict of arrays."""
    folder: Optional[str]

def run_campaign(
    scenario: _Path,
    *,
    out: Optional[_Path] = None,
    frames: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    export_telemetry: Optional[_Path] = None,
    force: bool = True,
    dataframe: Optional[bool] = None,
) -> CampaignResult: ...
