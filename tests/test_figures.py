"""The figures (analysis/figures.py): what they plot, their size, fonts, units, formats; no backend switch.

Each ``*_figure`` returns a matplotlib Figure; the tests read the plotted
data and labels back from it and check it against the journal rules
(:func:`figure_problems`).  The campaign figures are tested on a real
campaign in tests/test_campaign.py.
"""

from __future__ import annotations

import io
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba

from rotrack.analysis.events import detect_flipout, detect_onset, find_plateaus, rest_angles
from rotrack.analysis.figures import (
    check_formats,
    experiment_figure,
    figure_problems,
    friction_figure,
    friction_phase_figure,
    instabil_comparison_figure,
    instabil_results_figure,
    new_figure,
    pull_figure,
    rest_angle_preload_figure,
    save_figure,
    stiffness_figure,
    styled,
)
from rotrack.analysis.results import Events
from rotrack.model import FingerParams, rest_angle_deg
from rotrack.calibration.friction import analyse_run
from rotrack.errors import InputError
from tests.event_scenes import DURATIONS, SLIP_LEVELS, simulate_tracked_run


def finger_table() -> pd.DataFrame:
    rows = []
    for o in (10.0, 20.0):
        for P in (0.2, 0.4, 0.6, 0.8):
            rows.append(dict(offset_mm=o, pressure_bar=P, preload_N=10 * P, k_x_N_per_mm=0.3 + 0.01 * o,
                             k_y_N_per_mm=0.5 + P, k_z_N_per_mm=0.16, preload_spread_N=0.05,
                             k_x_spread_N_per_mm=0.01, k_y_spread_N_per_mm=0.02, k_z_spread_N_per_mm=0.0))
    return pd.DataFrame(rows)


def test_formats_and_atomic_files(tmp_path):
    assert check_formats("pdf, PNG,svg") == ("pdf", "png", "svg")
    with pytest.raises(InputError, match=r"--format: got 'jpg'"):
        check_formats("pdf,jpg")
    fig = stiffness_figure(finger_table())
    files = save_figure(fig, tmp_path / "stiff", formats="pdf,png,svg")
    assert [f.name for f in files] == ["stiff.pdf", "stiff.png", "stiff.svg"]
    assert files[0].read_bytes()[:5] == b"%PDF-" and files[1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in files[2].read_bytes()[:500]
    assert not list(tmp_path.glob(".*"))  # no temporary left behind
    with pytest.raises(InputError, match="must end in .png, .pdf or .svg"):
        save_figure(fig, tmp_path / "x.jpg")
    with pytest.raises(InputError, match="does not exist"):
        save_figure(fig, tmp_path / "nope" / "x.png")
    # PDF is vector: no image of the plot inside, the text is text
    assert b"/Subtype /Image" not in files[0].read_bytes()


def test_importing_and_saving_never_switches_the_backend(tmp_path):
    code = (
        "import matplotlib; matplotlib.use('svg'); b0 = matplotlib.get_backend();"
        "import rotrack.analysis.figures as F, rotrack.analysis.campaign, rotrack.analysis.optimize;"
        "import pandas as pd;"
        f"F.save_figure(F.new_figure(), r'{tmp_path / 'e.png'}');"
        "print(b0, matplotlib.get_backend())"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    b0, b1 = r.stdout.split()
    assert b0 == b1 == "svg"


def test_stiffness_figure_plots_the_table():
    t = finger_table()
    fig = stiffness_figure(t)
    assert figure_problems(fig) == []
    assert fig.get_figwidth() * 25.4 == pytest.approx(180.0)
    axes = fig.axes
    assert len(axes) == 4
    assert [ax.get_ylabel() for ax in axes] == ["stiffness $k_x$ [N/mm]", "stiffness $k_y$ [N/mm]",
                                               "stiffness $k_z$ [N/mm]", "preload $f_p = |f_y|$ [N]"]
    assert axes[3].get_xlabel() == "pressure [bar]"
    for ax, col in zip(axes, ("k_x_N_per_mm", "k_y_N_per_mm", "k_z_N_per_mm", "preload_N")):
        assert len(ax.containers) == 2  # one series (with its error bars) per offset
        for cont, o in zip(ax.containers, (10.0, 20.0)):
            ln = cont.lines[0]
            assert cont.get_label() == f"offset {o:g} mm"
            g = t[t["offset_mm"] == o]
            assert list(ln.get_xdata()) == pytest.approx(list(g["pressure_bar"]))
            assert list(ln.get_ydata()) == pytest.approx(list(g[col]))
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["offset 10 mm", "offset 20 mm"]


def test_friction_figure_shades_min_max_and_draws_the_reference_on_request():
    s = pd.DataFrame({"surface": ["ordinary"] * 3 + ["high"] * 3, "pressure_bar": [0.4, 0.8, 1.2] * 2,
                      "mu": [0.55, 0.6, 0.62, 0.9, 0.95, 1.0], "mu_min": [0.5, 0.55, 0.6, 0.85, 0.9, 0.97],
                      "mu_max": [0.6, 0.66, 0.65, 0.95, 1.0, 1.05]})
    fig = friction_figure(s)
    assert figure_problems(fig) == []
    ax = fig.axes[0]
    assert ax.get_ylabel() == "friction coefficient $f_t/f_n$ [–]" and ax.get_xlabel() == "pressure [bar]"
    assert len(ax.lines) == 2 and not any("reference" in ln.get_label() for ln in ax.lines)
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 2
    high = [ln for ln in ax.lines if ln.get_label() == "high"][0]
    assert list(high.get_ydata()) == pytest.approx([0.9, 0.95, 1.0])
    ys = bands[0].get_paths()[0].vertices[:, 1]  # "high" sorts first: its band spans 0.85 .. 1.05
    assert ys.min() == pytest.approx(0.85) and ys.max() == pytest.approx(1.05)
    fig = friction_figure(s, reference_mu=0.6)
    ref = [ln for ln in fig.axes[0].lines if "reference" in ln.get_label()]
    assert len(ref) == 1 and list(ref[0].get_ydata()) == [0.6, 0.6]


def test_friction_phase_figure_shades_stick_transition_slide():
    d = np.linspace(0.0, 30.0, 1500)
    f_n = np.full_like(d, 5.0)
    f_t = 3.0 * np.tanh(d / 3.0) + 0.01 * np.sin(d * 7)  # stick slope 1 N/mm, slides at mu = 0.6
    fit = analyse_run(d, f_t, f_n)
    fig = friction_phase_figure(pd.DataFrame({"displacement_mm": d, "f_t_N": f_t, "f_n_N": f_n}), fit)
    assert figure_problems(fig) == []
    a, b = fig.axes
    assert a.get_ylabel() == "tangential force $f_t$ [N]" and b.get_xlabel() == "robot displacement [mm]"
    for ax in (a, b):
        spans = [p for p in ax.patches]
        assert [p.get_label() for p in spans] == ["stick phase", "transition phase", "slide phase"]
        assert spans[0].get_x() + spans[0].get_width() == pytest.approx(fit.stick_end_mm)
        assert spans[2].get_x() == pytest.approx(fit.slide_start_mm)
    mu_line = [ln for ln in b.lines if ln.get_label().startswith("μ =")][0]
    assert mu_line.get_ydata()[0] == pytest.approx(fit.mu) and fit.mu == pytest.approx(0.6, abs=0.01)
    ratio = [ln for ln in b.lines if ln.get_label() == "$f_t/f_n$ measured"][0]
    assert ratio.get_ydata() == pytest.approx(f_t / f_n)


def test_pull_figure_plots_the_measured_pulls():
    df = pd.DataFrame({"offset_mm": [10, 10, 30, 30], "pressure_bar": [0.5, 1.0, 0.5, 1.0],
                       "pull_N": [2.0, 0.0, 2.0, 4.0], "pull_min_N": [1.8, 0.0, 1.9, 3.8],
                       "pull_max_N": [2.1, 0.0, 2.2, 4.1]})
    fig = pull_figure(df)
    assert figure_problems(fig) == []
    ax = fig.axes[0]
    assert ax.get_ylabel() == "max pull force $f_z$ [N]"
    series = [c for c in ax.containers if c.get_label().startswith("offset")]
    assert [c.get_label() for c in series] == ["offset 10 mm", "offset 30 mm"]
    assert list(series[1].lines[0].get_ydata()) == [2.0, 4.0]
    lo, hi = series[1].lines[1][0].get_ydata(), series[1].lines[1][1].get_ydata()  # the error-bar caps
    assert list(lo) == pytest.approx([1.9, 3.8]) and list(hi) == pytest.approx([2.2, 4.1])


def test_experiment_figure_marks_the_events():
    sim = simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=7, video_start_s=2.0)
    syn = sim.synced()
    on = detect_onset(syn)
    fo = detect_flipout(syn, markers=sim.theta_df, ft_log=sim.ft_log)
    ra = rest_angles(syn, find_plateaus(sim.pressure_log), flipout=fo)
    fig = experiment_figure(syn, Events(on, fo, tuple(ra)), title="sim")
    assert figure_problems(fig) == []
    a, b, c = fig.axes
    assert [ax.get_ylabel() for ax in (a, b, c)] == ["θ [deg]", "pressure [bar]", "force [N]"]
    assert c.get_xlabel() == "video time [s]"
    theta = [ln for ln in a.lines if ln.get_label() == "θ measured"][0]
    np.testing.assert_array_equal(theta.get_ydata(), syn["theta_deg"].to_numpy())
    vlines = {ln.get_label(): ln.get_xdata()[0] for ln in a.lines if ln.get_label().startswith(("onset", "flip-out"))}
    assert vlines[f"onset (|θ| ≥ 5°), frame {on.frame}"] == pytest.approx(on.time_s)
    assert [v for k, v in vlines.items() if k.startswith("flip-out")][0] == pytest.approx(fo.slip_time_s)
    rest = [ln for ln in a.lines if ln.get_label() == "rest angle (settle window median)"]
    assert len(rest) == 1 and rest[0].get_ydata()[0] == pytest.approx(ra[0].theta_deg)
    assert all(r.settled for r in ra) and not any("not settled" in t for t in legend_texts(fig))
    force = [ln for ln in c.lines if ln.get_label().startswith("normal force")][0]
    np.testing.assert_array_equal(force.get_ydata(), syn["normal_N"].to_numpy())


def test_the_checker_finds_what_a_paper_would_not_take():
    with styled():
        fig = new_figure("single", 60)
        ax = fig.subplots()
        ax.plot([0, 0.5, 1], [1, 1, 0], marker="o", label="a series with a long name")
        ax.set_xlabel("time")  # no unit
        ax.set_ylabel("θ [deg]")
        ax.text(0.5, 0.5, "tiny", fontsize=5)
        ax.legend(loc="lower right")  # over the point (1, 0)
    probs = figure_problems(fig)
    assert any("x label 'time' has no unit" in p for p in probs)
    assert any("'tiny' is 5 pt" in p for p in probs)
    assert any("the legend covers" in p for p in probs)
    with pytest.raises(InputError, match="width"):
        new_figure("wide")


def test_a_figure_legend_wider_than_the_column_is_a_problem_and_is_avoided():
    """Found on a campaign of two conditions: the single-column legend in 2 columns was cut at the page edge."""
    from rotrack.analysis import figures as F

    labels = ["finger SoftGripping, surface rubber, offset 20 mm", "bisector (model = measured) of every panel"]
    with F.styled():
        fig = F.new_figure("single", 60.0)
        ax = fig.subplots()
        for i, lb in enumerate(labels):
            ax.plot([0, 1], [i, i + 1], label=lb)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=2)
        assert any("wider than the figure" in p for p in F.figure_problems(fig))
    # rotrack's own figures take as many legend columns as fit (friction_figure asks for 2)
    s = pd.DataFrame({"surface": [labels[0]] * 2 + [labels[1]] * 2, "pressure_bar": [0.4, 0.8] * 2,
                      "mu": [0.55, 0.6, 0.9, 0.95], "mu_min": [0.5, 0.55, 0.85, 0.9], "mu_max": [0.6, 0.66, 0.95, 1.0]})
    fig = friction_figure(s)
    assert figure_problems(fig) == []
    assert len(fig.legends) == 1


def test_an_axes_legend_past_the_figure_edge_or_over_another_is_a_problem():
    """Found drawing rest_angle_preload with a long legend entry: each panel's legend (below it) was cut at the
    page edges and ran into the other's, and figure_problems said nothing (it checked only figure legends)."""
    long = "measured, not settled (θ still drifting)"
    for label, want in ((long, True), ("measured", False)):
        with styled():
            fig = new_figure("double", 90.0)
            axes = fig.subplots(1, 2, sharey=True)
            for letter, ax in zip("ab", axes):
                for i in range(6):
                    ax.plot([0, 1], [i, i + 1], label=f"$k_n$ = {0.25 * (i + 1):g} N/mm" + " (reference)" * (i == 2))
                ax.plot([0.5], [2], ls="none", marker="D", label=label)
                ax.set_xlabel("preload [N]")
                ax.set_title(f"({letter})", loc="left")
                ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=7)
            axes[0].set_ylabel("θ [deg]")
        probs = figure_problems(fig)
        assert any("legend of axes '(b)' reaches past the figure's edge" in p for p in probs) is want, probs
        assert any("legend of axes '(a)' and the legend of axes '(b)' overlap" in p for p in probs) is want, probs
        if not want:
            assert probs == []


# --------------------------------------------------------------------------
# rest angles whose plateau did not settle (RestAngle.settled False)
# --------------------------------------------------------------------------

WHITE = to_rgba("white")


def legend_texts(fig) -> list[str]:
    """Every legend entry of ``fig``: its figure legends' and its axes' legends'."""
    legs = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for leg in legs for t in leg.get_texts()]


def rest_angle_tables(unsettled: tuple[str, int] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A 3-experiment campaign as its (summary, plateau table): each plateau measured at the model's θ_r.

    ``unsettled = (name, plateau)``: that plateau is still turning at its
    end, 8° short of θ_r, ``settled`` False (as the benchmark's off rest
    angles were).
    """
    rows, summ = [], []
    for name, finger, k_t in (("a", "red", 0.16), ("b", "red", 0.15), ("c", "blue", 0.14)):
        grip = FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=k_t, mu=0.5, radius_mm=30.0)
        for i, bar in enumerate((2.0, 2.55, 2.7, 2.85)):
            th = float(rest_angle_deg(grip, 2.0 * bar))
            off = (name, i) == unsettled
            rows.append(dict(name=name, plateau=i, pressure_bar=bar, normal_N=np.nan, preload_N=2.0 * bar,
                             preload_source="ft_log", measured_deg=th - 8.0 * off, predicted_deg=th,
                             error_deg=-8.0 * off, settled=not off, condition_finger=finger))
        summ.append(dict(name=name, onset_preload_N=30.0 * k_t + 0.2, predicted_instability_preload_N=30.0 * k_t,
                         flipout_pressure_bar=3.0, flipout_angle_deg=30.0, predicted_flipout_angle_deg=30.5,
                         preload_source="ft_log", condition_finger=finger))
    return pd.DataFrame(summ), pd.DataFrame(rows)


def campaign_rest_angle_figures(summary, plateaus) -> dict:
    return {"instabil_results": instabil_results_figure(plateaus, summary, group_by=["finger"]),
            "instabil_comparison": instabil_comparison_figure(summary, plateaus),
            "rest_angle_preload": rest_angle_preload_figure(radius_mm=30.0, k_n_N_per_mm=0.5, k_t_N_per_mm=0.16,
                                                            mu=0.5, measured=plateaus)}


def test_an_unsettled_rest_angle_is_drawn_open_and_named_in_the_legend():
    """A still-turning θ is no rest angle: the campaign figures draw it open (hollow), say so, and keep it off the line.

    Before: drawn exactly like a settled one (the benchmark's rest angles
    3-15° off the truth were all such plateaus)."""
    summary, plateaus = rest_angle_tables(unsettled=("b", 1))
    bad = plateaus[~plateaus["settled"]].iloc[0]
    good = plateaus[plateaus["settled"]]
    csv = pd.read_csv(io.StringIO(plateaus.to_csv(index=False)))  # plateaus.csv read back: the same figures
    for table in (plateaus, csv):
        figs = campaign_rest_angle_figures(summary, table)
        for name, fig in figs.items():
            assert figure_problems(fig) == [], name
            per_legend = 2 if name == "rest_angle_preload" else 1  # rest_angle_preload: a legend per panel
            assert sum("not settled" in t for t in legend_texts(fig)) == per_legend, name
        # instabil_results: b's line joins its three settled plateaus; the fourth is an open marker off it
        red = figs["instabil_results"].axes[0]
        (line,) = [ln for ln in red.lines if ln.get_label() == "b: measured rest angle"]
        assert list(line.get_xdata()) == [2.0, 2.7, 2.85] and to_rgba(line.get_markerfacecolor()) != WHITE
        (hollow,) = [ln for ln in red.lines if len(ln.get_xdata()) and to_rgba(ln.get_markerfacecolor()) == WHITE]
        assert hollow.get_linestyle() == "None" and hollow.get_color() == line.get_color()
        assert list(hollow.get_xdata()) == [2.55] and hollow.get_ydata()[0] == pytest.approx(bad["measured_deg"])
        assert not [ln for ln in figs["instabil_results"].axes[1].lines
                    if len(ln.get_xdata()) and to_rgba(ln.get_markerfacecolor()) == WHITE]
        leg = figs["instabil_results"].legends[0]
        key = [h for h, t in zip(leg.legend_handles, leg.get_texts()) if "not settled" in t.get_text()][0]
        assert to_rgba(key.get_markerfacecolor()) == WHITE
        # instabil_comparison (c): the unsettled plateau open in its group's colour, the others filled
        c = figs["instabil_comparison"].axes[2]
        cols = [col for col in c.collections if len(col.get_offsets())]
        hollow = [col for col in cols if to_rgba(col.get_facecolors()[0]) == WHITE]
        filled = [col for col in cols if to_rgba(col.get_facecolors()[0]) != WHITE]
        assert len(hollow) == 1 and np.asarray(hollow[0].get_offsets()).tolist() == [
            pytest.approx([bad["predicted_deg"], bad["measured_deg"]])]
        red_fill = [col for col in filled if col.get_label() == "finger red"][0]
        assert tuple(hollow[0].get_edgecolors()[0]) == pytest.approx(tuple(red_fill.get_facecolors()[0]))
        pts = np.concatenate([col.get_offsets() for col in filled])
        assert sorted(pts[:, 1]) == pytest.approx(sorted(good["measured_deg"]))
        # rest_angle_preload: crosses for the settled, an open diamond for the unsettled, in both panels
        for ax in figs["rest_angle_preload"].axes:
            (cross,) = [ln for ln in ax.lines if ln.get_label() == "measured rest angles"]
            (diamond,) = [ln for ln in ax.lines if ln.get_label() == "measured, not settled"]
            assert cross.get_marker() == "x" and len(cross.get_xdata()) == len(good)
            assert diamond.get_marker() == "D" and to_rgba(diamond.get_markerfacecolor()) == WHITE
            assert list(diamond.get_xdata()) == [bad["preload_N"]]
            assert diamond.get_ydata()[0] == pytest.approx(bad["measured_deg"])


def test_all_settled_rest_angles_draw_as_before():
    """No unsettled plateau: no "not settled" entry, the figures as without the flag (a table without ``settled``)."""
    summary, plateaus = rest_angle_tables()
    figs = campaign_rest_angle_figures(summary, plateaus)
    old = campaign_rest_angle_figures(summary, plateaus.drop(columns="settled"))
    for name, fig in figs.items():
        assert figure_problems(fig) == [], name
        assert not any("not settled" in t for t in legend_texts(fig)), name
        assert legend_texts(fig) == legend_texts(old[name]), name
    red = figs["instabil_results"].axes[0]
    (line,) = [ln for ln in red.lines if ln.get_label() == "b: measured rest angle"]
    assert list(line.get_xdata()) == [2.0, 2.55, 2.7, 2.85]
    c = figs["instabil_comparison"].axes[2]
    assert all(to_rgba(col.get_facecolors()[0]) != WHITE for col in c.collections if len(col.get_offsets()))


def test_experiment_figure_dashes_an_unsettled_rest_angle():
    """The per-experiment figure: an unsettled plateau's bar is dashed and lighter, with its own legend entry."""
    sim = simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=7, video_start_s=2.0)
    syn = sim.synced()
    fo = detect_flipout(syn, markers=sim.theta_df, ft_log=sim.ft_log)
    ra = rest_angles(syn, find_plateaus(sim.pressure_log), flipout=fo)
    assert len(ra) >= 4 and all(r.settled for r in ra)
    ra = [replace(r, settled=False) if i == 2 else r for i, r in enumerate(ra)]  # θ 13.9°: still turning
    fig = experiment_figure(syn, Events(detect_onset(syn), fo, tuple(ra)), title="sim")
    assert figure_problems(fig) == []
    bars = {round(float(ln.get_ydata()[0]), 6): ln for ln in fig.axes[0].lines if ln.get_linewidth() == 3.0}
    assert len(bars) == len(ra)
    for r in ra:
        bar = bars[round(r.theta_deg, 6)]
        if r.settled:
            assert bar.get_linestyle() == "-" and bar.get_alpha() == 0.8
        else:
            assert bar.get_linestyle() == "--" and bar.get_alpha() < 0.8
    texts = legend_texts(fig)
    assert texts.count("rest angle (settle window median)") == 1
    assert texts.count("rest angle, not settled (θ still drifting)") == 1
