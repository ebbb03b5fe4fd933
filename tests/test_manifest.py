"""Tests for analysis.manifest.load_experiment."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from rotrack.analysis.manifest import (
    Experiment,
    ForceCfg,
    MarkersCfg,
    ObjectCfg,
    OnsetCfg,
    SyncCfg,
    load_experiment,
)
from rotrack.errors import InputError
from rotrack.calibration.logs import LogFormat

FULL = """\
name = "red-60mm-h20"
video = "video.mp4"
notes = "second try"

[markers]
colour = "red"
roi = [400, 100, 500, 500]
dots = 4

[object]
radius_mm = 30.0

[pressure]
path = "pressure.csv"
time = "t"
value = "pressure_bar"

[force]
path = "ft.csv"
time = "Time"
normal = "fz"
sep = ";"
decimal = ","
skip_rows = 2
time_format = "iso"

[force.channels]
fz = "Force Z [N]"

[sync]
video_start = 3.37

[model]
k_n = 0.5
k_t = 0.16
mu = 0.6

[onset]
threshold_deg = 3
"""


@pytest.fixture
def exp_dir(tmp_path):
    d = tmp_path / "red-run"
    d.mkdir()
    (d / "video.mp4").write_bytes(b"\x00")
    (d / "pressure.csv").write_text("t,pressure_bar\n0,0.0\n1,0.5\n")
    (d / "ft.csv").write_text(
        "\ufeffjunk\nmore junk\nTime;Fx [N];Force Z [N]\n"
        "2026-03-04T10:15:02,125;0,5;-1,5\n2026-03-04T10:15:02,133;0,6;-1,75\n"
    )
    return d


def write_manifest(d: Path, text: str, name="experiment.toml") -> Path:
    p = d / name
    p.write_text(text)
    return p


def err(path) -> str:
    with pytest.raises(InputError) as ei:
        load_experiment(path)
    msg = str(ei.value)
    assert "\n" not in msg
    return msg


def test_full_manifest(exp_dir):
    p = write_manifest(exp_dir, FULL)
    e = load_experiment(p)
    assert isinstance(e, Experiment)
    assert e.name == "red-60mm-h20"
    assert e.root == exp_dir and e.manifest_path == p
    assert e.video == exp_dir / "video.mp4"
    assert e.notes == "second try"
    assert e.markers == MarkersCfg(colour="red", roi=(400, 100, 500, 500), dots=4)
    assert e.object == ObjectCfg(radius_mm=30.0)
    assert e.pressure.path == exp_dir / "pressure.csv"
    assert (e.pressure.time, e.pressure.value) == ("t", "pressure_bar")
    assert e.pressure.format == LogFormat()
    assert e.force == ForceCfg(
        path=exp_dir / "ft.csv", time="Time", normal="fz", channels=(("fz", "Force Z [N]"),),
        format=LogFormat(sep=";", decimal=",", skip_rows=2, time_format="iso"),
    )
    assert e.sync == SyncCfg(video_start=3.37) and e.sync.mode == "fixed"
    assert (e.model.k_n, e.model.k_t, e.model.mu) == (0.5, 0.16, 0.6)
    assert e.model.finger_table is None
    assert e.onset == OnsetCfg(threshold_deg=3.0)
    # the log configs read their files
    np.testing.assert_allclose(e.pressure.read()["pressure_bar"], [0.0, 0.5])
    ft = e.force.read()
    np.testing.assert_allclose(ft["normal_N"], [1.5, 1.75])
    np.testing.assert_allclose(ft["fx_N"], [0.5, 0.6])


def test_folder_path_and_defaults(exp_dir):
    write_manifest(exp_dir, 'video = "video.mp4"\n')
    e = load_experiment(exp_dir)
    assert e.name == "red-run"
    assert e.manifest_path == exp_dir / "experiment.toml"
    assert e.markers == MarkersCfg() and e.object == ObjectCfg()
    assert e.pressure is None and e.force is None and e.model is None
    assert e.sync.video_start is None and e.onset.threshold_deg == 5.0
    e2 = load_experiment(str(exp_dir))
    assert e2 == e


def test_relative_manifest_path(exp_dir, monkeypatch):
    write_manifest(exp_dir, 'video = "video.mp4"\n')
    monkeypatch.chdir(exp_dir.parent)
    e = load_experiment("red-run")
    assert e.video == exp_dir / "video.mp4" and e.video.is_absolute()


def test_unknown_key_suggests_closest(exp_dir):
    p = write_manifest(exp_dir, 'video = "video.mp4"\n[object]\nradius = 30.0\n')
    msg = err(p)
    assert msg == f"{p}: unknown key 'radius' in [object]; did you mean 'radius_mm'?"
    write_manifest(exp_dir, 'video = "video.mp4"\nvidoe_start = 1\n')
    msg = err(exp_dir)
    assert "experiment.toml" in msg and "'vidoe_start'" in msg and "top level" in msg
    write_manifest(exp_dir, 'video = "video.mp4"\n[forces]\npath = "ft.csv"\n')
    assert "did you mean 'force'?" in err(exp_dir)
    write_manifest(exp_dir, FULL.replace('fz = "Force Z [N]"', 'fzz = "Force Z [N]"'))
    msg = err(exp_dir)
    assert "'fzz'" in msg and "[force.channels]" in msg and "'fz'" in msg
    write_manifest(exp_dir, FULL.replace("skip_rows = 2", "skiprows = 2"))
    assert "did you mean 'skip_rows'?" in err(exp_dir)


def test_missing_video(exp_dir):
    write_manifest(exp_dir, 'name = "x"\n')
    msg = err(exp_dir)
    assert "experiment.toml" in msg and "'video'" in msg and "missing" in msg
    write_manifest(exp_dir, 'video = "clip.mp4"\n')
    msg = err(exp_dir)
    assert "video" in msg and str(exp_dir / "clip.mp4") in msg and "not found" in msg


def test_missing_log_file_named(exp_dir):
    write_manifest(exp_dir, FULL.replace('path = "ft.csv"', 'path = "logs/ft.csv"'))
    msg = err(exp_dir)
    assert "[force] path" in msg and str(exp_dir / "logs" / "ft.csv") in msg


def test_wrong_types(exp_dir):
    cases = [
        (FULL.replace("radius_mm = 30.0", 'radius_mm = "30"'), ["[object] radius_mm", '"30"', "number", "string"]),
        (FULL.replace("k_n = 0.5", "k_n = -0.5"), ["[model] k_n", "-0.5", "> 0"]),
        (FULL.replace("mu = 0.6", "mu = true"), ["[model] mu", "true", "number"]),
        (FULL.replace("[400, 100, 500, 500]", "[400, 100, 500]"), ["[markers] roi", "4 integers"]),
        (FULL.replace("dots = 4", "dots = 4.5"), ["[markers] dots", "4.5", "integer"]),
        (FULL.replace('normal = "fz"', 'normal = "fzz"'), ["[force] normal", "did you mean 'fz'"]),
        (FULL.replace('decimal = ","', 'decimal = ";"'), ["[force] decimal", '";"']),
        (FULL.replace('sep = ";"', 'sep = ","'), ["[force] sep", "decimal"]),
        (FULL.replace("video_start = 3.37", 'video_start = "meta"'), ["[sync] video_start", "did you mean 'metadata'"]),
        (FULL.replace('colour = "red"', 'colour = "rd"'), ["[markers] colour", "did you mean 'red'"]),
        (FULL.replace("[markers]\n", "markers = 1\n[markerz]\n"), ["markers"]),
        (FULL.replace("threshold_deg = 3", "threshold_deg = 0"), ["[onset] threshold_deg", "> 0"]),
        (FULL.replace('time_format = "iso"', 'time_format = "iso"\ntime_scale = 0.001'), ["[force] time_scale"]),
    ]
    for text, parts in cases:
        write_manifest(exp_dir, text)
        msg = err(exp_dir)
        assert "experiment.toml" in msg
        for part in parts:
            assert part in msg, (part, msg)


def test_cross_table_requirements(exp_dir):
    write_manifest(exp_dir, FULL.replace("video_start = 3.37", ""))
    msg = err(exp_dir)
    assert "'video_start'" in msg and "[sync]" in msg
    write_manifest(exp_dir, FULL.replace("radius_mm = 30.0", ""))
    assert "'radius_mm'" in err(exp_dir)
    write_manifest(exp_dir, FULL.replace("k_t = 0.16", ""))
    assert "'k_t'" in err(exp_dir) and "[model]" in err(exp_dir)
    write_manifest(exp_dir, FULL.replace("mu = 0.6", "mu = 0.6\naxis = \"x\""))
    assert "finger_table" in err(exp_dir)


def test_reserved_model_keys(exp_dir):
    (exp_dir / "finger.csv").write_text("x\n")
    text = FULL.replace("k_n = 0.5\nk_t = 0.16\n", 'finger_table = "finger.csv"\noffset_mm = 12.5\naxis = "z"\n')
    write_manifest(exp_dir, text)
    m = load_experiment(exp_dir).model
    assert m.finger_table == exp_dir / "finger.csv" and m.offset_mm == 12.5 and m.axis == "z"
    assert m.k_n is None and m.k_t is None and m.mu == 0.6


def test_sync_modes_and_datetimes(exp_dir):
    for value, expected in [
        ('"metadata"', "metadata"),
        ('"auto"', "auto"),
        ("-2", -2.0),
        ("2026-03-04T10:15:02.125", datetime(2026, 3, 4, 10, 15, 2, 125000, tzinfo=timezone.utc).timestamp()),
        ('"2026-03-04 11:15:02,125+01:00"', datetime(2026, 3, 4, 10, 15, 2, 125000, tzinfo=timezone.utc).timestamp()),
    ]:
        write_manifest(exp_dir, FULL.replace("3.37", value))
        assert load_experiment(exp_dir).sync.video_start == pytest.approx(expected)


def test_colour_file_and_case(exp_dir):
    (exp_dir / "my.colour").write_text("{}")
    write_manifest(exp_dir, FULL.replace('colour = "red"', 'colour = "my.colour"'))
    assert load_experiment(exp_dir).markers.colour == exp_dir / "my.colour"
    write_manifest(exp_dir, FULL.replace('colour = "red"', 'colour = "Blue"'))
    assert load_experiment(exp_dir).markers.colour == "blue"


def test_syntax_error_and_missing_manifest(tmp_path, exp_dir):
    p = write_manifest(exp_dir, 'video = "video.mp4"\n[object\nradius_mm = 1\n')
    msg = err(p)
    assert msg.startswith(f"{p}: TOML syntax error") and "line 2" in msg
    msg = err(tmp_path)
    assert str(tmp_path) in msg and "experiment.toml" in msg
    assert "not found" in err(tmp_path / "nothere.toml")


def test_bom_and_other_manifest_name(exp_dir):
    p = exp_dir / "run2.toml"
    p.write_bytes('\ufeffvideo = "video.mp4"\n'.encode("utf-8"))
    e = load_experiment(p)
    assert e.manifest_path == p and e.name == "red-run"
