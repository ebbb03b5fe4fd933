"""rotrack's per-frame tables on disk: theta and synced tables as CSV or Parquet, written atomically.

Two formats hold the same table (docs/theta-csv.md, docs/process.md):

* ``csv``: text, floats with 6 decimals, empty cells for "not measured";
* ``parquet``: columnar binary (pyarrow), full float64 precision, ``status``
  kept as a categorical; smaller and faster to load for long videos.

Writers pick the format from the file's suffix (``.csv`` / ``.parquet``);
readers accept both (by suffix, or by Parquet's ``PAR1`` magic bytes).
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from rotrack.errors import InputError
from rotrack.fileio import atomic_open, atomic_path

__all__ = [
    "THETA_FIRST_COLUMNS",
    "TABLE_FORMATS",
    "THETA_DECIMALS",
    "marker_ids",
    "table_path",
    "find_table",
    "write_table",
    "read_table",
    "write_theta_csv",
    "write_theta_table",
    "read_theta_csv",
    "read_theta_table",
]

THETA_FIRST_COLUMNS = ("frame", "time_s", "theta_deg", "status")
#: ``--format`` values and their file suffixes.
TABLE_FORMATS = {"csv": ".csv", "parquet": ".parquet"}
#: Decimals of a theta table's floats in CSV.
THETA_DECIMALS = 9
_MARKER_X = re.compile(r"^m(\d+)_x_px$")


def marker_ids(df: pd.DataFrame) -> list[int]:
    """Sorted marker numbers i for which a theta table has both ``m{i}_x_px`` and ``m{i}_y_px`` (maybe none)."""
    return sorted(int(m.group(1)) for c in map(str, df.columns)
                  if (m := _MARKER_X.match(c)) and f"m{m.group(1)}_y_px" in df.columns)


def table_path(folder: str | Path, stem: str, table_format: str = "csv") -> Path:
    """``folder/stem.csv`` or ``folder/stem.parquet`` (``table_format`` one of :data:`TABLE_FORMATS`)."""
    if table_format not in TABLE_FORMATS:
        raise InputError(f"--format: got {table_format!r}, expected one of {', '.join(TABLE_FORMATS)}")
    return Path(folder) / f"{stem}{TABLE_FORMATS[table_format]}"


def find_table(folder: str | Path, stem: str) -> Path | None:
    """The ``stem`` table in ``folder`` in whichever format it was written (CSV first), or None."""
    for suffix in TABLE_FORMATS.values():
        p = Path(folder) / f"{stem}{suffix}"
        if p.is_file():
            return p
    return None


def _is_parquet(path: Path) -> bool:
    if path.suffix.lower() == ".parquet":
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == b"PAR1"
    except OSError:
        return False


def write_table(df: pd.DataFrame, path: str | Path, *, decimals: int = 6) -> Path:
    """Write ``df`` atomically as CSV (floats with ``decimals`` decimals) or Parquet, chosen by the suffix of ``path``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        with atomic_path(path) as tmp:
            df.to_parquet(tmp, index=False, engine="pyarrow")
    elif suffix == ".csv":
        with atomic_open(path, "w", newline="") as fh:
            df.to_csv(fh, index=False, float_format=f"%.{int(decimals)}f")
    else:
        raise InputError(f"{path}: unknown table format {suffix or '(no suffix)'!r}, expected .csv or .parquet")
    return path


def read_table(path: str | Path, *, need: tuple[str, ...] = (), what: str = "table") -> pd.DataFrame:
    """Read a table written by :func:`write_table` (CSV or Parquet).

    Raises
    ------
    InputError
        Missing or unreadable file, or a column of ``need`` missing (one line naming the file).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        df = pd.read_parquet(path, engine="pyarrow") if _is_parquet(path) else pd.read_csv(path)
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: not a readable {what} ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError(f"{path}: not a {what}: missing column(s) {', '.join(missing)} "
                         f"(it has {', '.join(map(str, df.columns[:8]))}{' …' if len(df.columns) > 8 else ''})")
    return df


def _theta_ordered(df: pd.DataFrame) -> pd.DataFrame:
    missing = [c for c in THETA_FIRST_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"df: missing columns {missing}, expected {THETA_FIRST_COLUMNS} first")
    rest = [c for c in df.columns if c not in THETA_FIRST_COLUMNS]
    return df[list(THETA_FIRST_COLUMNS) + rest]


def write_theta_table(df: pd.DataFrame, path: str | Path) -> Path:
    """Write the tracker's table as ``theta.csv`` or ``theta.parquet`` (format: docs/theta-csv.md).

    The first four columns are exactly ``frame,time_s,theta_deg,status``.
    CSV: empty cells mean "not measured", floats get :data:`THETA_DECIMALS`
    decimals (time to the ns, positions and θ to 1e-9: a Tracker export →
    import round trip then keeps θ within 1e-6°); Parquet: NaN, full
    precision.
    """
    return write_table(_theta_ordered(df), path, decimals=THETA_DECIMALS)


def write_theta_csv(df: pd.DataFrame, path: str | Path) -> Path:
    """:func:`write_theta_table` to a ``.csv`` path (kept for callers that always write CSV)."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise ValueError(f"path: got {path}, expected a .csv file (write_theta_table writes .parquet too)")
    return write_theta_table(df, path)


def read_theta_table(path: str | Path) -> pd.DataFrame:
    """Read a ``theta.csv`` or ``theta.parquet`` back (``status`` as a categorical of the three statuses)."""
    from rotrack.tracker.series import STATUSES

    df = read_table(path, need=THETA_FIRST_COLUMNS, what="theta table")
    bad = sorted(set(df["status"].dropna().astype(str)) - set(STATUSES))
    if bad:
        raise InputError(f"{path}: column 'status': unknown value(s) {', '.join(map(repr, bad))}, "
                         f"expected {', '.join(STATUSES)}")
    df["status"] = pd.Categorical(df["status"].astype(object), categories=STATUSES)
    return df


def read_theta_csv(path: str | Path) -> pd.DataFrame:
    """:func:`read_theta_table` (either format; the name is kept for existing callers)."""
    return read_theta_table(path)
