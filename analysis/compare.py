"""The stability model beside the measured events: preloads at θ = 0, predictions, comparisons.

The events (:mod:`analysis.events`) carry what was measured on their frames:
θ, the pressure and the normal force ``normal_N`` the F/T sensor read.  The
model (:mod:`rotrack.model`) predicts from the **preload** ``f_p`` -- the
normal force at θ = 0.  This module gives every event its preload, says
where that preload came from, and puts the model's predictions beside the
measurements (the paper's Fig. "instabil_comparison" a–c for one
experiment).  All physics is :mod:`rotrack.model`'s.

Preload sources (``preload_source``; what each can prove: ``docs/model.md``):

``"finger_table"``
    ``[model] finger_table``: f_p, k_n and k_t are the table's values at the
    event's pressure -- independent of the video and of the F/T sensor:
    the paper's validation route.
``"ft_log+model_kn"``
    ``[model] k_n, k_t`` with an F/T log: the sensor's ``normal_N`` taken
    back to θ = 0 with the model's own k_n (:func:`rotrack.model.preload_from_normal_N`).
    For rest angles this is a force-balance check (it tests k_t r against
    f_n / cos θ), not an independent validation.

Friction: μ is ``[model] mu``, or from ``[model] friction_table`` at the
event's pressure for the ``[conditions]`` surface (and contact area /
offset when given there), via :func:`rotrack.calibration.frictiontable.friction_for`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rotrack import model as mdl
from rotrack.analysis.events import Flipout, Onset, RestAngle, with_preload
from rotrack.analysis.manifest import Experiment
from rotrack.analysis.signals import finite_or_none
from rotrack.calibration.fingers import FingerCurve, finger_params_at, predicted_onset_pressure, read_finger_table
from rotrack.errors import InputError

__all__ = [
    "PRELOAD_SOURCES",
    "Comparison",
    "RestComparison",
    "ModelComparison",
    "GripModel",
    "FRICTION_CONDITION_KEYS",
    "compare_with_model",
]

#: ``preload_source`` values (docs/model.md, "What each comparison can prove").
PRELOAD_SOURCES = ("finger_table", "ft_log+model_kn")


@dataclass(frozen=True)
class Comparison:
    """One predicted-vs-measured pair.

    Attributes
    ----------
    unit : str
    predicted, measured : float or None
    preload_source : str or None
        Where the preload behind the pair came from (:data:`PRELOAD_SOURCES`).
    what : str
        One line: what is compared with what.
    """

    unit: str
    predicted: float | None
    measured: float | None
    preload_source: str | None
    what: str


@dataclass(frozen=True)
class RestComparison:
    """The model's rest angle θ_r(f_p) against the measured |θ| on one plateau (degrees)."""

    plateau: int
    pressure_bar: float | None
    preload_N: float | None
    preload_source: str | None
    predicted_deg: float | None
    measured_deg: float
    error_deg: float | None


@dataclass(frozen=True)
class ModelComparison:
    """All comparisons of one experiment (events.json ``comparison``).

    Attributes
    ----------
    preload_source : str
        The experiment's preload source.
    onset_preload : Comparison
        (a) f_p^i = k_t r against the preload on the onset frame, N.
    onset_pressure : Comparison or None
        With a finger table: the pressure where f_p(P) first reaches
        k_t(P) r against the pressure on the onset frame, bar.
    flipout_angle : Comparison
        (b) θ_f at the flip-out preload against |θ| at the slip, deg.
    flipout_preload : Comparison
        f_p^s (the quasi-static slip preload) against the preload at the
        flip-out, N.
    rest_angles : tuple of RestComparison
        (c) per plateau.
    """

    preload_source: str
    onset_preload: Comparison
    onset_pressure: Comparison | None
    flipout_angle: Comparison
    flipout_preload: Comparison
    rest_angles: tuple[RestComparison, ...]


class GripModel:
    """The fingers and friction of one experiment, evaluated at an event.

    ``params(pressure_bar)`` gives the :class:`rotrack.model.FingerParams`
    there (constants, or the finger table's k_n, k_t at the pressure; μ from
    ``[model] mu`` or the friction table), ``preload(event)`` the event's
    f_p at θ = 0 and its source.  State: the finger curve and the friction
    table read once.
    """

    def __init__(self, exp: Experiment) -> None:
        cfg = exp.model
        if cfg is None:
            raise InputError(f"{exp.manifest_path}: no [model] table: nothing to compare with")
        self.exp = exp
        self.r = float(exp.object.radius_mm)
        self.curve: FingerCurve | None = None
        if cfg.finger_table is not None:
            self.curve = FingerCurve.from_table(read_finger_table(cfg.finger_table), offset_mm=cfg.offset_mm,
                                                axis=cfg.axis)
        self.friction = None
        self._mu_cache: dict[float, float | None] = {}
        self._fkeys: dict = {}
        if cfg.friction_table is not None:
            self.friction, self._fkeys = _friction_table(cfg.friction_table, dict(exp.conditions))
        self.has_ft = exp.force is not None
        self.source = "finger_table" if self.curve is not None else ("ft_log+model_kn" if self.has_ft else None)

    # -- friction -----------------------------------------------------------

    def mu(self, pressure_bar: float | None) -> float | None:
        """μ at a pressure: ``[model] mu``, or the friction table's row for the ``[conditions]``."""
        if self.friction is None:
            return float(self.exp.model.mu)
        if finite_or_none(pressure_bar) is None:
            return None
        key = round(float(pressure_bar), 9)
        if key not in self._mu_cache:
            from rotrack.calibration.frictiontable import friction_for

            try:
                self._mu_cache[key] = float(friction_for(self.friction, pressure_bar=key, interpolate=True,
                                                         **self._fkeys).mu)
            except InputError:
                self._mu_cache[key] = None  # outside the table's pressures: no μ there
        return self._mu_cache[key]

    # -- fingers ------------------------------------------------------------

    def params(self, pressure_bar: float | None, *, need_mu: bool = True) -> mdl.FingerParams | None:
        """The model's parameters at a pressure, or None where they are not known.

        ``need_mu=False``: μ may be unknown there (0 is put in; for the rest
        angle and the instability preload, which do not depend on it).
        """
        mu = self.mu(pressure_bar)
        if mu is None:
            if need_mu:
                return None
            mu = 0.0
        cfg = self.exp.model
        if self.curve is None:
            return mdl.FingerParams(cfg.k_n, cfg.k_t, mu, self.r)
        P = finite_or_none(pressure_bar)
        if P is None or not self.curve.pressure_min_bar <= P <= self.curve.pressure_max_bar:
            return None
        return mdl.FingerParams(**finger_params_at(self.curve, P, mu=mu, radius_mm=self.r).params_kwargs())

    def preload(self, pressure_bar, normal_N, theta_deg, *, need_mu: bool = True) -> tuple[mdl.FingerParams, float] | None:
        """``(FingerParams, f_p)`` for a frame's pressure, measured normal force and θ, or None."""
        p = self.params(pressure_bar, need_mu=need_mu)
        if p is None:
            return None
        if self.curve is not None:
            f = finite_or_none(self.curve.preload_N(float(pressure_bar)))
        elif finite_or_none(normal_N) is None or finite_or_none(theta_deg) is None:
            f = None
        else:
            f = float(mdl.preload_from_normal_N(p, normal_N, theta_deg))
        return None if f is None else (p, f)

    def table_preload(self, pressure_bar: np.ndarray) -> np.ndarray:
        """The finger table's f_p over an array of pressures (NaN outside), N."""
        return np.asarray(self.curve.preload_N(np.asarray(pressure_bar, float)), float)


#: The ``[conditions]`` keys that select the friction table's rows (with the event's pressure).
FRICTION_CONDITION_KEYS = ("surface", "contact_area_cm2", "offset_axis", "offset_mm")


def _friction_table(path, conditions: dict) -> tuple[pd.DataFrame, dict]:
    """Read the friction summary; the ``[conditions]`` that select its rows, checked to pick one parameter set.

    A condition the table has no values for (its column empty in every row,
    e.g. no offsets were noted for the slides) does not select: the table
    does not tell those conditions apart.
    """
    from rotrack.calibration.frictiontable import friction_for, read_friction_table

    table = read_friction_table(path)
    keys = {}
    for k in FRICTION_CONDITION_KEYS:
        if k in conditions:
            col = table[k]
            text = k in ("surface", "offset_axis")
            known = (col.astype(str).str.strip() != "") if text else np.isfinite(pd.to_numeric(col, errors="coerce"))
            if np.asarray(known).any():
                keys[k] = conditions[k]
    first: InputError | None = None
    for p in sorted(set(float(x) for x in table["pressure_bar"] if math.isfinite(float(x)))) or [None]:
        try:
            friction_for(table, pressure_bar=p, interpolate=p is not None, **keys)
            return table, keys
        except InputError as exc:
            first = first or exc
    raise InputError(f"[model] friction_table: {first}")


def _with(event, grip: GripModel, theta_deg=None):
    """The event with its preload and source, and ``(params, f_p)`` behind it (params None where μ is unknown)."""
    if event is None:
        return None, None
    th = event.theta_deg if theta_deg is None else theta_deg
    pf = grip.preload(event.pressure_bar, event.normal_N, th, need_mu=False)
    if pf is None:
        return with_preload(event, None, None), None
    return with_preload(event, pf[1], grip.source), (grip.params(event.pressure_bar), pf[1], pf[0])


def compare_with_model(
    exp: Experiment,
    synced: pd.DataFrame,
    onset: Onset | None,
    flipout: Flipout | None,
    rest: list[RestAngle],
) -> tuple[Onset | None, Flipout | None, list[RestAngle], dict | None, ModelComparison | None, pd.DataFrame | None]:
    """The events with their preloads, the model's predictions and the comparisons.

    Measured angles are compared by magnitude (the model predicts |θ|; the
    object may turn either way).  The flip-out angle is |θ| at the slip
    (``Flipout.angle_deg``).

    Returns
    -------
    (onset, flipout, rest, model, comparison, theta_r)
        The events with ``preload_N``/``preload_source`` filled; ``model``:
        :func:`rotrack.model.predictions` (constants) or the finger table's
        summary, with ``plateaus`` (predictions per rest angle) and
        ``preload_source``; ``comparison``: :class:`ModelComparison`;
        ``theta_r``: the model's rest angle per frame (``time_s,
        theta_r_deg``) or None.  ``(events..., None, None, None)`` without
        ``[model]``.
    """
    if exp.model is None:
        return onset, flipout, rest, None, None, None
    grip = GripModel(exp)
    r = grip.r
    cfg = exp.model
    if grip.curve is None:
        model = mdl.predictions(grip.params(None, need_mu=False))
        model["source"] = "constants"
    else:
        c = grip.curve
        model = {"source": "finger_table", "finger_table": str(cfg.finger_table), "offset_mm": cfg.offset_mm,
                 "axis": cfg.axis, "mu": cfg.mu, "radius_mm": r,
                 "pressure_range_bar": [c.pressure_min_bar, c.pressure_max_bar],
                 "predicted_onset_pressure_bar": predicted_onset_pressure(c, radius_mm=r)}
    if grip.friction is not None:  # μ per pressure (see plateaus): nothing μ-dependent at the top level
        model["friction_table"] = str(cfg.friction_table)
        model["mu"] = None
        if "slip_preload_N" in model:
            model["slip_preload_N"] = None
    model["preload_source"] = grip.source

    onset, pf_on = _with(onset, grip)
    flipout, pf_fo = _with(flipout, grip)  # normal_N and θ of the same (last held) frame
    rest_out, plateaus, rows = [], [], []
    for ra in rest:
        ra2, pf = _with(ra, grip)
        rest_out.append(ra2)
        pred_d = {} if pf is None else (mdl.predictions(pf[0], pf[1]) if pf[0] is not None else
                                        {"preload_N": pf[1], "rest_angle_deg": finite_or_none(mdl.rest_angle_deg(pf[2], pf[1]))})
        plateaus.append({"pressure_bar": ra.pressure_bar, **pred_d})
        pred = None if pf is None else finite_or_none(mdl.rest_angle_deg(pf[2], pf[1]))
        meas = abs(ra.theta_deg)
        rows.append(RestComparison(ra.plateau, ra.pressure_bar, ra2.preload_N, ra2.preload_source, pred, meas,
                                   None if pred is None else meas - pred))
    model["plateaus"] = plateaus

    src = grip.source
    onset_pressure = None
    if grip.curve is None:
        pred_on = mdl.instability_preload(grip.params(None, need_mu=False))
    else:
        p_on = model["predicted_onset_pressure_bar"]
        p_at = None if p_on is None else grip.params(p_on, need_mu=False)
        pred_on = None if p_at is None else mdl.instability_preload(p_at)
        onset_pressure = Comparison(
            "bar", p_on, None if onset is None else onset.pressure_bar, src,
            "pressure where the table's preload f_p(P) first reaches k_t(P) r vs the pressure on the onset frame",
        )
    comparison = ModelComparison(
        preload_source=src,
        onset_preload=Comparison(
            "N", finite_or_none(pred_on), None if pf_on is None else pf_on[1], src,
            "instability preload f_p^i = k_t r vs the preload (at theta = 0) on the onset frame",
        ),
        onset_pressure=onset_pressure,
        flipout_angle=Comparison(
            "deg", None if pf_fo is None or pf_fo[0] is None else finite_or_none(mdl.slip_angle_deg(pf_fo[0], pf_fo[1])),
            None if flipout is None or flipout.angle_deg is None else abs(flipout.angle_deg), src,
            "slip angle theta_f at the flip-out preload vs |theta| at the slip",
        ),
        flipout_preload=Comparison(
            "N", None if pf_fo is None or pf_fo[0] is None else finite_or_none(mdl.slip_preload(pf_fo[0])),
            None if pf_fo is None else pf_fo[1], src,
            "quasi-static slip preload f_p^s vs the preload (at theta = 0) at the flip-out",
        ),
        rest_angles=tuple(rows),
    )

    # the model's rest angle over the video, frame by frame
    tr = np.full(len(synced), np.nan)
    cols = [c if c in synced.columns else None for c in ("pressure_bar", "normal_N", "theta_deg")]
    P = synced[cols[0]].to_numpy(float) if cols[0] else np.full(len(synced), np.nan)
    F = synced[cols[1]].to_numpy(float) if cols[1] else np.full(len(synced), np.nan)
    TH = synced[cols[2]].to_numpy(float) if cols[2] else np.full(len(synced), np.nan)
    for k in range(len(synced)):
        pf = grip.preload(P[k], F[k], TH[k], need_mu=False)
        if pf is not None:
            tr[k] = mdl.rest_angle_deg(*pf)
    theta_r = None
    if np.isfinite(tr).any():
        theta_r = pd.DataFrame({"time_s": synced["time_s"].to_numpy(float), "theta_r_deg": tr})
    return onset, flipout, rest_out, model, comparison, theta_r
