"""Writing rotrack's output files, atomically (complete or absent)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rotrack.fileio import atomic_open

THETA_FIRST_COLUMNS = ("frame", "time_s", "theta_deg", "status")


def write_theta_csv(df: pd.DataFrame, path: str | Path) -> Path:
    """Write the tracker's table as ``theta.csv`` (format: docs/theta-csv.md).

    The first four columns are exactly ``frame,time_s,theta_deg,status``;
    empty cells mean "not measured".  Floats get 6 decimals.
    """
    path = Path(path)
    missing = [c for c in THETA_FIRST_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"df: missing columns {missing}, expected {THETA_FIRST_COLUMNS} first")
    rest = [c for c in df.columns if c not in THETA_FIRST_COLUMNS]
    out = df[list(THETA_FIRST_COLUMNS) + rest]
    with atomic_open(path, "w", newline="") as fh:
        out.to_csv(fh, index=False, float_format="%.6f")
    return path


def read_theta_csv(path: str | Path) -> pd.DataFrame:
    """Read a ``theta.csv`` back (status as a categorical)."""
    from rotrack.tracker.series import STATUSES

    df = pd.read_csv(path)
    df["status"] = pd.Categorical(df["status"], categories=STATUSES)
    return df
