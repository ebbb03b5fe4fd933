"""Tests for calibration.logs on real, messy log files written to tmp_path."""

from __future__ import annotations

import re
from datetime import datetime, timezone

import numpy as np
import pandas as pd
import pytest

from rotrack.errors import InputError
from rotrack.calibration.logs import (
    LogFormat,
    channel_key,
    clean_column_name,
    overlap_check,
    parse_iso_time,
    read_ft_log,
    read_pressure_log,
    read_table,
)

BOM = "\ufeff"


def write(tmp_path, name, text, encoding="utf-8"):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


def posix(s):
    return datetime.fromisoformat(s).replace(tzinfo=timezone.utc).timestamp()


# --------------------------------------------------------------------------- #
# good files

FT_MESSY = (
    BOM + "FT Logger 3.2;serial 1234\n"
    "recorded by;lab PC\n"
    " Time ;Fx [N];Fy [N];Fz [N];Tx [Nm];Ty [Nm];Tz [Nm]\n"
    "2026-03-04T10:15:02,125;0,5;-1,25;3;0,001;-0,002;0,0035\n"
    "2026-03-04 10:15:02,133;0,6;-1,5;3,1;0,001;-0,002;0,004\n"
    "2026-03-04T10:15:02.141;0,7;2,0;3,2;0,001;-0,002;0,0045\n"
    "\n"
)


def test_ft_semicolon_decimal_comma_junk_bom_units_iso(tmp_path):
    p = write(tmp_path, "ft.csv", FT_MESSY)
    before = p.read_bytes()
    fmt = LogFormat(decimal=",", skip_rows=2, time_format="iso")
    df = read_ft_log(p, time_col="Time", fmt=fmt)
    assert list(df.columns) == ["log_time_s", "fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm", "normal_N"]
    assert all(df[c].dtype == np.float64 for c in df.columns)
    t0 = posix("2026-03-04T10:15:02.125")
    np.testing.assert_allclose(df["log_time_s"] - t0, [0.0, 0.008, 0.016], atol=1e-6)
    np.testing.assert_allclose(df["fx_N"], [0.5, 0.6, 0.7])
    np.testing.assert_allclose(df["fy_N"], [-1.25, -1.5, 2.0])
    np.testing.assert_allclose(df["tz_Nm"], [0.0035, 0.004, 0.0045])
    np.testing.assert_allclose(df["normal_N"], [1.25, 1.5, 2.0])
    assert df.attrs["source"] == str(p)
    assert df.attrs["channels"]["fx"] == "Fx [N]"
    assert isinstance(df.index, pd.RangeIndex)
    assert p.read_bytes() == before  # never modified


def test_auto_time_format_and_channels_mapping(tmp_path):
    p = write(tmp_path, "ft.csv", FT_MESSY)
    fmt = LogFormat(decimal=",", skip_rows=2, time_format="auto")
    df = read_ft_log(p, time_col="Time", channels={"fz": "Fz [N]"}, normal="fz", fmt=fmt)
    np.testing.assert_allclose(df["normal_N"], [3.0, 3.1, 3.2])
    assert df["log_time_s"].iloc[0] == pytest.approx(posix("2026-03-04T10:15:02.125"))


def test_pressure_comma_ms_comments_auto_sep(tmp_path):
    text = "# valve log\nt_ms, p [bar] ,note\n0,0.0,a\n# comment line\n100,0.5,b\n200,1.25,c # trailing\n\n\n"
    p = write(tmp_path, "pressure.csv", text)
    df = read_pressure_log(
        p, time_col="t_ms", value_col="p [bar]", fmt=LogFormat(time_scale=0.001, comment="#")
    )
    assert list(df.columns) == ["log_time_s", "pressure_bar"]
    np.testing.assert_allclose(df["log_time_s"], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(df["pressure_bar"], [0.0, 0.5, 1.25])
    assert df.attrs["source"] == str(p)


@pytest.mark.parametrize(
    "sep_char, sep_opt",
    [("\t", None), ("\t", "\t"), (";", None), ("   ", None), (" ", "whitespace"), ("|", "|")],
)
def test_separators(tmp_path, sep_char, sep_opt):
    rows = [["t", "pressure_bar"], ["1.5", "0.1"], ["2.5", "0.2"]]
    text = "\r\n".join(sep_char.join(r) for r in rows) + "\r\n"
    p = write(tmp_path, "p.txt", text)
    df = read_pressure_log(p, time_col="t", value_col="pressure_bar", fmt=LogFormat(sep=sep_opt))
    np.testing.assert_allclose(df["log_time_s"], [1.5, 2.5])
    np.testing.assert_allclose(df["pressure_bar"], [0.1, 0.2])


def test_utf16_and_cp1252(tmp_path):
    p = write(tmp_path, "u16.csv", BOM + "t;Druck °C\n1;2\n", encoding="utf-16-le")
    assert list(read_table(p).columns) == ["t", "Druck °C"]
    p2 = write(tmp_path, "w.csv", "t;Temp °C\n1;2\n", encoding="cp1252")
    assert list(read_table(p2).columns) == ["t", "Temp °C"]


def test_read_table_raw_and_line_index(tmp_path):
    text = "junk\n\n" + BOM + " a ;b;;\n1;x;;\n\n2;y\n"
    p = write(tmp_path, "raw.csv", text)
    df = read_table(p, fmt=LogFormat(skip_rows=1))
    assert list(df.columns) == ["a", "b"]
    assert df.index.name == "line"
    assert list(df.index) == [4, 5, 6]
    assert df.loc[4, "b"] == "x" and df.loc[5, "a"] == "" and df.loc[6, "a"] == "2"
    assert df.attrs["header_line"] == 3 and df.attrs["sep"] == ";"


def test_iso_with_zone_and_helpers():
    assert parse_iso_time("2026-03-04T11:15:02+01:00") == pytest.approx(posix("2026-03-04T10:15:02"))
    assert parse_iso_time("2026-03-04T10:15:02Z") == pytest.approx(posix("2026-03-04T10:15:02"))
    assert parse_iso_time("1970-01-01 00:00:01,5") == 1.5
    with pytest.raises(ValueError):
        parse_iso_time("04.03.2026 10:15")
    assert clean_column_name(BOM + " Fx [N] \u200b") == "Fx [N]"
    assert channel_key(" FX (N)") == "fx"


def test_optional_channel_may_be_empty(tmp_path):
    p = write(tmp_path, "ft.csv", "t,fx,fy\n0,,1\n1,2,-3\n")
    df = read_ft_log(p, time_col="t")
    assert np.isnan(df["fx_N"].iloc[0]) and df["fx_N"].iloc[1] == 2.0
    np.testing.assert_allclose(df["normal_N"], [1, 3])


def test_overlap_check():
    df = pd.DataFrame({"log_time_s": [10.0, 20.0]})
    assert overlap_check(df, 15.0, 30.0, name="pressure.csv") == (15.0, 20.0)
    with pytest.raises(InputError, match=r"pressure\.csv: .*10\.000 to 20\.000.*21\.000 to 30\.000"):
        overlap_check(df, 21.0, 30.0, name="pressure.csv")
    with pytest.raises(InputError, match="ft.csv"):
        overlap_check(df, 0.0, 9.5, name="ft.csv")


def test_large_log_is_fast(tmp_path):
    n = 20000
    t = np.arange(n) / 125
    lines = ["t;Fx [N];Fy [N]"] + [f"{x:.3f};1,5;-2".replace(".", ",") for x in t]
    p = write(tmp_path, "big.csv", "\n".join(lines))
    df = read_ft_log(p, time_col="t", fmt=LogFormat(decimal=","))
    assert len(df) == n
    np.testing.assert_allclose(df["log_time_s"].to_numpy(), np.round(t, 3))


# --------------------------------------------------------------------------- #
# bad input: one line naming the file and the field / row


def raises(match_parts, fn, *args, **kwargs):
    with pytest.raises(InputError) as ei:
        fn(*args, **kwargs)
    msg = str(ei.value)
    assert "\n" not in msg
    for part in match_parts:
        assert part in msg, (part, msg)
    return msg


def test_missing_and_empty_file(tmp_path):
    raises(["nope.csv", "not found"], read_table, tmp_path / "nope.csv")
    p = write(tmp_path, "empty.csv", "")
    raises(["empty.csv", "empty"], read_pressure_log, p, time_col="t", value_col="p")
    p = write(tmp_path, "blank.csv", "junk\n\n  \n")
    raises(["blank.csv", "empty", "skip_rows=1"], read_table, p, fmt=LogFormat(skip_rows=1))
    p = write(tmp_path, "header.csv", "t;p\n\n")
    raises(["header.csv", "no data rows"], read_pressure_log, p, time_col="t", value_col="p")


def test_missing_column_lists_existing(tmp_path):
    p = write(tmp_path, "p.csv", BOM + "Time [s];Pressure [bar]\n0;1\n")
    msg = raises(["p.csv", "'t'", "'Time [s]'", "'Pressure [bar]'"], read_pressure_log,
                 p, time_col="t", value_col="Pressure [bar]")
    assert "columns" in msg
    raises(["p.csv", "'pressure'", "'Pressure [bar]'", "did you mean"], read_pressure_log,
           p, time_col="Time [s]", value_col="pressure")


def test_missing_normal_channel_lists_columns(tmp_path):
    p = write(tmp_path, "ft.csv", "t;Fx [N];Fz [N]\n0;1;2\n")
    raises(["ft.csv", "'fy'", "'Fx [N]'", "'Fz [N]'"], read_ft_log, p, time_col="t")
    raises(["ft.csv", "channel fz", "'Fzz'", "'Fz [N]'"], read_ft_log, p, time_col="t",
           channels={"fz": "Fzz"}, normal="fz")
    raises(["ft.csv", "channels", "'fq'"], read_ft_log, p, time_col="t", channels={"fq": "Fx [N]"})
    raises(["ft.csv", "normal", "'fyy'", "did you mean 'fy'"], read_ft_log, p, time_col="t", normal="fyy")


def test_ambiguous_channel(tmp_path):
    p = write(tmp_path, "ft.csv", "t;Fy [N];FY\n0;1;2\n")
    raises(["ft.csv", "'Fy [N]'", "'FY'", "fy"], read_ft_log, p, time_col="t")


def test_non_numeric_cell_names_line_column_text(tmp_path):
    p = write(tmp_path, "p.csv", "junk\nt;p\n0;1\n1;oops\n2;3\n")
    raises(["p.csv", "line 4", "column 'p'", "'oops'"], read_pressure_log,
           p, time_col="t", value_col="p", fmt=LogFormat(skip_rows=1))


def test_wrong_decimal_hint(tmp_path):
    p = write(tmp_path, "p.csv", "t;p\n0;1,5\n")
    raises(["p.csv", "line 2", "column 'p'", "'1,5'", "decimal"], read_pressure_log,
           p, time_col="t", value_col="p")


def test_nan_and_empty_rows(tmp_path):
    p = write(tmp_path, "p.csv", "t;p\n0;1\n1;\n2;3\n")
    raises(["p.csv", "line 3", "column 'p'", "missing"], read_pressure_log, p, time_col="t", value_col="p")
    p = write(tmp_path, "q.csv", "t;p\n0;1\n1;NaN\n")
    raises(["q.csv", "line 3", "column 'p'"], read_pressure_log, p, time_col="t", value_col="p")
    p = write(tmp_path, "r.csv", "t;p\n0;1\n\n2;3\n")  # blank line inside the data
    raises(["r.csv", "line 3", "column 't'"], read_pressure_log, p, time_col="t", value_col="p")
    p = write(tmp_path, "ft.csv", "t;fy\n0;1\n1;\n")
    raises(["ft.csv", "line 3", "column 'fy'"], read_ft_log, p, time_col="t")
    p = write(tmp_path, "inf.csv", "t;p\n0;1e999\n")
    raises(["inf.csv", "line 2", "finite"], read_pressure_log, p, time_col="t", value_col="p")


def test_unsorted_and_duplicate_timestamps(tmp_path):
    p = write(tmp_path, "p.csv", "t;p\n0.0;1\n0.2;1\n0.1;1\n")
    raises(["p.csv", "line 4", "column 't'", "'0.1'", "'0.2'", "line 3", "not increasing"],
           read_pressure_log, p, time_col="t", value_col="p")
    p = write(tmp_path, "d.csv", "t;fy\n2026-03-04T10:00:00;1\n2026-03-04 10:00:00;1\n")
    raises(["d.csv", "line 3", "duplicate", "'2026-03-04T10:00:00'"], read_ft_log,
           p, time_col="t", fmt=LogFormat(time_format="iso"))


def test_iso_parse_failure(tmp_path):
    p = write(tmp_path, "p.csv", "t;p\n2026-03-04T10:00:00;1\n04.03.2026 10:00:01;1\n")
    raises(["p.csv", "line 3", "column 't'", "'04.03.2026 10:00:01'", "ISO"], read_pressure_log,
           p, time_col="t", value_col="p", fmt=LogFormat(time_format="iso"))
    p = write(tmp_path, "m.csv", "t;p\n2026-13-04T10:00:00;1\n")
    raises(["m.csv", "line 2"], read_pressure_log, p, time_col="t", value_col="p",
           fmt=LogFormat(time_format="auto"))


def test_too_many_fields(tmp_path):
    p = write(tmp_path, "p.csv", "t;p\n0;1;9\n")
    raises(["p.csv", "line 2", "3 fields"], read_table, p)


def test_bad_options():
    for kw, field in [({"sep": "ab"}, "sep"), ({"decimal": ";"}, "decimal"), ({"skip_rows": -1}, "skip_rows"),
                      ({"time_format": "ms"}, "time_format"), ({"time_scale": 0}, "time_scale"),
                      ({"sep": ",", "decimal": ","}, "sep"),
                      ({"time_format": "iso", "time_scale": 0.001}, "time_scale")]:
        with pytest.raises(InputError, match=re.escape(field)):
            LogFormat(**kw)
