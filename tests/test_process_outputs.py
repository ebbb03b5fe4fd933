"""`rotrack process` outputs: --overlay, --format parquet, an AV1 video embedded by reference."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

av = pytest.importorskip("av")
rc = pytest.importorskip("rerun.chunk")

from rotrack.analysis.cli import main  # noqa: E402
from rotrack.analysis.outputs import read_table, read_theta_table  # noqa: E402
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment  # noqa: E402
from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.video import VideoReader, probe, write_video  # noqa: E402

SCENE = A.SceneSpec(width=480, height=360, object_radius_px=90.0, marker_offsets_px=(0.0, 38.0, 70.0),
                    marker_radius_px=5.0)
SPEC = ExperimentSpec(scene=SCENE, pressures_bar=(0.40, 0.52, 0.60), plateau_s=1.5, video_start_s=0.8, seed=7,
                      after_slip_s=0.5)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    d = tmp_path_factory.mktemp("exp")
    simulate_experiment(d, SPEC)
    return d


def _pts(path) -> list[int]:
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        return sorted(p.pts for p in c.demux(st) if p.pts is not None and p.size)


def test_process_overlay_and_parquet(experiment, tmp_path, capsys):
    out = tmp_path / "res"
    code = main(["process", str(experiment), "--out", str(out), "--overlay", "--format", "parquet", "-q"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    names = sorted(p.name for p in out.iterdir())
    assert names == ["events.json", "experiment.pdf", "experiment.png", "overlay.mp4", "recording.rrd",
                     "run.json", "synced.parquet", "theta.parquet", "track.json"]
    theta = read_theta_table(out / "theta.parquet")
    synced = read_table(out / "synced.parquet", need=("frame", "time_s", "pressure_bar"))
    assert len(theta) == len(synced)
    video = experiment / "video.mp4"
    assert _pts(out / "overlay.mp4") == _pts(video)  # same frames, same timestamps
    assert "overlay.mp4" in cap.out
    # the overlay command takes the parquet result folder too
    assert main(["overlay", str(out), "--video", str(video), "--out", str(tmp_path / "o2.mp4"), "--frames", "0:5",
                 "-q"]) == 0


def test_bad_format_is_refused(experiment, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["process", str(experiment), "--out", str(tmp_path), "--format", "xlsx"])
    assert "--format" in capsys.readouterr().err


def test_process_av1_video_embeds_it_by_reference(experiment, tmp_path):
    """An AV1 experiment: the recording embeds the MP4 (the native viewer decodes AV1 itself), no JPEG frames."""
    import shutil

    d = tmp_path / "av1exp"
    shutil.copytree(experiment, d)
    src = experiment / "video.mp4"
    times = np.array([f.time_s for f in VideoReader(src)])
    write_video(d / "video.mp4", (f.bgr().copy() for f in VideoReader(src)), fps=probe(src).fps_nominal,
                  times_s=times, codec="av1")
    assert probe(d / "video.mp4").codec in ("av1", "libdav1d")  # the decoder's name until probe() says av1
    assert main(["process", str(d), "--out", str(d / "res"), "-q"]) == 0
    blob, jpegs, vt = None, 0, []
    for ch in rc.RrdReader(d / "res" / "recording.rrd").stream():
        if ch.entity_path != "/camera/video":
            continue
        b = ch.to_record_batch()
        if "AssetVideo:blob" in b.schema.names:
            blob = b.column("AssetVideo:blob").to_pylist()[0][0]
        if "EncodedImage:blob" in b.schema.names:
            jpegs += b.num_rows
        if "VideoFrameReference:timestamp" in b.schema.names:
            vt += b.column("video_time").cast("int64").to_pylist()
    assert blob is not None and len(blob) == (d / "video.mp4").stat().st_size and jpegs == 0
    assert len(vt) == len(times)
    np.testing.assert_allclose(np.sort(vt) / 1e9, times, atol=2e-5)
    theta = pd.read_csv(d / "res" / "theta.csv")
    assert (theta["status"] == "tracked").mean() > 0.8


def test_no_pattern_error_points_at_the_manifest_keys(experiment, tmp_path, capsys):
    """`process` has no --colour/--roi/--dots: its error names the manifest's [markers] keys."""
    import shutil

    d = tmp_path / "blue"
    shutil.copytree(experiment, d)
    toml = d / "experiment.toml"
    text = toml.read_text()
    text = text.replace('colour = "red"', 'colour = "blue"') if 'colour = "red"' in text else \
        text.replace("[markers]", '[markers]\ncolour = "blue"')
    toml.write_text(text)
    code = main(["process", str(d), "--out", str(d / "res"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "[markers] colour, roi and dots" in err and str(toml) in err and "--colour" not in err
    assert not (d / "res").exists() or not any((d / "res").iterdir())
