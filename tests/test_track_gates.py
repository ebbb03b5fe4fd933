"""The tracker's honesty: no wrong angle marked `tracked` (issue 8).

Generated scenes with the ambiguities built in: look-alikes of the dots' own
size and colour at the stick dot's distance but another angle, printed on the
object (``artificial.LookAlike``) or in front of it (``foreground.ForegroundBlob``:
the dots pass over it), a look-alike appearing while the real dot is hidden,
a lone spike; damaged placeholders, estimated frame times, the uncertainty
column, the summary's facts, and the real carom clip.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.tracker import artificial as A
from rotrack.tracker.foreground import ForegroundBlob, add_foreground, foreground_positions
from rotrack.tracker.video import write_video
from rotrack.tracker.track import PatternTracker, TrackParams, track_video
from rotrack.tracker.video import Frame
from tests.helpers import SMALL, ramp, realdata

#: centre dot + one stick dot (the R1 layout), the hard case: the spacing alone never tells the angle
TWO = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 80.0), marker_radius_px=6.0)
N = 150
#: rest angles approached with a lag, as in the lab
STEPS = A.smooth_step_theta(N, steps=[(0.5, 15.0), (1.5, 35.0), (2.5, 60.0), (3.5, 70.0)], fps=30.0, tau_s=0.25)


def lookalike_scene(tmp_path, name, spec, theta, blobs=(), occlusions=(), seed=1):
    truth, frames = A.render_frames(theta, spec=spec, fps=30.0, occlusions=occlusions, seed=seed)
    path = tmp_path / f"{name}.mp4"
    write_video(path, add_foreground(frames, truth, spec, blobs, seed=seed), fps=30.0)
    return path, truth


def judge(df, truth):
    """(frames tracked more than 2° off, coverage: tracked share of the frames with every dot visible)."""
    err = np.abs(df["theta_deg"] - truth["theta_deg"]).to_numpy()
    tracked = (df["status"] == "tracked").to_numpy()
    visible = truth[[c for c in truth.columns if c.startswith("m") and c.endswith("_visible")]].all(axis=1).to_numpy()
    bad = np.flatnonzero(tracked & (err > 2.0))
    return bad, tracked[visible].mean()


def test_foreground_blobs_follow_the_pattern_geometry():
    truth, _ = A.render_frames(np.zeros(1), spec=TWO, fps=30.0)
    pos = foreground_positions(truth, TWO, [ForegroundBlob(90.0), ForegroundBlob(180.0)])
    c = truth[["m0_x_px", "m0_y_px"]].to_numpy()[0]
    stick = truth[["m1_x_px", "m1_y_px"]].to_numpy()[0]  # straight up at θ = 0
    np.testing.assert_allclose(np.hypot(*(pos - c).T), 80.0, atol=1e-9)  # the stick dot's distance
    np.testing.assert_allclose(pos[0], c + [-80.0, 0.0], atol=1e-9)  # +90° CCW on screen: left
    np.testing.assert_allclose(pos[1], 2 * c - stick, atol=1e-9)  # opposite the stick


def printed(spec, angle_deg, dot=-1, shown_s=None):
    """``spec`` with a look-alike printed on the object at dot ``dot``'s distance, ``angle_deg`` from the stick."""
    la = A.LookAlike(spec.marker_offsets_px[dot], spec.stick_angle_deg + angle_deg, attached=True, shown_s=shown_s)
    return replace(spec, lookalikes=(la,))


HIDE = (60, 71)  # frames the stick dot is hidden (> max_gap_frames)
HIDE_S = (HIDE[0] / 30.0, HIDE[1] / 30.0)
SWEEP = A.smooth_step_theta(N, steps=[(0.5, 10.0), (2.0, 50.0)], fps=30.0, tau_s=0.25)


@pytest.mark.parametrize(
    "name,spec,theta,blobs,occlusions",
    [
        # 3 dots; blobs in front at the outer and middle dots' distances; the stick sweeps over the first
        ("sweep3", SMALL, STEPS, [ForegroundBlob(35.0), ForegroundBlob(-40.0, dot=1)], ()),
        # 2 dots; a blob 40° off appears in front while the stick dot is hidden for 12 frames
        ("hidden", TWO, 0.3 * STEPS, [ForegroundBlob(40.0, frames=(HIDE[0], N - 1))], [(1, *HIDE)]),
        # 2 dots; the 180° flip: a blob opposite the stick while it is hidden for 4 frames
        ("flip", TWO, 0.3 * STEPS, [ForegroundBlob(180.0, frames=(58, 65))], [(1, 60, 63)]),
        # 2 dots; the stick sweeps past a blob that stays
        ("sweep2", TWO, SWEEP, [ForegroundBlob(30.0, frames=(15, N - 1))], ()),
        # 2 dots; the flip blob stays while the stick dot is hidden for 16 frames
        ("flip-long", TWO, 0.3 * STEPS, [ForegroundBlob(180.0, frames=(50, N - 1))], [(1, 60, 75)]),
        # printed on the object: 2 dots and a look-alike at the stick dot's distance, 90° round, always there
        ("printed", printed(TWO, 90.0), STEPS, (), ()),
        # printed, and shown only while the real stick dot is hidden: (centre, look-alike) is the pattern 40° on
        ("printed-hidden", printed(TWO, 40.0, shown_s=HIDE_S), 0.3 * STEPS, (), [(1, *HIDE)]),
        # printed at the outer dot's distance of a 3-dot pattern, 60° back
        ("printed3", printed(SMALL, -60.0), STEPS, (), ()),
    ],
)
def test_lookalikes_never_give_a_wrong_tracked_angle(tmp_path, name, spec, theta, blobs, occlusions):
    path, truth = lookalike_scene(tmp_path, name, spec, theta, blobs, occlusions)
    df, summary = track_video(path)
    bad, coverage = judge(df, truth)
    assert bad.size == 0, f"{name}: tracked more than 2° off on frames {bad.tolist()}"
    assert coverage >= 0.90, f"{name}: coverage {coverage:.3f}"
    interp = (df["status"] == "interpolated").to_numpy()
    assert np.all(np.abs(df["theta_deg"] - truth["theta_deg"]).to_numpy()[interp] < 3.0)


def frames_from(truth_frames, *, edit=None):
    """Frame objects from rendered images; ``edit(k, img)`` may replace frame k's image."""
    truth, images = truth_frames
    out = []
    for k, img in enumerate(images):
        if edit is not None:
            img = edit(k, img)
        out.append(Frame.from_array(k, float(truth["time_s"].iloc[k]), img))
    return truth, out


def run(frames, params=TrackParams(), size=(640, 480)):
    tr = PatternTracker(params, size, fps=30.0)
    for fr in frames:
        tr.update(fr)
    return tr, tr.table()


def test_a_lone_spike_is_lost_and_not_carried(tmp_path):
    """One frame shows the pattern turned by 40° (a look-alike pair for an instant): that frame is not
    tracked, and the frames after it keep the true angle (no velocity or offset carried from it)."""
    theta = np.zeros(40)
    spiked = theta.copy()
    spiked[20] = 40.0
    _, spike_images = A.render_frames(spiked, spec=SMALL, fps=30.0, seed=3)
    spike = [img for k, img in enumerate(spike_images) if k == 20][0]
    truth, frames = frames_from(A.render_frames(theta, spec=SMALL, fps=30.0, seed=3),
                                edit=lambda k, img: spike if k == 20 else img)
    tr, df = run(frames)
    assert df.loc[20, "status"] != "tracked"
    others = df.drop(index=20)
    assert (others["status"] == "tracked").all()
    assert np.max(np.abs(others["theta_deg"])) < 0.3
    assert abs(df.loc[20, "theta_deg"]) < 0.3  # interpolated between its true neighbours, not 40°
    assert df.loc[20, "lost_reason"] == ""  # nothing like the pattern near where it was expected


@pytest.mark.parametrize("dx, expect", [
    (6, [("interpolated", "motion"), ("tracked", ""), ("tracked", "")]),
    # too far for the first frame's windows; the next frame searches wider, finds it, and cannot verify it
    (12, [("lost", ""), ("lost", "motion"), ("lost", "motion")]),
])
def test_lost_reason_names_the_gate_that_rejected_each_frame(dx, expect):
    """The whole scene shifted by dx px from frame 37 on (a bump of the camera): the pattern measured there
    does not follow the motion, and ``lost_reason`` says so (the events read it: docs/events.md)."""
    truth, frames = frames_from(A.render_frames(np.zeros(40), spec=SMALL, fps=30.0, seed=3),
                                edit=lambda k, img: np.roll(img, dx, axis=1) if k >= 37 else img)
    tr, df = run(frames)
    got = list(zip(df["status"].astype(str).iloc[37:], df["lost_reason"].iloc[37:]))
    assert got == expect
    assert (df["lost_reason"].iloc[:37] == "").all()
    assert tr.rejected()["motion"] == sum(r == "motion" for _, r in expect)


def test_damaged_placeholders_are_lost_and_never_measured():
    """Damaged frames hold no trustworthy pixels (here: a pattern turned by 90°): lost, flagged, bridged
    by interpolation only between the verified frames around them."""
    theta = ramp(40, 20.0)
    garbage = A.render_frame(SMALL, 90.0, ((SMALL.width - 1) / 2, (SMALL.height - 1) / 2), rng=1)
    truth, images = A.render_frames(theta, spec=SMALL, fps=30.0, seed=4)
    frames = []
    for k, img in enumerate(images):
        t = float(truth["time_s"].iloc[k])
        bad = k in (15, 16, 17)
        frames.append(Frame(k, t, image=garbage if bad else img, damaged=bad))
    tr, df = run(frames)
    dmg = df["frame"].isin([15, 16, 17])
    assert (df.loc[dmg, "damaged"] == 1).all() and (df.loc[~dmg, "damaged"] == 0).all()
    assert (df.loc[dmg, "status"] == "interpolated").all()
    assert df.loc[dmg, ["m0_x_px", "m1_x_px"]].isna().all().all()
    assert (df.loc[~dmg, "status"] == "tracked").all()
    assert np.max(np.abs(df["theta_deg"] - truth["theta_deg"])) < 0.3
    assert tr.rejected()["damaged"] == 3
    assert (df.loc[dmg, "lost_reason"] == "damaged").all() and (df.loc[~dmg, "lost_reason"] == "").all()


def test_theta_stays_finite_when_times_are_estimated_or_stuck():
    """Frames whose time did not advance (pts all 0): the motion model uses the nominal rate, θ stays
    finite and right, and the rows say their time was estimated."""
    theta = ramp(30, 15.0)
    truth, images = A.render_frames(theta, spec=SMALL, fps=30.0, seed=5)
    frames = []
    for k, img in enumerate(images):
        fr = Frame(k, 0.0 if k >= 10 else k / 30.0, image=img, time_estimated=k >= 10)
        frames.append(fr)
    tr = PatternTracker(TrackParams(), (640, 480), fps=30.0)
    from rotrack.tracker.series import run_frames

    class Reader:  # what run_frames needs of a VideoReader
        info = type("I", (), {"n_frames": len(frames)})
        frames_read = len(frames)

        def __iter__(self):
            return iter(frames)

    run_frames(tr, Reader())
    df = tr.table()
    assert np.isfinite(df["theta_deg"]).all()
    assert (df["status"] == "tracked").all()
    assert np.max(np.abs(df["theta_deg"] - theta)) < 0.3
    assert df["time_estimated"].tolist() == [0] * 10 + [1] * 20


def test_theta_sd_is_reported_and_bounds_the_error(scene_dir):
    theta = ramp(60, 30.0)
    path = scene_dir / "sd.mp4"
    truth = A.render_video(path, theta, spec=SMALL, fps=30.0, seed=6)
    df, _ = track_video(path)
    ok = df["status"] == "tracked"
    sd = df.loc[ok, "theta_sd_deg"]
    assert (sd > 0).all() and (sd < 1.0).all()
    err = np.abs(df.loc[ok, "theta_deg"] - truth.loc[ok, "theta_deg"])
    assert (err <= 4 * sd).all()  # not an optimistic figure
    # frames whose uncertainty exceeds the limit are not tracked (here: none is confirmed at all)
    with pytest.raises(InputError, match="no marker pattern"):
        track_video(path, TrackParams(max_theta_sd_deg=float(sd.min()) * 0.5))


def test_summary_says_where_the_pattern_was_and_warns_when_theta_barely_moves(tmp_path):
    """A 12 s clip at 10 fps in which θ stays put: position, span and a warning."""
    n = 120
    path = tmp_path / "still.mp4"
    truth = A.render_video(path, np.zeros(n), spec=SMALL, fps=10.0, seed=7)
    df, s = track_video(path)
    pos = truth[["m0_x_px", "m1_x_px", "m2_x_px"]].to_numpy().mean(), truth[["m0_y_px", "m1_y_px", "m2_y_px"]].to_numpy().mean()
    assert s.position_px == pytest.approx(pos, abs=1.0)
    assert s.span_px == pytest.approx(92.0, abs=1.0) and s.moved_px < 1.0
    assert s.marker_kind == "dots" and "dot radius" in s.text() and f"span {s.span_px:.0f} px" in s.text()
    assert any("theta changed by only" in w for w in s.warnings)
    d = s.to_dict()
    assert d["position_px"] == pytest.approx(list(pos), abs=1.0) and d["warnings"] == list(s.warnings)
    json.dumps(d, allow_nan=False)


def test_summary_of_a_moving_pattern_has_no_warning(scene_dir):
    path = scene_dir / "moving.mp4"
    A.render_video(path, ramp(60, 40.0), spec=SMALL, fps=30.0, seed=8)
    _, s = track_video(path)
    assert s.warnings == ()
    assert 1.0 < s.max_step_deg < 2.0 and s.max_step_frame is not None
    assert s.rejected == ()


def test_carom_piece_a_does_not_turn_before_frame_230(tmp_path):
    """Real clip: the pieces lie still until ~frame 238; the issue saw 165° and a permanent 180° offset.
    Whatever pattern the learned colour leads to, no tracked or interpolated angle before 230 is off by
    more than 3°; with --roi around piece A, the frames it tracks are piece A's."""
    from rotrack.analysis.cli import main

    video = realdata("phystrack_carom_puck", "Rotation.MP4")
    colour = tmp_path / "c.json"
    assert main(["calibrate", "colour", str(video), "--at", "144,110", "--out", str(colour)]) == 0
    from rotrack.tracker.colour import parse_colour

    spec = parse_colour(str(colour))
    for roi in (None, (120, 90, 60, 50)):
        try:
            df, s = track_video(video, TrackParams(colour=spec, roi=roi))
        except Exception as exc:  # no pattern confirmed at all is honest too
            assert "no marker pattern" in str(exc)
            continue
        before = df[df["frame"] < 230]
        shown = before["status"].isin(["tracked", "interpolated"])
        assert np.all(np.abs(before.loc[shown, "theta_deg"]) <= 3.0)
        if roi is not None:
            xs = before.loc[before["status"] == "tracked", ["m0_x_px", "m1_x_px"]].to_numpy()
            assert np.all((xs > 135) & (xs < 165))


FRONT = ForegroundBlob(30.0)  # the stick dot's distance from the centre dot, 30° round, in front from frame 0


def clear_of(truth, spec, blob):
    """Frames on which the stick dot is clear of ``blob`` (not behind or touching it: > 2 radii + 2 px apart)."""
    x, y = foreground_positions(truth, spec, [blob])[0]
    i = blob.dot % spec.n_markers
    return (np.hypot(truth[f"m{i}_x_px"] - x, truth[f"m{i}_y_px"] - y) > 2 * spec.marker_radius_px + 2).to_numpy()


@pytest.mark.parametrize("spec,blob", [(TWO, FRONT), (TWO, ForegroundBlob(180.0)), (SMALL, ForegroundBlob(180.0, dot=1))],
                         ids=["2dots-30deg", "2dots-180deg", "3dots-180deg"])
def test_a_blob_in_front_from_frame_0_is_told_apart_by_the_motion(tmp_path, spec, blob):
    """Issue 8's last case: on frame 0 the centre dot, the stick dot and a blob in front at the stick dot's
    distance make three equally good two-dot patterns (the stick dot and the blob the most compact).  The
    tracker follows all three until the object turns: the pair that turns as a rigid pattern is the object
    (the stick dot and the blob do not keep their spacing; the centre dot and the blob stay put); its frames
    before the decision become tracked with its own θ.  Opposite the stick (180°) the blob lies on the
    stick's line and joins the pattern as one more collinear dot: the group without it is followed too
    (before: 29 frames tracked 5-15° off with two dots, 27 with three)."""
    path, truth = lookalike_scene(tmp_path, "front", spec, STEPS, [blob])
    df, summary = track_video(path)
    bad, _ = judge(df, truth)
    assert bad.size == 0, f"tracked more than 2° off on frames {bad.tolist()}"
    tracked = (df["status"] == "tracked").to_numpy()
    clear = clear_of(truth, spec, blob)  # behind the blob the stick dot is hidden: those frames may be lost
    assert clear.sum() >= 0.75 * N and tracked[clear].mean() >= 0.90, tracked[clear].mean()
    assert tracked[:15].all()  # the still frames before the object turned (and the decision) carry θ = 0
    # the pattern followed is the true one: each tracked dot within 1 px of a true dot where the stick dot is
    # clear of the blob (beside it, the blob pulls the stick dot by up to 2 px; the blob is >= 41 px away)
    n = spec.n_markers
    assert summary.n_dots == n and summary.warnings == () and summary.first_tracked_frame == 0
    cols = [f"m{i}_{a}_px" for i in range(n) for a in "xy"]
    sel = tracked & clear
    true = truth[cols].to_numpy().reshape(-1, n, 2)[sel]
    got = df[cols].to_numpy().reshape(-1, n, 2)[sel]
    d = np.hypot(*(got[:, :, None, :] - true[:, None, :, :]).transpose(3, 0, 1, 2))  # (frames, got, true)
    assert np.nanmax(d.min(axis=2)) < 1.0 and np.nanmax(d.min(axis=1)) < 1.0


def test_a_tie_the_motion_never_decides_is_named_in_the_summary(tmp_path):
    """The object never turns: the three tied patterns stay equally good to the end.  θ is the same (0) for
    all of them, so the frames stay tracked, and the summary (track.json's warnings) names the tied
    patterns in px; `rotrack preview` draws them."""
    from rotrack.analysis.preview import preview

    path, truth = lookalike_scene(tmp_path, "front-still", TWO, np.zeros(40), [FRONT])
    df, summary = track_video(path)
    assert (df["status"] == "tracked").all() and np.abs(df["theta_deg"]).max() < 0.5
    (line,) = [w for w in summary.warnings if "ambiguous" in w]
    named = np.array(re.findall(r"\((\d+), (\d+)\)", line), float)  # the dots of the tied patterns, px
    assert len(named) == 6 and "3 patterns" in line and line in summary.to_dict()["warnings"]
    blobs = np.vstack([truth[["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px"]].to_numpy()[0].reshape(2, 2),
                       foreground_positions(truth, TWO, [FRONT])])
    d = np.hypot(*(named[:, None, :] - blobs[None, :, :]).transpose(2, 0, 1))
    assert d.min(axis=1).max() < 1.5  # every named dot is one of the three blobs ...
    pairs = {tuple(sorted(np.argmin(d, axis=1)[k:k + 2])) for k in (0, 2, 4)}
    assert pairs == {(0, 1), (0, 2), (1, 2)}  # ... and the three pairs are named
    res = preview(path, tmp_path / "p.png", frame=0)
    assert len(res.tied_xy) == 2 and "ambiguous" in res.text()
