"""Grip parameter optimisation: the (pressure, offset) with the largest stable pull capacity.

The paper's section "Grip parameter optimization" asks whether the stability
model can pick the grasp that holds the largest pull, and checks it against
max-pull experiments (:mod:`calibration.pull`).  Here (``docs/optimize.md``):

- **capacity** of a grasp, pulled out along the fingers' contact plane, is
  the friction both contacts can carry: ``C = 2 μ f_n`` with ``f_n`` the
  normal force per finger -- ``f_n = f_p`` (the preload) while the object
  sits at ``θ = 0``, ``f_n = k_t r cos θ_r`` at a rest angle ``θ_r > 0``;
- **stability**: ``f_p <= margin · k_t r`` (the instability preload
  ``f_p^i = k_t r`` of :func:`rotrack.model.instability_preload`, scaled by
  the margin, default 0.8), and -- where rotation is predicted at all
  (``margin > 1``) -- a rest angle that does not slip, ``θ_r < θ_f``.

:func:`recommend_grip` evaluates every (offset, pressure) of a fine grid over
the finger table (:class:`calibration.fingers.FingerCurve`), keeps the stable
ones and returns the one with the largest capacity; :func:`compare_with_pull`
puts it next to measured pull forces; :func:`format_recommendation` prints
both (``rotrack optimize``); :func:`analysis.figures.plot_pull` draws the
measured pull over pressure per offset (the paper's Fig. "max_grip_results")
with the model's capacity.

μ is a number, or taken per pressure from a friction summary for one grip
condition (:func:`friction_mu`: ``[model] friction_table`` /
``rotrack optimize --friction-table``).  All physics comes from
:mod:`rotrack.model`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rotrack.calibration.fingers import REQUIRED_COLUMNS, ROTATION_AXES, FingerCurve, read_finger_table
from rotrack.errors import InputError
from rotrack.model import (FingerParams, instability_preload, instability_preload_N, normal_force_N, rest_angle_deg,
                           slip_angle_deg)
from rotrack.validate import check_number, fmt_g

__all__ = [
    "N_FINGERS",
    "DEFAULT_MARGIN",
    "CANDIDATE_COLUMNS",
    "Recommendation",
    "evaluate_grasps",
    "recommend_grip",
    "VERDICTS",
    "friction_mu",
    "compare_with_pull",
    "format_recommendation",
]

#: Fingers sharing the pull: capacity = N_FINGERS * mu * f_n.
N_FINGERS = 2
#: Default stability margin: stable if f_p <= 0.8 * k_t r.
DEFAULT_MARGIN = 0.8
#: Points of the fine pressure grid per offset (plus the table's pressures and the margin boundary).
FINE_POINTS = 401
#: Columns of :attr:`Recommendation.candidates`.
CANDIDATE_COLUMNS = (
    "offset_mm", "pressure_bar", "preload_N", "k_n_N_per_mm", "k_t_N_per_mm", "instability_preload_N",
    "limit_N", "utilisation", "rest_angle_deg", "slip_angle_deg", "f_n_N", "capacity_N", "stable", "reason",
)
_REL_TOL = 1e-9


#: ``predicted_verdict`` of :func:`compare_with_pull`: what the model says at a measured grasp.
VERDICTS = ("stable", "past margin", "rotates", "slips", "turns away", "not evaluated")

_g = fmt_g


def _positive(name: str, value: Any) -> float:
    return float(check_number(name, value, gt=0))


MuSpec = float | Callable[[float], float]


def friction_mu(table, **conditions) -> Callable[[float], float]:
    """μ as a function of pressure from a friction summary, for one grip condition.

    Parameters
    ----------
    table : path-like or DataFrame
        The friction summary (``rotrack calibrate friction``; docs/friction.md).
    **conditions
        ``surface``, ``contact_area_cm2``, ``offset_axis``, ``offset_mm``
        selecting one parameter set (those given).

    Returns
    -------
    callable
        ``mu(pressure_bar) -> float``: the table's μ, linear in pressure
        between its rows, NaN outside them.  ``mu.describe`` names the table
        and condition.

    Raises
    ------
    InputError
        The table cannot be read, or the conditions do not pick one parameter set.
    """
    from rotrack.calibration.frictiontable import friction_for, read_friction_table

    df = table if isinstance(table, pd.DataFrame) else read_friction_table(table)
    p = sorted({float(x) for x in df["pressure_bar"] if math.isfinite(float(x))})
    probe = friction_for(df, pressure_bar=p[0] if p else None, interpolate=bool(p), **conditions)  # one line if ambiguous
    cache: dict[float, float] = {}

    def mu(pressure_bar: float) -> float:
        key = round(float(pressure_bar), 6)
        if key not in cache:
            try:
                cache[key] = float(friction_for(df, pressure_bar=key, interpolate=True, **conditions).mu)
            except InputError:
                cache[key] = math.nan  # outside the table's pressures
        return cache[key]

    mu.describe = f"mu from {probe.source} ({', '.join(f'{k} = {v}' for k, v in conditions.items()) or 'its one condition'})"
    return mu


def _mu_at(mu: MuSpec, pressure_bar: float) -> float:
    return float(mu(pressure_bar)) if callable(mu) else float(mu)


def _mu_text(mu: MuSpec) -> str:
    return getattr(mu, "describe", "mu per pressure") if callable(mu) else f"mu = {_g(mu)}"


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------


def _table(table) -> pd.DataFrame:
    if isinstance(table, (str, os.PathLike)):
        return read_finger_table(table)
    if not isinstance(table, pd.DataFrame):
        raise InputError(f"table: expected a finger table (path or DataFrame), got {type(table).__name__}")
    src = str(table.attrs.get("source", "finger table"))
    missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(f"{src}: missing column(s) {', '.join(repr(c) for c in missing)} of the finger table")
    if len(table) == 0:
        raise InputError(f"{src}: the finger table has no rows; nothing to optimise")
    return table


def _boundary_roots(curve: FingerCurve, margin: float, radius_mm: float) -> list[float]:
    """Pressures where ``f_p(P) = margin * f_p^i(P)`` (exact: f_p and f_p^i = k_t r are linear per grid interval)."""
    p = np.asarray(curve.pressures_bar, dtype=float)
    g = np.asarray(curve.preloads_N) - margin * instability_preload_N(curve.k_t_grid_N_per_mm, radius_mm)
    roots = [float(p[i]) for i in np.nonzero(g == 0)[0]]
    for i in np.nonzero(g[:-1] * g[1:] < 0)[0]:
        roots.append(float(p[i] + g[i] / (g[i] - g[i + 1]) * (p[i + 1] - p[i])))
    return roots


def evaluate_grasps(curve: FingerCurve, pressures_bar, *, radius_mm: float, mu: MuSpec,
                    margin: float = DEFAULT_MARGIN) -> pd.DataFrame:
    """The model at each pressure of one offset: preload, stiffness, capacity, stability.

    Parameters
    ----------
    curve : FingerCurve
        One offset and axis of the finger table.
    pressures_bar : array_like
        Pressures to evaluate, bar; those outside the curve's range are
        rows with ``stable = False`` and reason "outside the table".
    radius_mm, margin : float
        Contact radius (mm, > 0), stability margin (> 0).
    mu : float or callable
        Friction coefficient (> 0), or ``mu(pressure_bar)`` (:func:`friction_mu`;
        NaN where unknown: the row is not evaluated).

    Returns
    -------
    pandas.DataFrame
        :data:`CANDIDATE_COLUMNS`: ``instability_preload_N = k_t r``,
        ``limit_N = margin k_t r``, ``utilisation = f_p / (k_t r)``,
        ``rest_angle_deg`` (0 below ``k_t r``, NaN: no rest angle),
        ``slip_angle_deg``, ``f_n_N`` (normal force per finger at rest:
        ``f_p`` at 0°, ``k_t r cos θ_r`` at ``θ_r``), ``capacity_N =
        2 μ f_n`` (for every row the model can evaluate), ``stable`` and
        ``reason`` (empty when stable).
    """
    r = _positive("radius_mm", radius_mm)
    if not callable(mu):
        mu = _positive("mu", mu)
    marg = _positive("margin", margin)
    P = np.atleast_1d(np.asarray(pressures_bar, dtype=float))
    rows = []
    for p in P:
        row: dict[str, Any] = {"offset_mm": curve.offset_mm, "pressure_bar": float(p)}
        fp, kn, kt = (float(curve.preload_N(p)), float(curve.k_n(p)), float(curve.k_t(p)))
        row.update(preload_N=fp, k_n_N_per_mm=kn, k_t_N_per_mm=kt)
        nan = math.nan
        if not (math.isfinite(fp) and math.isfinite(kn) and math.isfinite(kt)):
            row.update(instability_preload_N=nan, limit_N=nan, utilisation=nan, rest_angle_deg=nan,
                       slip_angle_deg=nan, f_n_N=nan, capacity_N=nan, stable=False,
                       reason=f"outside the table's pressures {_g(curve.pressure_min_bar)}.."
                              f"{_g(curve.pressure_max_bar)} bar")
            rows.append(row)
            continue
        fp = max(fp, 0.0)
        m = _mu_at(mu, float(p))
        if kn <= 0 or kt <= 0 or not math.isfinite(m):
            why = (f"no mu at {_g(p)} bar ({_mu_text(mu)})" if not math.isfinite(m)
                   else f"k_n = {_g(kn)}, k_t = {_g(kt)} N/mm: the model needs both > 0")
            row.update(instability_preload_N=nan, limit_N=nan, utilisation=nan, rest_angle_deg=nan,
                       slip_angle_deg=nan, f_n_N=fp, capacity_N=N_FINGERS * m * fp if math.isfinite(m) else nan,
                       stable=False, reason=why)
            rows.append(row)
            continue
        prm = FingerParams(k_n_N_per_mm=kn, k_t_N_per_mm=kt, mu=m, radius_mm=r)
        fpi = instability_preload(prm)
        limit = marg * fpi
        row.update(instability_preload_N=fpi, limit_N=limit, utilisation=fp / fpi if fpi > 0 else math.inf)
        th_r = float(rest_angle_deg(prm, fp))
        th_f = float(slip_angle_deg(prm, fp))
        # normal force per finger at rest (f_n = f_p at 0 deg; k_t r cos(theta_r) at a rest angle)
        f_n = nan if math.isnan(th_r) else float(normal_force_N(prm, fp, th_r))
        row.update(rest_angle_deg=th_r, slip_angle_deg=th_f, f_n_N=f_n, capacity_N=N_FINGERS * m * f_n)
        reason = ""
        if fp > limit * (1 + _REL_TOL) + 1e-12:
            reason = (f"preload {_g(fp)} N > margin {_g(marg)} x k_t r = {_g(limit)} N "
                      f"(instability preload {_g(fpi)} N)")
        elif math.isnan(th_r):
            reason = "rotation predicted with no rest angle: the object turns away"
        elif th_r > 0 and not math.isnan(th_f) and th_r >= th_f:
            reason = f"rotation predicted to rest angle {_g(th_r)} deg >= slip angle {_g(th_f)} deg: slips"
        row.update(stable=not reason, reason=reason)
        rows.append(row)
    out = pd.DataFrame(rows, columns=list(CANDIDATE_COLUMNS))
    out["stable"] = out["stable"].astype(bool)
    return out


# --------------------------------------------------------------------------
# recommendation
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Recommendation:
    """The best grasp of :func:`recommend_grip` and everything it was chosen from.

    Attributes
    ----------
    offset_mm, pressure_bar : float
        The recommended grasp.
    preload_N, k_n_N_per_mm, k_t_N_per_mm : float
        The finger there (per finger).
    capacity_N : float
        Predicted pull capacity ``2 μ f_n``, N (both fingers).
    limit_N : float
        ``margin · k_t r`` there, N.
    limited_by : str
        Why not more: ``"stability margin"`` (``f_p`` reached
        ``margin · k_t r``), ``"table pressure range"`` (the highest
        pressure tabulated is stable), ``"slip"`` (next pressure slips) or
        ``"interior maximum"``.
    margin, radius_mm : float
    mu : float
        μ at the recommended grasp.
    mu_source : str
        ``"mu = 0.5"`` or the friction table and condition it came from.
    axis : str
    source : str
        The finger table.
    candidates : pandas.DataFrame
        Every evaluated (offset, pressure): :data:`CANDIDATE_COLUMNS`.
    per_offset : pandas.DataFrame
        The best stable candidate per offset (``offset_mm, pressure_bar,
        preload_N, capacity_N, limited_by``; NaN when an offset has none).
    table : pandas.DataFrame
        The finger table (for :func:`compare_with_pull`).
    """

    offset_mm: float
    pressure_bar: float
    preload_N: float
    k_n_N_per_mm: float
    k_t_N_per_mm: float
    capacity_N: float
    limit_N: float
    limited_by: str
    margin: float
    mu: float
    radius_mm: float
    axis: str
    source: str
    candidates: pd.DataFrame = field(repr=False)
    per_offset: pd.DataFrame = field(repr=False)
    table: pd.DataFrame = field(repr=False)
    mu_source: str = ""
    mu_spec: Any = field(default=None, repr=False)

    @property
    def n_fingers(self) -> int:
        return N_FINGERS

    def as_dict(self) -> dict:
        """The scalar fields, JSON-serialisable."""
        keys = ("offset_mm", "pressure_bar", "preload_N", "k_n_N_per_mm", "k_t_N_per_mm", "capacity_N",
                "limit_N", "limited_by", "margin", "mu", "mu_source", "radius_mm", "axis", "source")
        d = {k: getattr(self, k) for k in keys}
        d["n_fingers"] = N_FINGERS
        return d


def _best(stable: pd.DataFrame) -> pd.Series:
    """Largest capacity; ties: smallest utilisation, then lowest pressure, then lowest offset."""
    cap = stable["capacity_N"].to_numpy(dtype=float)
    top = cap.max()
    tied = stable[cap >= top - 1e-9 * max(1.0, abs(top))]
    return tied.sort_values(["utilisation", "pressure_bar", "offset_mm"], kind="stable").iloc[0]


def _limited_by(grid: pd.DataFrame, best: pd.Series, roots: list[float], p_max: float) -> str:
    p = float(best["pressure_bar"])
    if any(abs(p - x) <= 1e-9 * max(1.0, abs(x)) for x in roots):
        return "stability margin"
    if abs(p - p_max) <= 1e-12 * max(1.0, p_max):
        return "table pressure range"
    if abs(float(best["utilisation"]) - 1.0) <= 1e-6 and float(best["rest_angle_deg"]) == 0.0:
        return "rotation onset (f_n falls once the object turns)"
    after = grid[grid["pressure_bar"] > p].sort_values("pressure_bar")
    if len(after):
        nxt = after.iloc[0]
        if not nxt["stable"]:
            return "slip" if "slip" in nxt["reason"] or "turns away" in nxt["reason"] else "stability margin"
    return "interior maximum"


def recommend_grip(table, *, radius_mm: float, mu: MuSpec, axis: str, margin: float = DEFAULT_MARGIN,
                   pressures=None, offsets=None, fine_points: int = FINE_POINTS) -> Recommendation:
    """The (offset, pressure) with the largest predicted pull capacity among the stable grasps.

    Parameters
    ----------
    table : DataFrame or path-like
        The finger table (:func:`calibration.fingers.read_finger_table`).
    radius_mm : float
        Contact radius ``r`` (object centre to contact), mm, > 0.
    mu : float or callable
        Friction coefficient finger/object, > 0; or μ per pressure from a
        friction summary (:func:`friction_mu`).
    axis : {"x", "z"}
        Rotation axis (``k_n = k_y``; ``k_t = k_z`` about x, ``k_x`` about z).
    margin : float
        Stable means ``f_p <= margin · k_t r``; default 0.8 (the paper saw
        rotation begin below the predicted ``k_t r``).  Values > 1 admit
        predicted rotation, then only if the rest angle does not slip.
    pressures : array_like, optional
        Pressures to evaluate at every offset, bar.  Default: per offset a
        fine grid of ``fine_points`` over the table's range plus the
        tabulated pressures plus the exact pressure where
        ``f_p = margin · k_t r`` (so a binding margin is hit exactly).
    offsets : array_like, optional
        Offsets, mm; default the table's.  Others are interpolated linearly
        between the bracketing table offsets (none outside the table).
    fine_points : int
        Size of the default pressure grid, >= 2.

    Returns
    -------
    Recommendation

    Raises
    ------
    InputError
        Bad numbers or axis, an empty table, an offset outside the table, or
        no stable candidate with a capacity > 0 (the message says why: the
        smallest ``f_p / (margin k_t r)`` found, or that all stable
        candidates have zero preload).
    """
    df = _table(table)
    src = str(df.attrs.get("source", "finger table"))
    r = _positive("radius_mm", radius_mm)
    m = mu if callable(mu) else _positive("mu", mu)
    marg = _positive("margin", margin)
    if axis not in ROTATION_AXES:
        raise InputError(f"axis: got {axis!r}, expected 'x' or 'z' (the rotation axis)")
    if isinstance(fine_points, bool) or not isinstance(fine_points, int) or fine_points < 2:
        raise InputError(f"fine_points: got {fine_points!r}, expected an integer >= 2")
    if offsets is None:
        offs = np.unique(df["offset_mm"].to_numpy(dtype=float))
    else:
        offs = np.unique(np.atleast_1d(np.asarray(offsets, dtype=float)))
        if offs.size == 0:
            raise InputError("offsets: empty; give at least one offset (mm) or None for the table's")
    user_p = None
    if pressures is not None:
        user_p = np.unique(np.atleast_1d(np.asarray(pressures, dtype=float)))
        if user_p.size == 0 or not np.isfinite(user_p).all() or (user_p < 0).any():
            raise InputError("pressures: expected one or more finite pressures >= 0 (bar)")

    grids, per = [], []
    for o in offs:
        curve = FingerCurve.from_table(df, offset_mm=float(o), axis=axis)
        roots = _boundary_roots(curve, marg, r)
        if user_p is None:
            p = np.unique(np.concatenate([np.linspace(curve.pressure_min_bar, curve.pressure_max_bar, fine_points),
                                          np.asarray(curve.pressures_bar), roots,
                                          _boundary_roots(curve, 1.0, r) if marg > 1 else []]))
        else:
            p = user_p
            roots = [x for x in roots if np.any(np.abs(user_p - x) <= 1e-9 * max(1.0, x))]
        grid = evaluate_grasps(curve, p, radius_mm=r, mu=m, margin=marg)
        grids.append(grid)
        ok = grid[grid["stable"] & (grid["capacity_N"] > 0)]
        if len(ok):
            b = _best(ok)
            p_max = float(min(curve.pressure_max_bar, p.max()))
            per.append({"offset_mm": float(o), "pressure_bar": float(b["pressure_bar"]),
                        "preload_N": float(b["preload_N"]), "capacity_N": float(b["capacity_N"]),
                        "limited_by": _limited_by(grid, b, roots, p_max)})
        else:
            per.append({"offset_mm": float(o), "pressure_bar": math.nan, "preload_N": math.nan,
                        "capacity_N": math.nan, "limited_by": "no stable grasp"})
    cand = pd.concat(grids, ignore_index=True)
    per_df = pd.DataFrame(per)
    ok = cand[cand["stable"] & (cand["capacity_N"] > 0)]
    if len(ok) == 0:
        finite = cand[np.isfinite(cand["utilisation"].to_numpy(dtype=float))]
        if len(finite) == 0:
            raise InputError(f"{src}: no grasp could be evaluated (no pressure inside the table's range)")
        if cand["stable"].any():
            raise InputError(f"{src}: no stable grasp with a pull capacity > 0: the only stable candidates "
                             "have zero preload")
        rel = finite["preload_N"] / finite["limit_N"]
        i = rel.idxmin()
        w = finite.loc[i]
        raise InputError(
            f"{src}: no stable grasp: at every offset and pressure the preload exceeds margin {_g(marg)} x k_t r "
            f"or rotation slips (closest: offset {_g(w['offset_mm'])} mm, {_g(w['pressure_bar'])} bar, "
            f"f_p = {_g(w['preload_N'])} N vs limit {_g(w['limit_N'])} N -- {w['reason']}); "
            "add lower pressures to the table, choose other offsets or a smaller radius"
        )
    best = _best(ok)
    row = per_df[np.isclose(per_df["offset_mm"], best["offset_mm"], rtol=0, atol=1e-9)].iloc[0]
    return Recommendation(
        offset_mm=float(best["offset_mm"]), pressure_bar=float(best["pressure_bar"]),
        preload_N=float(best["preload_N"]), k_n_N_per_mm=float(best["k_n_N_per_mm"]),
        k_t_N_per_mm=float(best["k_t_N_per_mm"]), capacity_N=float(best["capacity_N"]),
        limit_N=float(best["limit_N"]), limited_by=str(row["limited_by"]), margin=marg,
        mu=_mu_at(m, float(best["pressure_bar"])), radius_mm=r, axis=axis, source=src, candidates=cand,
        per_offset=per_df, table=df, mu_source=_mu_text(m), mu_spec=m,
    )


# --------------------------------------------------------------------------
# comparison with measured pull forces
# --------------------------------------------------------------------------


def _verdict(e: pd.Series) -> str:
    """What the model says at one evaluated grasp (:data:`VERDICTS`).

    ``"stable"``: within the margin.  ``"past margin"``: ``margin k_t r <
    f_p <= k_t r`` -- the model itself predicts no rotation, only the
    safety margin (default 0.8) refuses it.  Above ``k_t r``: ``"rotates"``
    (to a rest angle below the slip angle: held, turned), ``"slips"`` or
    ``"turns away"`` (no rest angle).
    """
    if bool(e["stable"]):
        return "stable"
    u = float(e["utilisation"])
    if not math.isfinite(u):
        return "not evaluated"
    if u <= 1.0 + 1e-9:
        return "past margin"
    th_r, th_f = float(e["rest_angle_deg"]), float(e["slip_angle_deg"])
    if math.isnan(th_r):
        return "turns away"
    return "slips" if math.isfinite(th_f) and th_r >= th_f else "rotates"


def compare_with_pull(rec: Recommendation, pull_df: pd.DataFrame, *, pressure_tol_bar: float = 0.05,
                      offset_tol_mm: float = 1e-6) -> pd.DataFrame:
    """The measured pull forces ranked, with the model's verdict and the recommended grasp marked.

    Parameters
    ----------
    rec : Recommendation
    pull_df : pandas.DataFrame
        Measured pull per grasp (:func:`calibration.pull.max_pull`,
        :func:`calibration.pull.read_pull_table`): ``offset_mm,
        pressure_bar, pull_N`` (+ ``n_runs, pull_min_N, pull_max_N``).
    pressure_tol_bar, offset_tol_mm : float
        A measured point *is* the recommended grasp when its offset is within
        ``offset_tol_mm`` and its pressure within ``pressure_tol_bar``.
        Otherwise its **counterpart** is the measured point at the same
        offset with the highest pressure below the recommended one (the
        nearest measured grasp the recommendation covers); none if there is
        no such point.

    Returns
    -------
    pandas.DataFrame
        One row per measured grasp, sorted by ``rank`` (1 = the largest
        pull; ties share the smaller rank): ``rank, offset_mm, pressure_bar,
        pull_N, pull_min_N, pull_max_N, n_runs, predicted_preload_N,
        predicted_capacity_N, predicted_stable, predicted_verdict
        (:data:`VERDICTS`: "past margin" is the margin's refusal where the
        model predicts no rotation), predicted_reason,
        recommended`` (True on the matched / counterpart row) and
        ``best_measured``.  ``attrs``: ``recommended`` (rec.as_dict()),
        ``match`` ("exact", "counterpart" or "none"), ``recommended_rank``,
        ``recommended_pull_N`` (None without a match), ``best_measured``
        (dict offset_mm, pressure_bar, pull_N), ``n_measured``.
    """
    if not isinstance(rec, Recommendation):
        raise InputError(f"rec: expected a Recommendation, got {type(rec).__name__}")
    if not isinstance(pull_df, pd.DataFrame):
        raise InputError(f"pull_df: expected a DataFrame of measured pull forces, got {type(pull_df).__name__}")
    src = str(pull_df.attrs.get("source", "pull table"))
    for c in ("offset_mm", "pressure_bar", "pull_N"):
        if c not in pull_df.columns:
            raise InputError(f"{src}: no column {c!r}; the columns are " + ", ".join(repr(str(x)) for x in pull_df.columns))
    if len(pull_df) == 0:
        raise InputError(f"{src}: no measured pull forces to compare with")
    d = pull_df.copy().reset_index(drop=True)
    for c in ("pull_min_N", "pull_max_N"):
        if c not in d.columns:
            d[c] = d["pull_N"]
    if "n_runs" not in d.columns:
        d["n_runs"] = 1
    # the model at each measured grasp (NaN where the table does not reach)
    pred = []
    for _, row in d.iterrows():
        try:
            curve = FingerCurve.from_table(rec.table, offset_mm=float(row["offset_mm"]), axis=rec.axis)
            e = evaluate_grasps(curve, [float(row["pressure_bar"])], radius_mm=rec.radius_mm,
                                mu=rec.mu if rec.mu_spec is None else rec.mu_spec, margin=rec.margin).iloc[0]
            pred.append((e["preload_N"], e["capacity_N"], bool(e["stable"]), e["reason"], _verdict(e)))
        except InputError as exc:
            pred.append((math.nan, math.nan, False, str(exc), "not evaluated"))
    d["predicted_preload_N"] = [p[0] for p in pred]
    d["predicted_capacity_N"] = [p[1] for p in pred]
    d["predicted_stable"] = [p[2] for p in pred]
    d["predicted_reason"] = [p[3] for p in pred]
    d["predicted_verdict"] = [p[4] for p in pred]
    d["rank"] = d["pull_N"].rank(ascending=False, method="min").astype(np.int64)
    same_off = np.abs(d["offset_mm"].to_numpy(float) - rec.offset_mm) <= offset_tol_mm
    dp = d["pressure_bar"].to_numpy(float) - rec.pressure_bar
    # a measured grasp within the tolerance but past the margin is beyond the recommendation, not it
    exact = same_off & (np.abs(dp) <= pressure_tol_bar) & ((dp <= 1e-12) | d["predicted_stable"].to_numpy(bool))
    match, idx = "none", None
    if exact.any():
        idx = int(np.argmin(np.where(exact, np.abs(dp), np.inf)))
        match = "exact"
    else:
        below = same_off & (dp < 0)
        if below.any():
            idx = int(np.argmax(np.where(below, dp, -np.inf)))
            match = "counterpart"
    d["recommended"] = False
    if idx is not None:
        d.loc[idx, "recommended"] = True
    top = int(d["pull_N"].to_numpy(float).argmax())
    d["best_measured"] = False
    d.loc[d["pull_N"] == d["pull_N"].iloc[top], "best_measured"] = True
    cols = ["rank", "offset_mm", "pressure_bar", "pull_N", "pull_min_N", "pull_max_N", "n_runs",
            "predicted_preload_N", "predicted_capacity_N", "predicted_stable", "predicted_verdict",
            "predicted_reason", "recommended", "best_measured"]
    out = d[cols].sort_values(["rank", "offset_mm", "pressure_bar"], kind="stable").reset_index(drop=True)
    out.attrs = {
        "source": src,
        "recommended": rec.as_dict(),
        "match": match,
        "recommended_rank": None if idx is None else int(d.loc[idx, "rank"]),
        "recommended_pull_N": None if idx is None else float(d.loc[idx, "pull_N"]),
        "recommended_measured_at": None if idx is None else
        {"offset_mm": float(d.loc[idx, "offset_mm"]), "pressure_bar": float(d.loc[idx, "pressure_bar"])},
        "best_measured": {"offset_mm": float(d["offset_mm"].iloc[top]),
                          "pressure_bar": float(d["pressure_bar"].iloc[top]),
                          "pull_N": float(d["pull_N"].iloc[top])},
        "n_measured": int(len(d)),
    }
    return out


# --------------------------------------------------------------------------
# text
# --------------------------------------------------------------------------


def format_recommendation(rec: Recommendation, comparison: pd.DataFrame | None = None) -> str:
    """The lines ``rotrack optimize`` prints (no trailing newline).

    Example (the test table of ``docs/optimize.md``)::

        grip optimisation: fingers.csv, rotation about x, r = 30 mm, mu = 0.5, margin 0.8
        recommended: offset 30 mm, pressure 1.2 bar
          preload f_p = 4.8 N per finger, k_n = 0.5 N/mm, k_t = 0.2 N/mm
          capacity 2 mu f_n = 4.8 N (two fingers, 2.4 N each)
          limited by: stability margin (f_p <= 0.8 x k_t r = 4.8 N; k_t r = 6 N)
        best per offset:
          offset 10 mm: 0.6 bar, capacity 2.4 N (stability margin)
          offset 30 mm: 1.2 bar, capacity 4.8 N (stability margin)
        candidates: 804 evaluated, 364 stable
    """
    fpi = rec.k_t_N_per_mm * rec.radius_mm
    mu_text = rec.mu_source if rec.mu_spec is not None and callable(rec.mu_spec) else f"mu = {_g(rec.mu)}"
    lines = [
        f"grip optimisation: {rec.source}, rotation about {rec.axis}, r = {_g(rec.radius_mm)} mm, "
        f"{mu_text}, margin {_g(rec.margin)}",
        f"recommended: offset {_g(rec.offset_mm)} mm, pressure {_g(rec.pressure_bar)} bar",
        f"  preload f_p = {_g(rec.preload_N)} N per finger, k_n = {_g(rec.k_n_N_per_mm)} N/mm, "
        f"k_t = {_g(rec.k_t_N_per_mm)} N/mm",
        f"  capacity {N_FINGERS} mu f_n = {_g(rec.capacity_N)} N (two fingers, "
        f"{_g(rec.capacity_N / N_FINGERS)} N each)" + ("" if not callable(rec.mu_spec) else
                                                     f", mu = {_g(rec.mu)} at {_g(rec.pressure_bar)} bar"),
        f"  limited by: {rec.limited_by} (f_p <= {_g(rec.margin)} x k_t r = {_g(rec.limit_N)} N; "
        f"k_t r = {_g(fpi)} N)",
        "best per offset:",
    ]
    for _, r in rec.per_offset.iterrows():
        if math.isnan(r["capacity_N"]):
            lines.append(f"  offset {_g(r['offset_mm'])} mm: no stable grasp")
        else:
            lines.append(f"  offset {_g(r['offset_mm'])} mm: {_g(r['pressure_bar'])} bar, capacity "
                         f"{_g(r['capacity_N'])} N ({r['limited_by']})")
    lines.append(f"candidates: {len(rec.candidates)} evaluated, {int(rec.candidates['stable'].sum())} stable")
    if comparison is not None:
        a = comparison.attrs
        b = a.get("best_measured", {})
        lines.append(f"measured pull ({a.get('source', 'pull table')}, {a.get('n_measured', len(comparison))} grasps):")
        if b:
            lines.append(f"  best measured: offset {_g(b['offset_mm'])} mm, {_g(b['pressure_bar'])} bar, "
                         f"pull {_g(b['pull_N'])} N")
        if a.get("match") == "none":
            lines.append("  recommended grasp: not measured (no measured point at that offset at or below "
                         "its pressure)")
        else:
            at = a["recommended_measured_at"]
            how = "measured" if a["match"] == "exact" else f"nearest measured below, {_g(at['pressure_bar'])} bar"
            lines.append(f"  recommended grasp ({how}): pull {_g(a['recommended_pull_N'])} N, rank "
                         f"{a['recommended_rank']} of {a['n_measured']}")
        lines.append("  rank  offset_mm  pressure_bar  pull_N  predicted_N  model")
        for _, r in comparison.iterrows():
            mark = " <- recommended" if r["recommended"] else ""
            verdict = r.get("predicted_verdict") or ("stable" if r["predicted_stable"] else "unstable")
            lines.append(f"  {int(r['rank']):4d}  {r['offset_mm']:9.4g}  {r['pressure_bar']:12.4g}  "
                         f"{r['pull_N']:6.3g}  {r['predicted_capacity_N']:11.3g}  {verdict}{mark}")
        lines.append(f"  model: stable = f_p <= {_g(rec.margin)} k_t r; past margin = f_p up to k_t r (the model "
                     "predicts no rotation, the margin refuses it); rotates / slips / turns away = above k_t r")
    return "\n".join(lines)
