"""``rotrack track`` as a library call: track one video into an output folder.

:func:`track_to_folder` tracks (dots or seeded markers, see
:func:`rotrack.tracker.markers.choose_tracking`) and writes ``theta.csv``
(or ``theta.parquet``) and ``track.json`` as one output set
(:class:`rotrack.analysis.outputs.OutputSet`: staged, ``run.json`` last,
refused over an input).  Imports stay light until the first frame is
decoded (pandas comes with the table).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping

from rotrack.analysis.outputs import OutputSet, table_path, write_theta_table
from rotrack.tracker import markers
from rotrack.tracker.markers import SeededTracking
from rotrack.tracker.series import TrackSummary, write_track_json
from rotrack.tracker.track import TrackParams

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TRACK_OUTPUTS", "TrackRun", "track_to_folder"]

#: The files of a track output set.
TRACK_OUTPUTS = ("theta.csv", "theta.parquet", "track.json")


@dataclass(frozen=True)
class TrackRun:
    """What :func:`track_to_folder` tracked and wrote.

    Attributes
    ----------
    table : pandas.DataFrame
        The θ table (docs/theta-csv.md).
    summary : TrackSummary
        The run's facts and warnings (docs/track-json.md).
    theta_path, track_json : Path
        The files written (final locations).
    warnings : tuple of str
        One line each, as kept in ``run.json``: the reader's time warning and
        the summary's plausibility warnings (truncation is ``summary.truncated``).
    """

    table: "pd.DataFrame"
    summary: TrackSummary
    theta_path: Path
    track_json: Path
    warnings: tuple[str, ...]


def track_to_folder(
    video: str | Path,
    out_dir: str | Path,
    tracking: TrackParams | SeededTracking = TrackParams(),
    *,
    table_format: str = "csv",
    inputs: Iterable[str | Path | None] = (),
    parameters: Mapping[str, Any] | None = None,
    progress: Callable[[int, int | None], None] | None = None,
) -> TrackRun:
    """Track ``video`` and write ``theta.<format>`` and ``track.json`` into ``out_dir`` as one output set.

    Parameters
    ----------
    video : path-like
    out_dir : path-like
        Output folder (created; a folder holding an input is refused).
    tracking : TrackParams or SeededTracking
        From :func:`rotrack.tracker.markers.choose_tracking`.
    table_format : {"csv", "parquet"}
    inputs : paths
        Other files the run reads (camera, plane, colour files), recorded in
        ``run.json`` and protected from being overwritten.
    parameters : mapping, optional
        The options to record in ``run.json``.
    progress : callable, optional
        ``progress(frames_done, frames_expected)``.

    Raises
    ------
    InputError
        Bad video, bad format, an output over an input.
    """
    video = Path(video)
    theta_name = table_path(".", "theta", table_format).name  # a bad format fails before any work
    outset = OutputSet(out_dir, names=TRACK_OUTPUTS, inputs=[video, *inputs], command="track",
                       parameters=dict(parameters or {}))
    with outset:
        df, summary = markers.track_markers(video, tracking, progress=progress)
        if summary.truncated:
            outset.status = "truncated"
            outset.warn(summary.truncated)
        write_theta_table(df, outset.dir / theta_name)
        write_track_json(summary, outset.dir / "track.json")
        warnings = tuple(w for w in (summary.time_warning, *summary.warnings) if w)
        for w in warnings:
            outset.warn(w)
    return TrackRun(table=df, summary=summary, theta_path=outset.final(theta_name),
                    track_json=outset.final("track.json"), warnings=warnings)
