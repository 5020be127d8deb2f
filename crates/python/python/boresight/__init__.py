"""boresight: calibrate a gimballed camera's optical axis from the stars.

The library behind the ``boresight`` command line, with NumPy arrays in and out:

- :class:`Catalog`: the bundled Hipparcos catalogue and its cone search.
- :class:`Solver`: star identification of centroid lists, one frame (:meth:`Solver.identify`)
  or many on every core with the GIL released (:meth:`Solver.identify_many`, the centroid
  noise pooled over the frames: :class:`PooledNoise`).
- :func:`solve_image`: plate solving of an image, with its FITS WCS header (TAN or TAN-SIP, as the command line writes it) as a dict.
- :class:`Calibration`: fit the full chain model (or the two-angle or the paper's) on
  telemetry arrays or a pandas DataFrame, predict, and read and write the calibration files
  the command line writes.
- :func:`run_campaign`: a planning campaign (a scenario file or a bundled preset), its summary
  and frame table.

Conventions are the project's (``docs/conventions.md``): quaternions scalar first
``(w, x, y, z)``, ICRS -> frame; angles a person sets in degrees; pixels with x right and y
down from the image's top-left corner (pixel ``i`` is centred at ``i + 0.5``). Errors are
:class:`BoresightError` (a ``ValueError``) with the command line's message.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from . import _boresight
from ._boresight import (
    BoresightError,
    Catalog,
    Identification,
    PlateResult,
    PooledNoise,
    Solver,
    solve_image,
)

__version__ = _boresight.__version__

__all__ = [
    "BoresightError",
    "Calibration",
    "CampaignResult",
    "Catalog",
    "Identification",
    "PlateResult",
    "PooledNoise",
    "Solver",
    "TELEMETRY_COLUMNS",
    "run_campaign",
    "solve_image",
]

#: The telemetry CSV's columns (``docs/telemetry.md``), as a DataFrame given to
#: :meth:`Calibration.fit` must name them.
TELEMETRY_COLUMNS = (
    "time_s",
    "frame_id",
    "tracker_qw",
    "tracker_qx",
    "tracker_qy",
    "tracker_qz",
    "outer_deg",
    "inner_deg",
    "camera_qw",
    "camera_qx",
    "camera_qy",
    "camera_qz",
)


def _is_dataframe(value: Any) -> bool:
    return type(value).__name__ == "DataFrame" and hasattr(value, "to_csv")


class Calibration:
    """A calibration: parameters with their covariance, the frames' residuals, predictions,
    and the calibration file the command line writes (``calibration.json``/``.ron``).

    Make one with :meth:`fit` or read one with :meth:`from_json` / :meth:`from_file`.
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_boresight.Calibration") -> None:
        self._native = native

    @staticmethod
    def fit(
        system: Union[str, os.PathLike],
        tracker: Any,
        encoders: Any = None,
        camera: Any = None,
        model: str = "full",
        *,
        time_s: Any = None,
        frame_id: Any = None,
        terms: Sequence[str] = (),
        tracker_sigma_arcsec: Any = None,
        camera_sigma_arcsec: Any = None,
    ) -> "Calibration":
        """Calibrates ``model`` (``"full"``, ``"two-angle"`` or ``"paper"``).

        ``system`` is the system file's path. The telemetry is either

        - arrays: ``tracker`` (n, 4) ICRS -> star tracker quaternions, scalar first;
          ``encoders`` (n, 2) outer and inner angles, degrees; ``camera`` (n, 4) ICRS ->
          camera quaternions, a row of NaN where the camera did not solve; optional
          ``time_s`` (n,) and ``frame_id`` (n,) (default: the row index), and per-row
          sigmas ``tracker_sigma_arcsec``, ``camera_sigma_arcsec`` (n, 3: x, y, roll),
          both or neither (default: the system file's);
        - a pandas DataFrame with the telemetry CSV's columns (:data:`TELEMETRY_COLUMNS`, and
          optionally its sigma columns) as ``tracker``, the other arguments left out;
        - a telemetry CSV file's path as ``tracker``.

        ``terms``: the full model's optional terms (``encoder-scale``, ``once-per-rev``,
        ``camera-offset``, ``tracker-offset``, ``breathing``, ``breathing2``). The rows get
        the telemetry reader's checks; an error names the row as the line ``row + 2`` of the
        CSV the arrays stand for (the header is line 1).
        """
        terms = list(terms)
        if _is_dataframe(tracker):
            if encoders is not None or camera is not None:
                raise BoresightError(
                    "fit: give a DataFrame alone, or the tracker, encoders and camera arrays"
                )
            text = tracker.to_csv(index=False, float_format=None)
            return Calibration(
                _boresight.Calibration.fit_csv_text(
                    system, text, model, source_name="<dataframe>", terms=terms
                )
            )
        if isinstance(tracker, (str, os.PathLike)):
            return Calibration(
                _boresight.Calibration.fit_file(system, tracker, model, terms=terms)
            )
        if encoders is None or camera is None:
            raise BoresightError("fit: give the tracker, encoders and camera arrays")
        ids = None if frame_id is None else [int(v) for v in np.asarray(frame_id).ravel()]
        return Calibration(
            _boresight.Calibration.fit(
                system,
                tracker,
                encoders,
                camera,
                model,
                time_s=time_s,
                frame_id=ids,
                terms=terms,
                tracker_sigma_arcsec=tracker_sigma_arcsec,
                camera_sigma_arcsec=camera_sigma_arcsec,
            )
        )

    @staticmethod
    def from_json(
        text: str, system: Optional[Union[str, os.PathLike]] = None
    ) -> "Calibration":
        """A calibration from a calibration file's text (JSON, or RON), checked as
        ``boresight predict`` checks it. ``system`` (the system file's path) is needed for
        :meth:`predict`."""
        return Calibration(_boresight.Calibration.from_json(text, system))

    @staticmethod
    def from_file(
        path: Union[str, os.PathLike], system: Optional[Union[str, os.PathLike]] = None
    ) -> "Calibration":
        """A calibration read from ``calibration.json`` or ``calibration.ron``."""
        return Calibration(_boresight.Calibration.from_file(path, system))

    def to_json(self) -> str:
        """The calibration file as JSON: what ``boresight calibrate`` writes."""
        return self._native.to_json()

    def to_ron(self) -> str:
        """The calibration file as RON (``calibration.ron``)."""
        return self._native.to_ron()

    @property
    def model(self) -> str:
        """``full``, ``two-angle`` or ``paper``."""
        return self._native.model

    @property
    def parameters(self) -> Dict[str, float]:
        """The estimated parameters by name, arcsec."""
        return self._native.parameters

    @property
    def sigmas(self) -> Dict[str, Optional[float]]:
        """The parameters' 1-sigma by name, arcsec (None: not determined by the poses)."""
        return self._native.sigmas

    @property
    def covariance(self) -> Optional[np.ndarray]:
        """The parameters' covariance, arcsec^2, in the order of :attr:`parameters`."""
        return self._native.covariance

    @property
    def summary(self) -> Dict[str, Any]:
        """Residual statistics and frame counts."""
        return self._native.summary

    @property
    def residuals(self) -> Any:
        """The frames' residuals (a calibration fitted here): ``frame_id``, ``time_s``,
        ``outer_deg``, ``inner_deg``, ``residual_arcsec`` (n, 3: x, y, roll), ``weight``; a
        DataFrame when pandas is installed (the residual as columns ``residual_x_arcsec``,
        ``residual_y_arcsec``, ``residual_roll_arcsec``), else a dict of arrays."""
        columns = self._native.residuals
        try:
            import pandas as pd
        except ImportError:
            return columns
        r = columns.pop("residual_arcsec")
        columns["residual_x_arcsec"] = r[:, 0]
        columns["residual_y_arcsec"] = r[:, 1]
        columns["residual_roll_arcsec"] = r[:, 2]
        return pd.DataFrame(columns)

    def predict(self, tracker: Any, encoders: Any, time_s: Any = None) -> Dict[str, np.ndarray]:
        """The camera attitude at poses: ``tracker`` (n, 4), ``encoders`` (n, 2) degrees,
        ``time_s`` (n,) for a model with time terms. Returns ``quaternion`` (n, 4, ICRS ->
        camera, scalar first), ``boresight_sigma_arcsec`` and ``roll_sigma_arcsec`` (n,), and
        ``outside_range_deg`` (n,): how far each pose lies beyond :attr:`gimbal_range` (0
        inside; NaN for a calibration file without a range)."""
        return self._native.predict(tracker, encoders, time_s)

    @property
    def gimbal_range(self) -> Optional[Dict[str, Any]]:
        """The gimbal angles of the frames the calibration used, degrees:
        ``{"outer_deg": (from, to), "inner_deg": (from, to)}`` (``None`` for a file written
        before it was recorded)."""
        return self._native.gimbal_range

    def __repr__(self) -> str:
        return repr(self._native)


class CampaignResult:
    """A finished campaign: ``summary`` (``summary.json`` as a dict), ``frames`` (the frame
    table ``frames.csv``: a DataFrame when pandas is installed, else a dict of NumPy arrays,
    text columns as lists) and ``folder`` (None when it was temporary)."""

    __slots__ = ("summary", "frames", "folder")

    def __init__(self, summary: Dict[str, Any], frames: Any, folder: Optional[str]) -> None:
        self.summary = summary
        self.frames = frames
        self.folder = folder

    def __repr__(self) -> str:
        n = len(self.frames) if _is_dataframe(self.frames) else len(next(iter(self.frames.values()), []))
        return f"CampaignResult({self.summary.get('name', '?')!r}, {n} frames, folder={self.folder!r})"


def run_campaign(
    scenario: Union[str, os.PathLike],
    *,
    out: Optional[Union[str, os.PathLike]] = None,
    frames: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    export_telemetry: Optional[Union[str, os.PathLike]] = None,
    force: bool = True,
    dataframe: Optional[bool] = None,
) -> CampaignResult:
    """Runs a planning campaign as ``boresight campaign`` does.

    ``scenario`` is a scenario file's path or a bundled preset's name (``"paper-3.3.1"``).
    The outputs go to ``out/<scenario name>/`` (a temporary folder when ``out`` is None).
    ``frames`` and ``seed`` override the scenario's; ``threads`` defaults to every core;
    ``export_telemetry`` (a folder) also writes the frames as telemetry (``system.ron``,
    ``telemetry.csv``, ``truth.ron``, ``truth.json``) for :meth:`Calibration.fit`.
    ``dataframe``: the frame table as a pandas DataFrame (default: when pandas is there).
    """
    raw = _boresight.run_campaign(
        scenario,
        out=out,
        frames=frames,
        seed=seed,
        threads=threads,
        export_telemetry=export_telemetry,
        force=force,
    )
    table = raw["frames"]
    if dataframe is None or dataframe:
        try:
            import pandas as pd

            table = pd.DataFrame(table)
        except ImportError:
            if dataframe:
                raise
    return CampaignResult(json.loads(raw["summary"]), table, raw["folder"])
