"""The template tracker against printed (non-dot) markers rendered into real H.264 video."""

from __future__ import annotations

import math
import re

import cv2
import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.tracker.template import TemplateParams, TemplateTracker, parse_seeds, track_video_template
from rotrack.tracker.series import STATUSES, TrackSummary
from rotrack.tracker.video import Frame, write_video

from tests.printed_scenes import CROSS_R, CX, CY, H, SEEDS, W, circle, profile, render_disc as render, write

@pytest.fixture(scope="module")
def spin_video(tmp_path_factory):
    theta = profile()
    path = tmp_path_factory.mktemp("template") / "pinwheel.mp4"
    write(path, theta)
    return path, theta


def _err(df, theta):
    ok = (df["status"] == "tracked").to_numpy()
    return (df["theta_deg"].to_numpy() - theta)[ok]


# ---------------------------------------------------------------- accuracy


def test_cv2_rotation_is_ccw_on_screen():
    img = np.zeros((101, 101), np.float32)
    img[50, 80] = 1.0  # right of the centre
    out = cv2.warpAffine(img, cv2.getRotationMatrix2D((50, 50), 90, 1.0), (101, 101))
    row, col = np.unravel_index(out.argmax(), out.shape)
    assert (row, col) == (20, 50)  # moved up on screen: +angle is CCW as displayed


def test_sign_on_arrays():
    """+25 deg drawn CCW on screen reads +25 (no video, Frame.from_array)."""
    tr = TemplateTracker([SEEDS[0]], TemplateParams(), (W, H))
    for k, t in enumerate([0.0, 5.0, 12.0, 25.0]):
        tr.update(Frame.from_array(k, k / 30, render(t, noise=0)))
    df = tr.table()
    assert df["theta_deg"].iloc[-1] == pytest.approx(25.0, abs=0.1)


def test_one_seed_pinwheel_theta_accuracy(spin_video):
    path, theta = spin_video
    df, summary = track_video_template(path, [SEEDS[0]])
    assert isinstance(summary, TrackSummary)
    assert list(df.columns) == [
        "frame", "time_s", "theta_deg", "status", "dots_used", "residual_px", "theta_sd_deg", "m0_x_px", "m0_y_px",
        "match_score", "match_ratio", "damaged", "time_estimated",
    ]
    assert list(df["status"].cat.categories) == list(STATUSES)
    assert (df["status"] == "tracked").all()
    assert theta.max() > 400  # > 360 deg and a 14 deg/frame part
    err = _err(df, theta)
    rmse, mx = float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())
    print(f"one seed: RMSE {rmse:.3f} deg, max {mx:.3f} deg, {summary.frames_per_s:.0f} frames/s")
    assert rmse <= 0.15
    assert mx <= 0.5
    assert df["residual_px"].isna().all()
    assert (df["match_score"] > 0.8).all()
    # the seed (the pinwheel's centre = the rotation centre) stays put
    assert np.hypot(df["m0_x_px"] - CX, df["m0_y_px"] - CY).max() < 0.3


def test_one_seed_off_centre_feature(spin_video):
    """The cross 100 px off the axis: it moves up to 24 px/frame and turns with θ."""
    path, theta = spin_video
    df, _ = track_video_template(path, "340,180")
    assert (df["status"] == "tracked").all()
    err = _err(df, theta)
    assert np.sqrt(np.mean(err**2)) <= 0.3
    assert np.abs(err).max() <= 1.0
    tx = CX + CROSS_R * np.cos(np.radians(theta))
    ty = CY - CROSS_R * np.sin(np.radians(theta))
    assert np.hypot(df["m0_x_px"] - tx, df["m0_y_px"] - ty).max() < 0.5


def test_two_seeds_rigid_fit(spin_video):
    path, theta = spin_video
    df, summary = track_video_template(path, "240,180;340,180")
    assert summary.n_dots == 2
    assert (df["status"] == "tracked").all()
    assert (df["dots_used"] == 2).all()
    assert df["residual_px"].iloc[1:].max() < 0.3
    err = _err(df, theta)
    rmse, mx = float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())
    print(f"two seeds: RMSE {rmse:.3f} deg, max {mx:.3f} deg")
    assert rmse <= 0.15
    assert mx <= 0.5
    # the rigid fit's θ is the angle of the line between the two matched seeds
    line = np.degrees(np.arctan2(-(df["m1_y_px"] - df["m0_y_px"]), df["m1_x_px"] - df["m0_x_px"]))
    assert np.abs(((line - df["theta_deg"]) + 180) % 360 - 180).max() < 1e-6


# ---------------------------------------------------------------- occlusion


def test_occluder_interpolated_then_lost_and_recovered(tmp_path):
    n = 110
    theta = np.concatenate([[0.0], np.cumsum(np.full(n - 1, 2.5))])  # 2.5 deg/frame, > 270 deg
    box = (205, 145, 275, 215)  # hides the whole pinwheel
    occ = {k: box for k in list(range(30, 34)) + list(range(60, 75))}
    path = tmp_path / "occluded.mp4"
    write(path, theta, occlude=occ)
    df, summary = track_video_template(path, [SEEDS[0]])
    st = df["status"].to_numpy()
    assert (st[30:34] == "interpolated").all()  # 4 frames <= max_gap 6
    assert (st[60:75] == "lost").all()  # 15 frames: lost, θ empty
    assert df["theta_deg"].iloc[60:75].isna().all()
    assert df["m0_x_px"].iloc[30:34].isna().all()
    assert (st[:30] == "tracked").all() and (st[34:60] == "tracked").all()
    # recovery: the wide search runs every 5 frames after the gap limit
    back = np.flatnonzero(st[75:] == "tracked")
    assert len(back) and back[0] <= 5
    assert (st[75 + back[0]:] == "tracked").all()
    ok = st == "tracked"
    err = (df["theta_deg"].to_numpy() - theta)[ok]
    assert np.abs(err).max() <= 1.0  # the turn count survives the loss (constant speed)
    ierr = (df["theta_deg"].to_numpy() - theta)[30:34]
    assert np.abs(ierr).max() <= 0.5  # linear interpolation of a constant speed
    assert summary.n_lost >= 15


@pytest.mark.parametrize("min_seeds", [None, 1])
def test_one_of_two_seeds_hidden(tmp_path, min_seeds):
    """By default both seeds must pass (the geometry is checked): frames with one hidden are lost; with
    min_seeds=1 the other seed's template carries θ alone."""
    n = 60
    theta = np.linspace(0.0, 90.0, n)
    occ = {k: (205, 145, 275, 215) for k in range(20, 30)}
    path = tmp_path / "half.mp4"
    write(path, theta, occlude=occ)
    df, _ = track_video_template(path, SEEDS, params=TemplateParams(min_seeds=min_seeds))
    st = df["status"].to_numpy()
    if min_seeds is None:
        assert (st[20:30] == "lost").all()  # 10 frames > max_gap 6: not interpolated
        assert (st[:20] == "tracked").all()
        back = 30 + int(np.argmax(st[30:] == "tracked"))  # the re-acquisition search runs every 5 frames
        assert back <= 35 and (st[back:] == "tracked").all()
        assert (df["dots_used"][st == "tracked"] == 2).all()
    else:
        assert (st == "tracked").all()
        assert (df["dots_used"].iloc[20:30] == 1).all()
        assert df["m0_x_px"].iloc[20:30].isna().all()
        assert df["residual_px"].iloc[20:30].isna().all()
    err = _err(df, theta)
    assert np.abs(err).max() <= 0.5


# ---------------------------------------------------------------- bad seeds


def test_bad_seeds(spin_video):
    path, _ = spin_video
    with pytest.raises(InputError, match=r"^--seed 900,100: outside the 480x360 frame") as e:
        track_video_template(path, "900,100")
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"^--seed 30,30: featureless area"):
        track_video_template(path, "30,30")  # the plain background
    with pytest.raises(InputError, match=r"^--seed 5,200: too close to the edge"):
        track_video_template(path, "5,200")
    with pytest.raises(InputError, match=r"^--seed: got 'abc'"):
        track_video_template(path, "240,180;abc")


def test_round_dot_seed_rejected():
    grey = np.full((H, W), 170.0)
    circle(grey, (200.0, 150.0), 10.0, 20.0)
    img = np.repeat(np.rint(grey).astype(np.uint8)[:, :, None], 3, axis=2)
    tr = TemplateTracker("200,150", TemplateParams(), (W, H))
    with pytest.raises(InputError, match=r"^--seed 200,150: .*looks the same rotated"):
        tr.update(Frame.from_array(0, 0.0, img))


def test_parse_seeds():
    assert parse_seeds("1,2; 3.5,-4").tolist() == [[1.0, 2.0], [3.5, -4.0]]
    assert parse_seeds([(1, 2)]).tolist() == [[1.0, 2.0]]
    with pytest.raises(InputError, match="--seed"):
        parse_seeds("")


def test_same_table_shape_as_dot_tracker(spin_video):
    """Columns before match_score are those track_video writes (for 1 dot pair per seed)."""
    path, _ = spin_video
    df, _ = track_video_template(path, SEEDS)
    base = ["frame", "time_s", "theta_deg", "status", "dots_used", "residual_px", "theta_sd_deg"]
    assert list(df.columns[:7]) == base
    assert list(df.columns[7:]) == ["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px", "match_score", "match_ratio", "damaged",
                                  "time_estimated"]
    assert df["frame"].dtype == np.int64 and df["dots_used"].dtype == np.int64
    assert str(df["status"].dtype) == "category"


@pytest.mark.parametrize("n_seeds", [1, 2])
def test_point_map_gives_theta_in_the_mapped_plane(spin_video, n_seeds):
    """An anisotropic map (y squashed 2:1) bends the angles; θ follows the plane, for 1 and for 2 seeds."""
    path, theta = spin_video[0], spin_video[1]
    squash = np.array([1.0, 0.5])
    df, _ = track_video_template(path, SEEDS[:n_seeds], params=TemplateParams(point_map=lambda xy: xy * squash))
    # the line from the pinwheel centre to the cross (pointing right, +x, at θ = 0) seen in the squashed plane
    a = np.radians(theta - theta[0])
    expected = np.degrees(np.unwrap(np.arctan2(0.5 * np.sin(a), np.cos(a))))
    ok = df["status"] == "tracked"
    assert ok.mean() > 0.95
    assert np.max(np.abs(df.loc[ok, "theta_deg"] - expected[ok.to_numpy()])) < 1.0
    assert np.max(np.abs(expected - (theta - theta[0]))) > 10


# ---------------------------------------------------------------- textured backgrounds, look-alikes

from tests import printed_scenes as PS  # noqa: E402

#: the look-alike cross printed on the wall close to where the finger hides the plate's cross (~95 px)
NEAR_FINGER = (150.0, 110.0, 150.0)


@pytest.fixture(scope="module")
def plate_videos(tmp_path_factory):
    """The plate scene over a brick wall and over random texture (look-alike far from the finger), and
    over random texture with the look-alike close to the finger."""
    out = {}
    folder = tmp_path_factory.mktemp("plate")
    for name, bg, la in (("brick", PS.brick_wall(), None), ("random", PS.random_texture(), None),
                         ("random-near", PS.random_texture(), NEAR_FINGER)):
        truth = PS.plate_truth(lookalike=la)
        path = folder / f"{name}.mp4"
        rng = np.random.default_rng(5)
        write_video(path, (PS.render_plate(f, truth, bg, rng=rng) for f in range(len(truth.theta_deg))), fps=30.0,
                    crf=20)
        out[name] = (path, truth)
    return out


@pytest.mark.parametrize(
    "video,seeds,template_px",
    [
        ("brick", "cross", 48),  # one seed; the finger's texture and the brick wall after the plate left
        ("random", "pin", 72),  # one seed, the template's corners on the moving background
        ("brick", "both", 72),
        ("random-near", "both", 48),  # the cross's look-alike within reach while the cross is hidden
    ],
)
def test_textured_background_never_tracked_wrong(plate_videos, video, seeds, template_px):
    """A plate with two prints moves and turns over a textured background holding a look-alike print; a finger
    hides the cross for 16 frames; then the plate slides out (flip-out) and only the background is left.
    No tracked frame may be more than 2 deg off; where the print(s) are visible, >= 90 % are tracked."""
    path, truth = plate_videos[video]
    pts = {"cross": [truth.cross[0]], "pin": [truth.pin[0]], "both": [truth.cross[0], truth.pin[0]]}[seeds]
    visible = {"cross": truth.cross_visible, "pin": truth.pin_visible,
               "both": truth.cross_visible & truth.pin_visible}[seeds]
    df, summary = track_video_template(path, pts, params=TemplateParams(template_px=template_px))
    ok = (df["status"] == "tracked").to_numpy()
    err = np.abs(df["theta_deg"].to_numpy() - truth.theta_deg)
    coverage = (ok & visible).sum() / visible.sum()
    print(f"{video}/{seeds}/{template_px}px: coverage {100 * coverage:.1f} %, max error "
          f"{np.nanmax(np.where(ok, err, np.nan)):.2f} deg; {summary.details}")
    assert not np.any(ok & (err > 2.0)), np.flatnonzero(ok & (err > 2.0))
    assert coverage >= 0.9
    gone = np.arange(len(df)) >= 140  # the plate has left the frame
    assert df["status"].to_numpy()[gone].tolist() == ["lost"] * int(gone.sum())
    if seeds == "both":  # the finger hides the cross: the geometry cannot be checked, so those frames are lost
        assert (df["status"].to_numpy()[list(truth.finger)] == "lost").all()


def test_lookalike_rejected_by_the_seeds_geometry(plate_videos):
    """With the look-alike in the re-acquisition window while the cross is hidden, the cross's template does
    find it (a distinctive match: only the motion gate or a second seed can reject it), and the rigid fit with
    the pinwheel rejects it."""
    path, truth = plate_videos["random-near"]
    out = []
    df, summary = track_video_template(path, [truth.cross[0], truth.pin[0]], tracker_out=out)
    m = out[0].matches()
    lx, ly, _ = NEAR_FINGER
    on_lookalike = m[(m["seed"] == 0) & (np.hypot(m["x_px"] - lx, m["y_px"] - ly) < 3)]
    assert len(on_lookalike) and (on_lookalike["rejected"] == "").any()  # the template alone accepts it
    assert out[0].rejected["geometry"] + out[0].rejected["angle"] > 0
    assert "rejected:" in summary.details and "geometry" in summary.details


# ---------------------------------------------------------------- seed frames, re-seeding


def test_seed_on_a_later_frame(spin_video):
    """--seed-frame 40: frames before it are lost, θ = 0 there and follows the truth from there on."""
    path, theta = spin_video
    pts = [(CX, CY), (CX + CROSS_R * math.cos(math.radians(theta[40])), CY - CROSS_R * math.sin(math.radians(theta[40])))]
    df, summary = track_video_template(path, pts, seed_frame=40)
    st = df["status"].to_numpy()
    assert (st[:40] == "lost").all() and df["theta_deg"].iloc[:40].isna().all()
    assert (st[40:] == "tracked").all()
    assert df["theta_deg"].iloc[40] == 0.0
    err = df["theta_deg"].to_numpy()[40:] - (theta[40:] - theta[40])
    assert np.abs(err).max() <= 0.5
    assert summary.first_tracked_frame == 40 and "seeded on frame 40" in summary.text()


@pytest.mark.parametrize("n_seeds", [1, 2])
def test_reseed_keeps_theta_continuous(tmp_path, n_seeds):
    """A long occlusion of everything (1 s), then a second seed set on a later frame: θ from there continues in
    the first set's frame of reference (the angle between the sets from the seeds' geometry with two seeds, from
    the old template found at the new seed with one).  At 30 deg/s the object cannot have made a whole turn
    while hidden (turn_speed_deg_s = 90: (30 + 90) deg/s x 1 s < 180 deg), so the turn count is believed."""
    n = 100
    theta = np.concatenate([[0.0], np.cumsum(np.full(n - 1, 1.0))])
    occ = {k: (120, 60, 420, 300) for k in range(30, 60)}  # the pinwheel and the cross both hidden
    path = tmp_path / "reseed.mp4"
    write(path, theta, occlude=occ)

    def pts(k):
        a = math.radians(theta[k])
        return [(CX, CY), (CX + CROSS_R * math.cos(a), CY - CROSS_R * math.sin(a))][:n_seeds]

    df, summary = track_video_template(path, [";".join(f"{x},{y}" for x, y in pts(0)),
                                              ";".join(f"{x},{y}" for x, y in pts(70))], seed_frame=[0, 70])
    st = df["status"].to_numpy()
    assert (st[70:] == "tracked").all()
    err = df["theta_deg"].to_numpy() - theta
    ok = st == "tracked"
    assert np.abs(err[ok]).max() <= 0.6
    assert "frame 0, frame 70" in summary.details
    # before the re-seed, the whole-circle search after the long loss found the print again
    assert (st[62:70] == "tracked").all()
    assert re.search(r"theta resumed after losses on frames 6[0-2] by a whole-circle search", summary.details)
    assert "modulo 360" not in summary.details


def test_a_loss_long_enough_for_a_whole_turn_loses_the_rest(tmp_path):
    """At 90 deg/s a 1 s occlusion could hide a whole turn ((90 + 90) x 1 >= 180 deg): the print found again is
    not believed (θ is known only modulo 360 deg), neither is a later re-seed: every frame from there is lost."""
    n = 100
    theta = np.concatenate([[0.0], np.cumsum(np.full(n - 1, 3.0))])
    occ = {k: (120, 60, 420, 300) for k in range(30, 60)}
    path = tmp_path / "turns.mp4"
    write(path, theta, occlude=occ)
    a = math.radians(theta[70])
    df, summary = track_video_template(path, [f"{CX},{CY};{CX + CROSS_R},{CY}",
                                              f"{CX},{CY};{CX + CROSS_R * math.cos(a)},{CY - CROSS_R * math.sin(a)}"],
                                       seed_frame=[0, 70])
    st = df["status"].to_numpy()
    assert (st[:30] == "tracked").all() and not (st[30:] == "tracked").any()
    err = df["theta_deg"].to_numpy()[:30] - theta[:30]
    assert np.abs(err).max() <= 0.6
    assert re.search(r"warning: from frame 6[0-2] on every frame is lost: .* modulo 360 deg", summary.details)


def test_seed_set_errors(spin_video):
    path, _ = spin_video
    with pytest.raises(InputError, match=r"^--seed-frame: got 1 value\(s\) for 2 --seed set\(s\)"):
        track_video_template(path, ["240,180", "240,180"], seed_frame=[0])
    with pytest.raises(InputError, match=r"^--seed-frame: got 10 after 20; expected increasing"):
        track_video_template(path, ["240,180", "240,180"], seed_frame=[20, 10])
    with pytest.raises(InputError, match=r"^--seed: the set for frame 20 has 1 point\(s\), expected 2"):
        track_video_template(path, ["240,180;340,180", "240,180"], seed_frame=[0, 20])
    with pytest.raises(InputError, match=r"^--seed-frame = -1 is invalid: expected an integer >= 0"):
        track_video_template(path, "240,180", seed_frame=-1)
    with pytest.raises(InputError, match=r"^--seed-frame 999: .* has only 150 frames"):
        track_video_template(path, "240,180", seed_frame=999)
    with pytest.raises(InputError, match=r"^--seed: got ''"):
        track_video_template(path, "")
    with pytest.raises(InputError, match=r"^--seed: got ' ; '"):
        track_video_template(path, " ; ")


def test_periodic_texture_seed_is_refused():
    """A seed on a regular grid: its template matches itself one period away as well as in place."""
    yy, xx = np.mgrid[:H, :W]
    grey = 128.0 + 60.0 * np.sin(2 * np.pi * xx / 16.0) * np.sin(2 * np.pi * yy / 12.0)
    img = np.repeat(np.rint(grey).astype(np.uint8)[:, :, None], 3, axis=2)
    tr = TemplateTracker("200,150", TemplateParams(), (W, H))
    with pytest.raises(InputError, match=r"^--seed 200,150: the 48 px template is not distinctive on frame 0"):
        tr.update(Frame.from_array(0, 0.0, img))


def test_summary_talks_about_templates(spin_video):
    path, _ = spin_video
    _, summary = track_video_template(path, SEEDS)
    text = summary.text()
    assert "2 templates (48 px) seeded on frame 0" in text and "dot radius" not in text
    assert "match score median" in text and "rejected: none" in text
    assert summary.marker_kind == "templates"


def test_template_px_option(spin_video):
    path, theta = spin_video
    df, summary = track_video_template(path, [SEEDS[0]], params=TemplateParams(template_px=40))
    assert "(40 px)" in summary.text()
    assert np.abs(_err(df, theta)).max() <= 0.6
    with pytest.raises(InputError, match=r"^template_px = 8 is invalid: expected an integer >= 12"):
        TemplateParams(template_px=8)


# ---------------------------------------------------------------- CLI


def test_cli_template_options(spin_video, tmp_path, capsys):
    from rotrack.analysis.cli import main

    path, theta = spin_video
    code = main(["track", str(path), "--seed", "240,180;340,180", "--seed-frame", "10", "--template-px", "40",
                 "--out", str(tmp_path / "o"), "-q"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "2 templates (40 px) seeded on frame 10" in out
    import pandas as pd

    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert df["status"].iloc[:10].eq("lost").all() and df["status"].iloc[10:].eq("tracked").all()
    for argv, msg in (
        (["--seed", ""], "--seed: got ''"),
        (["--seed-frame", "3"], "--seed-frame: given without --seed"),
        (["--template-px", "40"], "--template-px: given without --seed"),
        (["--seed", "240,180", "--template-px", "8"], "--template-px = 8 is invalid"),
        (["--seed", "240,180", "--seed", "240,180"], "--seed-frame: missing"),
    ):
        code = main(["track", str(path), *argv, "--out", str(tmp_path / "bad"), "-q"])
        out, err = capsys.readouterr()
        assert code == 2, argv
        assert err.count("\n") == 1 and msg in err, err
        assert not (tmp_path / "bad" / "theta.csv").exists()


# ---------------------------------------------------------------- real footage


def test_diabolo_two_seeds_never_far_from_the_clicks():
    """Diabolo (Tracker example): seeds on the clicked ends on frame 0.  The cups are blurred, turn ~74 deg per
    frame and leave the thrower's hand; the wall is red brick.  At most 5 % of the tracked frames may be more than
    20 deg from the hand-clicked θ (direction A -> B, wrapped: the clicked track itself cannot be unwrapped where
    it turns > 180 deg per frame)."""
    from tests.helpers import realdata

    from rotrack.analysis.trk import read_trk, theta_from_tracks

    trk = read_trk(realdata("tracker_diabolo", "DiaboloChallengeUniOvi_Diabolo Rotation around CM.trk"))
    a = trk.track("masa A").data.set_index("frame").loc[0]
    b = trk.track("masa B").data.set_index("frame").loc[0]
    df, summary = track_video_template(trk.video_path, [(a.x_px, a.y_px), (b.x_px, b.y_px)])
    ref = theta_from_tracks(trk, "masa A", "masa B").set_index("frame")["theta_deg"]
    ok = (df["status"] == "tracked").to_numpy()
    fr = df["frame"].to_numpy()[ok]
    have = np.isin(fr, ref.index.to_numpy())
    d = np.abs((df["theta_deg"].to_numpy()[ok][have] - ref.loc[fr[have]].to_numpy() + 180) % 360 - 180)
    print(f"diabolo: {ok.sum()} of {len(df)} tracked; {int((d > 20).sum())} more than 20 deg off; {summary.details}")
    assert len(df) == 174
    assert (d > 20).sum() <= 0.05 * len(d)
    assert ok[0]  # the seed frame


def test_manifest_seed_frame_and_template_px(tmp_path):
    from rotrack.analysis.manifest import load_experiment

    (tmp_path / "video.mp4").write_bytes(b"x")
    mf = tmp_path / "experiment.toml"
    mf.write_text('video = "video.mp4"\n[markers]\nseed = [[240, 180]]\nseed_frame = 12\ntemplate_px = 40\n')
    m = load_experiment(mf).markers
    assert (m.seed, m.seed_frame, m.template_px) == (((240.0, 180.0),), 12, 40)
    for body, msg in (
        ("seed_frame = 3\n", r"\[markers\] seed_frame = 3: expected it with seed"),
        ("seed = [[1, 2]]\nseed_frame = -1\n", r"\[markers\] seed_frame = -1 is invalid: expected an integer >= 0"),
        ("seed = [[1, 2]]\ntemplate_px = 600\n", r"\[markers\] template_px = 600: expected an integer <= 512"),
    ):
        mf.write_text('video = "video.mp4"\n[markers]\n' + body)
        with pytest.raises(InputError, match=msg):
            load_experiment(mf)
