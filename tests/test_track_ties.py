"""A tie on the first frame decided by the motion: which of the hypotheses that turn alike is taken.

A centre dot, one stick dot and a look-alike printed on the object beside them: on frame 0 the three
pairs they make are equally good two-dot patterns (``FoundPattern.tied``), and as the object turns all
three turn as rigid patterns, alike.  The tracker follows each (``PatternTracker._pending``); once one
has turned past 3° while the others agree, it takes, among *all* the hypotheses agreeing with it on
that frame (turned or not), the one whose dots all fit, then the one of the most dots, then the
acquisition's own order (the most compact pair first), not simply the first past 3°.  A pair with the
look-alike gives θ right but noisier (bench_varied seed 14: RMSE 0.021° with the true pair, 0.081°
with a look-alike's).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from rotrack.tracker import artificial as A
from rotrack.tracker.track import STICK_MARGIN, find_pattern_in_image, stick_contrast, track_video
from rotrack.tracker.video import read_frame
from tests.helpers import ramp

#: 320x240: a centre dot and a stick dot 30 px up, a dark stick; a look-alike printed on the object 33 px from
#: the centre, 100° round from the stick (so the true pair is the most compact of the three: 30, 33, 48 px)
TIE = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 30.0), marker_radius_px=4.0,
                  stick_bgr=(30, 30, 30), lookalikes=(A.LookAlike(33.0, 90.0 + 100.0),))
N = 100
#: 40° with a slow start: 0.33-0.44°/frame where θ passes 3-6°
THETA = ramp(N, 40.0)
DOTS = ["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px"]


def nearest(blobs: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point of ``xy`` (K, 2): the index of the nearest of ``blobs`` (B, 2) and its distance, px."""
    d = np.hypot(*(xy[:, None, :] - blobs[None, :, :]).transpose(2, 0, 1))
    return d.argmin(axis=1), d.min(axis=1)


@pytest.mark.parametrize("noise,seed", [(2.0, 8), (3.0, 2), (5.0, 1)], ids=["noise2", "noise3", "noise5"])
def test_of_tied_pairs_that_turn_alike_the_true_pair_is_taken(tmp_path, noise, seed):
    """Why this scene tells the rule apart: the stick crosses the ring around the stick dot on both sides
    (it reaches past it), which inflates that dot's image-implied centroid noise (sigma ~0.15 px; ~0.005 px
    for the centre dot and the look-alike, on plain body smoothed by H.264), so the true pair's theta sd
    is 0.45-0.8° and it counts as turned (|θ| > max(3°, 8 sd)) only from 3.7-6°, while the (centre,
    look-alike) pair counts from 3°.  On this slow start the first hypothesis past 3° is a look-alike's
    pair; the rule takes the true pair, the first in the acquisition's order, which agrees with it.

    Measured at noise 2, 3 and 5, seeds 1-8: taking the first past 3° adopts a look-alike's pair in all
    24 (reference 33 or 48 px long; θ RMSE 0.10-0.69°, max 0.23-1.0°; on these three cases RMSE
    0.47-0.69°, max 0.91-1.01°); the rule adopts the true pair in all 24 (RMSE 0.09-0.16°, max <= 0.43°).
    The dots tell the two apart every time, θ alone not always."""
    spec = replace(TIE, noise_sigma=noise)
    path = tmp_path / "tie.mp4"
    truth = A.render_video(path, THETA, spec=spec, fps=30.0, seed=seed)
    true_xy = truth[DOTS].to_numpy(np.float64).reshape(N, 2, 2)
    look_xy = truth[["l0_x_px", "l0_y_px"]].to_numpy(np.float64)
    # the premise: on frame 0 as decoded, three tied pairs -- (centre, stick dot) first, then each with the look-alike
    found = find_pattern_in_image(read_frame(path, 0))
    assert found is not None and len(found.tied) == 2
    blobs0 = np.vstack([true_xy[0], look_xy[:1]])  # 0: centre dot, 1: stick dot, 2: look-alike
    pairs = []
    for f in (found, *found.tied):
        which, dist = nearest(blobs0, f.xy)
        assert dist.max() < 1.5, dist
        pairs.append(sorted(which.tolist()))
    assert pairs == [[0, 1], [0, 2], [1, 2]]

    df, s = track_video(path)
    tracked = (df["status"] == "tracked").to_numpy()
    err = (df["theta_deg"] - truth["theta_deg"]).to_numpy()[tracked]
    rmse = float(np.sqrt(np.mean(err**2)))
    ref = df.loc[0, DOTS].to_numpy(np.float64).reshape(2, 2)  # the adopted pattern's reference (frame 0, θ = 0)
    print(f"noise {noise:g} seed {seed}: reference {ref.round(1).tolist()} px, span {s.span_px:.2f} px, "
          f"rmse {rmse:.3f} deg, max {np.abs(err).max():.3f} deg, coverage {tracked.mean():.3f}")
    assert s.n_dots == 2 and s.first_tracked_frame == 0 and s.warnings == ()
    assert tracked.mean() >= 0.95, tracked.mean()
    # the adopted pattern's dots are the true ones: its reference ...
    which, dist = nearest(blobs0, ref)
    assert sorted(which.tolist()) == [0, 1] and dist.max() < 1.5, (which, dist)
    assert nearest(look_xy[:1], ref)[1].min() > 20.0
    # ... and every tracked frame's dots
    got = df[DOTS].to_numpy(np.float64).reshape(N, 2, 2)[tracked]
    d = np.hypot(*(got[:, :, None, :] - true_xy[tracked][:, None, :, :]).transpose(3, 0, 1, 2))
    assert np.nanmax(d.min(axis=2)) < 1.5 and np.nanmax(d.min(axis=1)) < 1.5
    # the summary says where: the true pair's centroid and spacing (a look-alike's pair: 33 or 48 px apart)
    centre = np.median(true_xy[tracked].mean(axis=1), axis=0)
    assert np.hypot(*(np.array(s.position_px) - centre)) < 1.5, (s.position_px, centre)
    assert abs(s.span_px - 30.0) < 1.5, s.span_px
    # θ as the true pair measures it (a look-alike's pair on these cases: RMSE >= 0.47°, max >= 0.9°)
    assert rmse <= 0.25, rmse
    assert np.abs(err).max() <= 0.6, np.abs(err).max()


@pytest.mark.parametrize("angle,dist,noise,seed", [(45.0, 30.0, 2.0, 1), (45.0, 30.0, 3.0, 2), (50.0, 29.0, 2.0, 4)],
                         ids=["45deg-noise2", "45deg-noise3", "50deg-noise2"])
def test_a_lookalike_within_60_degrees_loses_the_tie_to_the_stick(tmp_path, angle, dist, noise, seed):
    """The known limit of docs/tracking.md: a look-alike printed less than ~60° round from the stick dot, at its
    distance, makes a look-alike's pair the most compact (here 23-25 px against the true 30 px), and the motion
    cannot tell them apart (all turn with the object).  The indicating stick does: between the centre dot and the
    stick dot the image shows the stick, beside a look-alike the body.  Measured on these three scenes before the
    stick rule: a look-alike's pair taken in all three (θ RMSE 0.50-1.08°); now the true pair (0.10-0.21°)."""
    spec = replace(TIE, noise_sigma=noise, lookalikes=(A.LookAlike(dist, 90.0 + angle),))
    path = tmp_path / "tie60.mp4"
    truth = A.render_video(path, THETA, spec=spec, fps=30.0, seed=seed)
    true_xy = truth[DOTS].to_numpy(np.float64).reshape(N, 2, 2)
    blobs0 = np.vstack([true_xy[0], truth[["l0_x_px", "l0_y_px"]].to_numpy(np.float64)[:1]])
    img = read_frame(path, 0)
    found = find_pattern_in_image(img)
    assert found is not None and len(found.tied) == 2
    # the premise: the most compact pair (first in the acquisition's order) holds the look-alike
    assert 2 in nearest(blobs0, found.xy)[0].tolist()
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    contrast = {tuple(sorted(nearest(blobs0, f.xy)[0].tolist())): stick_contrast(grey, f.xy, 4.0)[0]
                for f in (found, *found.tied)}
    assert contrast[(0, 1)] > 150.0 and max(contrast[(0, 2)], contrast[(1, 2)]) < 60.0, contrast

    df, s = track_video(path)
    ref = df.loc[0, DOTS].to_numpy(np.float64).reshape(2, 2)
    assert sorted(nearest(blobs0, ref)[0].tolist()) == [0, 1]
    tracked = (df["status"] == "tracked").to_numpy()
    err = (df["theta_deg"] - truth["theta_deg"]).to_numpy()[tracked]
    assert tracked.mean() >= 0.95 and float(np.sqrt(np.mean(err**2))) < 0.3


def test_without_a_visible_stick_the_acquisition_order_stands(tmp_path):
    """A stick of the body's own colour says nothing: the tie keeps the acquisition's order (as before the rule)."""
    spec = replace(TIE, noise_sigma=2.0, stick_bgr=TIE.body_bgr, lookalikes=(A.LookAlike(30.0, 90.0 + 45.0),))
    path = tmp_path / "nostick.mp4"
    A.render_video(path, THETA[:5], spec=spec, fps=30.0, seed=1)
    img = read_frame(path, 0)
    found = find_pattern_in_image(img)
    assert found is not None and len(found.tied) == 2
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    c = [stick_contrast(grey, f.xy, 4.0)[0] for f in (found, *found.tied)]
    assert max(c) - sorted(c)[-2] < STICK_MARGIN, c
