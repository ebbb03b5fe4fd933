"""calibration.colour_learn on rendered lab scenes (red and non-red dots)."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from rotrack.calibration.colour_learn import LearnedColour, learn_colour, write_colour_file
from rotrack.errors import InputError
from tests.helpers import SMALL, ramp
from rotrack.tracker import artificial as A
from rotrack.tracker.colour import ColourSpec, candidate_mask, parse_colour
from rotrack.tracker.track import TrackParams, track_video

CENTRE = ((SMALL.width - 1) / 2, (SMALL.height - 1) / 2)
THETA = 20.0
ORANGE = (0, 140, 255)
GREEN = (40, 180, 40)


def scene(marker_bgr=(30, 30, 210)):
    spec = dataclasses.replace(SMALL, marker_bgr=marker_bgr)
    img = A.render_frame(spec, THETA, CENTRE, rng=7)
    return spec, img, A.marker_positions(spec, THETA, CENTRE)


def learned_mask(img, learned):
    """The tracker's candidate mask for the colour as the colour file describes it."""
    d = json.loads(learned.to_json())
    spec = ColourSpec(d["name"], d["mode"], tuple((tuple(a), tuple(b)) for a, b in d["hsv_ranges"]), d["contrast"])
    return candidate_mask(img, spec, radius_px=10) > 0


def regions(spec, pos):
    """Boolean masks: dot interiors, grey body (away from stick and dots), background."""
    yy, xx = np.mgrid[0:spec.height, 0:spec.width]
    dots = np.zeros((spec.height, spec.width), bool)
    near = np.zeros_like(dots)
    for x, y in pos:
        r2 = (xx - x) ** 2 + (yy - y) ** 2
        dots |= r2 <= (spec.marker_radius_px - 1.5) ** 2
        near |= r2 <= (spec.marker_radius_px + 25) ** 2
    rc = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    body = (rc < spec.object_radius_px - 8) & ~near
    # stick: a band along the pattern's line
    u = (pos[-1] - pos[0]) / np.linalg.norm(pos[-1] - pos[0])
    along = (xx - pos[0][0]) * u[0] + (yy - pos[0][1]) * u[1]
    across = np.abs(-(xx - pos[0][0]) * u[1] + (yy - pos[0][1]) * u[0])
    body &= ~((across < 8) & (along > -10) & (along < np.linalg.norm(pos[-1] - pos[0]) + 20))
    background = np.zeros_like(dots)
    background[5:60, 230:410] = True  # above the disc, between the fingers
    return dots, body, background


@pytest.mark.parametrize("marker_bgr", [(30, 30, 210), ORANGE, GREEN], ids=["red", "orange", "green"])
@pytest.mark.parametrize("dot", [0, 1, 2])
def test_learned_range_covers_dot_excludes_body_and_counts_neighbours(marker_bgr, dot):
    spec, img, pos = scene(marker_bgr)
    learned = learn_colour(img, at_xy=pos[dot])
    assert learned.mode == "hsv" and learned.name == "learned"
    dots, body, background = regions(spec, pos)
    mask = learned_mask(img, learned)
    assert mask[dots].all()
    assert not mask[body].any()
    assert not mask[background].any()
    # the other two dots of the 3-dot pattern, nothing else (not red fingers, tape or cable)
    assert learned.n_similar_blobs == 2
    others = np.delete(pos, dot, axis=0)
    got = np.array(learned.similar_xy)
    d = np.linalg.norm(got[:, None, :] - others[None, :, :], axis=2)
    assert d.min(axis=0).max() < 0.5
    assert learned.marker_radius_px == pytest.approx(spec.marker_radius_px, abs=0.5)
    assert np.hypot(*(np.array(learned.blob_xy) - pos[dot])) < 0.5
    assert learned.n_pixels > 40
    assert learned.seed_xy == tuple(int(round(v)) for v in pos[dot])


def test_red_dots_split_hue_and_red_fingers_in_range_but_not_similar():
    spec, img, pos = scene()
    learned = learn_colour(img, at_xy=pos[1])
    # hue wraps: two boxes, one starting at 0, one ending at 179
    assert len(learned.hsv_ranges) == 2
    (lo0, hi0), (lo1, hi1) = learned.hsv_ranges
    assert lo0[0] == 0 and hi1[0] == 179 and hi0[0] < lo1[0]
    mask = learned_mask(img, learned)
    # the left finger (red, BGR (38, 36, 200)) is in range by colour ...
    finger_xy = (int(CENTRE[0] - spec.object_radius_px - 30), int(CENTRE[1]))
    assert mask[finger_xy[1], finger_xy[0]]
    # ... but not counted as similar (size): only the 2 other dots
    assert learned.n_similar_blobs == 2


def test_orange_excludes_red_fingers():
    spec, img, pos = scene(ORANGE)
    learned = learn_colour(img, at_xy=pos[0])
    assert len(learned.hsv_ranges) == 1
    (h0, s0, v0), (h1, s1, v1) = learned.hsv_ranges[0]
    assert 5 <= h0 <= 17 <= h1 <= 30
    mask = learned_mask(img, learned)
    finger_xy = (int(CENTRE[0] - spec.object_radius_px - 30), int(CENTRE[1]))
    assert not mask[finger_xy[1], finger_xy[0]]


def test_click_on_dot_edge_still_learns():
    spec, img, pos = scene(GREEN)
    learned = learn_colour(img, at_xy=pos[2] + [4.0, -2.0])
    assert learned.n_similar_blobs == 2


@pytest.mark.parametrize(
    "xy",
    [(40, 40), (CENTRE[0], CENTRE[1] + 80), (CENTRE[0] - 150, CENTRE[1]), (320, 20)],
    ids=["background", "body", "finger", "background-top"],
)
def test_click_not_on_a_marker_raises(xy):
    _, img, _ = scene()
    with pytest.raises(InputError, match=r"^--at [0-9.]+,[0-9.]+: no marker there: "):
        learn_colour(img, at_xy=xy)


def test_click_on_grey_stick_or_outside_raises():
    _, img, pos = scene(ORANGE)
    mid = (pos[0] + pos[1]) / 2
    with pytest.raises(InputError, match=r"no (coloured )?marker there"):
        learn_colour(img, at_xy=mid)
    with pytest.raises(InputError, match=r"--at 700,10: outside the 640x480 px frame"):
        learn_colour(img, at_xy=(700, 10))


def test_colour_file_round_trip_and_extra_fields(tmp_path):
    _, img, pos = scene(ORANGE)
    learned = learn_colour(img, at_xy=pos[1], name="orange-dots")
    path = tmp_path / "orange.json"
    write_colour_file(learned, path, extra={"video": "run1.mp4", "frame": 12})
    d = json.loads(path.read_text(encoding="utf-8"))
    assert list(d)[:4] == ["name", "mode", "hsv_ranges", "contrast"]
    assert d["seed_xy"] == list(learned.seed_xy) and d["n_similar_blobs"] == 2
    assert d["video"] == "run1.mp4" and d["frame"] == 12
    spec = parse_colour(str(path))  # ignores the informational fields
    assert spec.name == "orange-dots" and spec.mode == "hsv"
    assert spec.hsv_ranges == learned.hsv_ranges
    assert [p.name for p in tmp_path.iterdir()] == ["orange.json"]  # no temporary left
    with pytest.raises(ValueError, match="may not replace"):
        learned.to_json({"name": "x"})
    with pytest.raises(InputError, match="cannot write"):
        write_colour_file(learned, tmp_path / "no-such-dir" / "c.json")


def test_learned_dataclass_is_frozen():
    _, img, pos = scene(GREEN)
    learned = learn_colour(img, at_xy=pos[0])
    assert isinstance(learned, LearnedColour)
    with pytest.raises(dataclasses.FrozenInstanceError):
        learned.name = "x"  # type: ignore[misc]


@pytest.mark.parametrize("marker_bgr", [ORANGE, (30, 30, 210)], ids=["orange", "red"])
def test_learned_colour_tracks_rendered_video(tmp_path, marker_bgr):
    spec = dataclasses.replace(SMALL, marker_bgr=marker_bgr)
    n = 45
    theta = ramp(n, 40.0)
    video = tmp_path / "dots.mp4"
    truth = A.render_video(video, theta, spec=spec, fps=30.0, seed=3)
    # learn from a rendered frame (as the scene looks before compression) ...
    img = A.render_frame(spec, 0.0, CENTRE, rng=5)
    learned = learn_colour(img, at_xy=A.marker_positions(spec, 0.0, CENTRE)[1])
    cfile = tmp_path / "c.json"
    write_colour_file(learned, cfile)
    df, summary = track_video(video, TrackParams(colour=parse_colour(str(cfile))))
    assert summary.n_dots == 3
    assert summary.n_tracked == n
    assert np.abs(df["theta_deg"] - truth["theta_deg"]).max() < 0.5
    # ... and from the decoded first frame, as `rotrack calibrate colour` does
    cap = cv2.VideoCapture(str(video))
    ok, frame = cap.read()
    cap.release()
    assert ok
    learned2 = learn_colour(frame, at_xy=A.marker_positions(spec, 0.0, CENTRE)[0])
    assert learned2.n_similar_blobs == 2


def test_real_footage_dark_dot_learned_and_tracked(tmp_path):
    """PhysTrack R1 (real 320x240 H.264): one click on the centre dot of frame 300."""
    from tests.helpers import realdata

    video = realdata("phystrack_pivot_disc", "R1.MP4")
    cap = cv2.VideoCapture(str(video))
    for _ in range(300):
        ok, frame = cap.read()
    cap.release()
    assert ok
    learned = learn_colour(frame, at_xy=(199, 109))
    assert learned.n_similar_blobs == 1  # the off-centre dot
    assert learned.marker_radius_px == pytest.approx(5.0, abs=1.0)
    with pytest.raises(InputError, match="no marker there"):
        learn_colour(frame, at_xy=(160, 60))  # the white disc
    cfile = tmp_path / "r1.json"
    write_colour_file(learned, cfile)
    df, summary = track_video(video, TrackParams(colour=parse_colour(str(cfile))))
    assert summary.n_dots == 2
    assert summary.n_tracked == summary.n_frames == 1178
