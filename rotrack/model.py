"""Rotational stability and slip of an object held by two soft fingers.

The model of the paper's section "Dynamic grip stability" (see
``docs/model.md`` for the equations, their derivation and a worked example).
Each finger is a pair of linear springs -- normal stiffness ``k_n`` and
transverse stiffness ``k_t`` -- touching the object at radius ``r`` from its
centre.  The grip squeezes the normal springs by ``delta_n``, so the preload
force is ``f_p = k_n * delta_n``.  When the object turns by ``theta``::

    f_n(theta) = f_p - k_n r (1 - cos theta)      normal force per finger
    f_t(theta) = k_t r sin theta                  transverse force per finger
    I theta'' = 2 r (f_n sin theta - f_t cos theta)

which is the paper's equation of motion, written with the forces.

Units (``docs/conventions.md``): forces in N, lengths in mm, stiffness in
N/mm (so ``k * r`` is in N), inertia in kg·mm², time in s, angles in degrees
at the interface (``_deg``) and radians only inside computations or in
``_rad`` names.  :func:`simulate` converts to SI (N/m, m, kg·m², N·m)
internally.

The functions that take a preload are vectorised over it (and over the angle
where they take one): a scalar in gives a ``float`` out, an array in gives an
array out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_g

__all__ = [
    "FingerParams",
    "Dynamics",
    "instability_preload",
    "instability_preload_N",
    "slip_preload",
    "rest_angle_deg",
    "normal_force_N",
    "preload_from_normal_N",
    "transverse_force_N",
    "slip_angle_deg",
    "slip_angle_roots_rad",
    "simulate",
    "predictions",
    "format_report",
]

ArrayLike = Any  # float | sequence | np.ndarray


# --------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------


def _check_number(name: str, value: Any, *, allow_zero: bool) -> None:
    """:func:`rotrack.validate.check_number` with the model's ``> 0`` / ``>= 0`` rule."""
    if allow_zero:
        check_number(name, value, ge=0)
    else:
        check_number(name, value, gt=0)


@dataclass(frozen=True)
class FingerParams:
    """Stiffness, friction and geometry of the two (identical) soft fingers.

    Parameters
    ----------
    k_n_N_per_mm : float
        Normal stiffness of one finger, N/mm, > 0.
    k_t_N_per_mm : float
        Transverse stiffness of one finger, N/mm, > 0.
    mu : float
        Coulomb friction coefficient between finger and object, >= 0.
    radius_mm : float
        Distance from the object's centre to each contact, mm, > 0.

    Raises
    ------
    InputError
        (a :class:`ValueError`) naming the field, its value and what was
        expected, e.g. ``"k_t_N_per_mm = -1 is invalid: expected a finite
        number > 0"``.
    """

    k_n_N_per_mm: float
    k_t_N_per_mm: float
    mu: float
    radius_mm: float

    def __post_init__(self) -> None:
        _check_number("k_n_N_per_mm", self.k_n_N_per_mm, allow_zero=False)
        _check_number("k_t_N_per_mm", self.k_t_N_per_mm, allow_zero=False)
        _check_number("mu", self.mu, allow_zero=True)
        _check_number("radius_mm", self.radius_mm, allow_zero=False)


@dataclass(frozen=True)
class Dynamics:
    """Inertia and damping of the rotating object, for :func:`simulate`.

    Parameters
    ----------
    inertia_kg_mm2 : float
        Rotational inertia ``I`` of the object about its centre, kg·mm², > 0.
        The default, 18 kg·mm², is a 50 g solid sphere of radius 30 mm
        (``0.4 * 0.05 kg * (30 mm)**2``).
    damping_ratio : float
        Viscous damping torque ``-c * omega`` expressed as a damping ratio
        ``zeta >= 0`` relative to the zero-preload torsional stiffness of the
        grip, ``K_0 = 2 k_t r**2``: ``c = 2 zeta sqrt(I K_0)``
        (see :meth:`damping_N_mm_s_per_rad`).  The default 1.0 is critical
        damping at zero preload, which keeps the response close to
        quasi-static (little overshoot past the rest angle).
    """

    inertia_kg_mm2: float = 18.0
    damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        _check_number("inertia_kg_mm2", self.inertia_kg_mm2, allow_zero=False)
        _check_number("damping_ratio", self.damping_ratio, allow_zero=True)

    def damping_N_mm_s_per_rad(self, p: FingerParams) -> float:
        """Viscous coefficient ``c = 2 zeta sqrt(I * 2 k_t r**2)``, N·mm·s/rad."""
        return 1e3 * self._damping_SI(p)

    def _damping_SI(self, p: FingerParams) -> float:
        """``c`` in N·m·s/rad."""
        i_si = self.inertia_kg_mm2 * 1e-6  # kg·m²
        k0_si = 2.0 * (p.k_t_N_per_mm * 1e3) * (p.radius_mm * 1e-3) ** 2  # N·m/rad
        return 2.0 * self.damping_ratio * math.sqrt(i_si * k0_si)


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------


def _as_preload(preload_N: ArrayLike) -> tuple[np.ndarray, bool]:
    """Preload as a float array plus whether the input was a scalar; rejects < 0 / non-finite."""
    f = np.asarray(preload_N, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        bad = f[~np.isfinite(f) | (f < 0)].ravel()[0]
        raise InputError(f"preload_N = {bad!r} is invalid: expected a finite number >= 0 (N)")
    return f, f.ndim == 0


def _out(x: np.ndarray, scalar: bool) -> float | np.ndarray:
    return float(x) if scalar else x


# --------------------------------------------------------------------------
# closed forms
# --------------------------------------------------------------------------


def instability_preload(p: FingerParams) -> float:
    """Preload above which ``theta = 0`` is unstable, ``f_p^i = k_t r``, N.

    From the linearised equation of motion
    ``I theta'' = 2 r (f_p - k_t r) theta``: for ``f_p < k_t r`` the
    eigenvalues are imaginary (oscillation about 0, decaying with damping),
    for ``f_p > k_t r`` one is real and positive.
    """
    return instability_preload_N(p.k_t_N_per_mm, p.radius_mm)


def instability_preload_N(k_t_N_per_mm: ArrayLike, radius_mm: ArrayLike) -> float | np.ndarray:
    """``f_p^i = k_t r`` for transverse stiffnesses that vary, e.g. with pressure along a finger table, N.

    Vectorised over ``k_t_N_per_mm`` and ``radius_mm`` (broadcast; NaN passes
    through as NaN); :func:`instability_preload` is the same for one
    :class:`FingerParams`.

    >>> instability_preload_N([0.2, 0.3], 20.0)
    array([4., 6.])
    """
    kt = np.asarray(k_t_N_per_mm, dtype=float)
    out = kt * np.asarray(radius_mm, dtype=float)
    return float(out) if out.ndim == 0 else out


def rest_angle_deg(p: FingerParams, preload_N: ArrayLike) -> float | np.ndarray:
    """Rest angle ``theta_r`` the object settles at for a given preload, degrees.

    Setting ``theta'' = 0`` with ``sin theta != 0`` gives (``docs/model.md``)::

        cos theta_r = (k_n r - f_p) / (k_n r - k_t r)

    Parameters
    ----------
    p : FingerParams
    preload_N : float or array_like
        Preload force ``f_p`` per finger, N, >= 0.

    Returns
    -------
    float or ndarray
        ``theta_r >= 0`` (``-theta_r`` is the mirror-image rest):

        - ``0`` for ``f_p <= f_p^i``: ``theta = 0`` is stable;
        - ``arccos(...)`` for ``f_p > f_p^i`` where ``|cos theta_r| <= 1``
          (only when ``k_n > k_t``; it goes continuously from 0 at ``f_p^i``
          to 180° at ``f_p = 2 k_n r - k_t r``, and is a stable equilibrium);
        - ``NaN`` for ``f_p > f_p^i`` without a solution (``k_n <= k_t``, or
          ``f_p > 2 k_n r - k_t r``): no bounded rest angle, the object keeps
          turning (in the model, to ``theta = 180°``).
    """
    f, scalar = _as_preload(preload_N)
    kn_r = p.k_n_N_per_mm * p.radius_mm
    kt_r = p.k_t_N_per_mm * p.radius_mm
    out = np.zeros_like(f)
    above = f > kt_r
    den = kn_r - kt_r
    if den != 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_r = (kn_r - f) / den
        ok = above & (np.abs(cos_r) <= 1.0)
        out = np.where(ok, np.degrees(np.arccos(np.clip(cos_r, -1.0, 1.0))), out)
        out = np.where(above & ~ok, np.nan, out)
    else:
        out = np.where(above, np.nan, out)
    return _out(out, scalar)


def normal_force_N(p: FingerParams, preload_N: ArrayLike, theta_deg: ArrayLike) -> float | np.ndarray:
    """Normal force per finger, ``f_n = f_p - k_n r (1 - cos theta)``, N.

    Broadcasts ``preload_N`` (N, >= 0) against ``theta_deg`` (degrees).
    Negative values mean the model has lost contact.
    """
    f, scalar_f = _as_preload(preload_N)
    th = np.radians(np.asarray(theta_deg, dtype=float))
    out = f - p.k_n_N_per_mm * p.radius_mm * (1.0 - np.cos(th))
    return _out(out, scalar_f and th.ndim == 0)


def preload_from_normal_N(p: FingerParams, normal_N: ArrayLike, theta_deg: ArrayLike) -> float | np.ndarray:
    """The preload ``f_p`` (normal force at θ = 0) from a normal force read at θ, N.

    The inverse of :func:`normal_force_N`: ``f_p = |f_n| + k_n r (1 − cos θ)``.
    A force/torque sensor reads ``f_n(θ)``; while the object is turned the grip
    is partly relaxed, so the reading is below the preload that the model's
    predictions take.  The sign of ``normal_N`` is ignored (sensor axes point
    either way); NaN in gives NaN out.  Broadcasts like :func:`normal_force_N`.
    """
    f = np.abs(np.asarray(normal_N, dtype=float))
    th = np.radians(np.asarray(theta_deg, dtype=float))
    out = f + p.k_n_N_per_mm * p.radius_mm * (1.0 - np.cos(th))
    return _out(out, f.ndim == 0 and th.ndim == 0)


def transverse_force_N(p: FingerParams, theta_deg: ArrayLike) -> float | np.ndarray:
    """Transverse (friction) force per finger, ``f_t = k_t r sin theta``, N."""
    th = np.radians(np.asarray(theta_deg, dtype=float))
    out = p.k_t_N_per_mm * p.radius_mm * np.sin(th)
    return _out(out, th.ndim == 0)


def _slip_abc(p: FingerParams, f: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The paper's ``a, b, c`` of ``a sin theta + b cos theta = c`` (all in N)."""
    a = p.k_t_N_per_mm * p.radius_mm
    b = -p.mu * p.k_n_N_per_mm * p.radius_mm
    c = p.mu * f - p.mu * p.k_n_N_per_mm * p.radius_mm
    return a, b, c


def slip_angle_roots_rad(p: FingerParams, preload_N: float) -> tuple[float, float]:
    """Both roots of the paper's closed form for ``f_t = mu f_n`` (n = 0), radians.

    ``theta_f = 2 arctan((a -/+ sqrt(a**2 + b**2 - c**2)) / (b + c))`` with
    ``a = k_t r``, ``b = -mu k_n r``, ``c = mu f_p - mu k_n r``.  Returned as
    ``(minus_root, plus_root)``, each in ``(-pi, pi]``; ``(nan, nan)`` when
    ``a**2 + b**2 < c**2`` or ``b + c = 0`` (the equation is then linear in
    ``tan(theta/2)``; see :func:`slip_angle_deg`).  For documentation and
    tests: :func:`slip_angle_deg` gives the physical root.
    """
    f, _ = _as_preload(preload_N)
    a, b, c = _slip_abc(p, f)
    disc = a * a + b * b - c * c
    if disc < 0 or b + c == 0:
        return math.nan, math.nan
    s = math.sqrt(disc)
    return 2.0 * math.atan((a - s) / (b + c)), 2.0 * math.atan((a + s) / (b + c))


def slip_angle_deg(p: FingerParams, preload_N: ArrayLike) -> float | np.ndarray:
    """Slip angle ``theta_f``: the rotation at which ``|f_t|`` first reaches ``mu f_n``, degrees.

    ``f_t = mu f_n`` is ``a sin theta + b cos theta = c`` with ``a = k_t r``,
    ``b = -mu k_n r``, ``c = mu f_p - mu k_n r``.  With ``t = tan(theta/2)``
    it becomes ``(b + c) t**2 - 2 a t + (c - b) = 0``, whose roots are the
    paper's ``(a +/- sqrt(a**2 + b**2 - c**2)) / (b + c)``.  The physical root
    -- the smallest ``theta`` in ``(0°, 180°)``, where the rotation starting
    from 0 first violates Coulomb friction -- is always the ``-`` root,
    evaluated here in the cancellation-free form ::

        t_f = (c - b) / (a + sqrt(a**2 + b**2 - c**2)) = mu f_p / (k_t r + sqrt(...))
        theta_f = 2 arctan(t_f)

    which also covers ``b + c = 0`` (``f_p = 2 k_n r``).  See
    ``docs/model.md`` for why.  By symmetry slip happens at ``-theta_f`` when
    turning the other way.

    Parameters
    ----------
    p : FingerParams
    preload_N : float or array_like
        Preload ``f_p`` per finger, N, >= 0.

    Returns
    -------
    float or ndarray
        ``theta_f`` in ``[0°, 180°)``; ``0`` if ``mu = 0`` or ``f_p = 0``
        (any rotation slips); ``NaN`` if the fingers never slip for
        ``theta`` in ``(0°, 180°)`` (``a**2 + b**2 < c**2``, only possible for
        ``f_p > 2 k_n r``).
    """
    f, scalar = _as_preload(preload_N)
    a, b, c = _slip_abc(p, f)
    disc = a * a + b * b - c * c
    with np.errstate(invalid="ignore"):
        t_f = (c - b) / (a + np.sqrt(np.where(disc >= 0, disc, np.nan)))
    out = np.degrees(2.0 * np.arctan(t_f))
    return _out(out, scalar)


def slip_preload(p: FingerParams) -> float:
    """Preload at which the quasi-static rest angle reaches the slip angle, N.

    At the rest angle the forces are ``f_n = k_t r cos theta_r`` and
    ``f_t = k_t r sin theta_r`` (``docs/model.md``), so the grip slips once
    ``tan theta_r >= mu``.  For ``k_n > k_t`` that is at ::

        f_p^s = k_n r - (k_n r - k_t r) / sqrt(1 + mu**2)   (>= f_p^i)

    For ``k_n <= k_t`` there is no rest angle above ``f_p^i``, the object
    turns away and slips: ``f_p^s = f_p^i``.
    """
    kn_r = p.k_n_N_per_mm * p.radius_mm
    kt_r = p.k_t_N_per_mm * p.radius_mm
    if kn_r <= kt_r:
        return kt_r
    return kn_r - (kn_r - kt_r) / math.sqrt(1.0 + p.mu**2)


# --------------------------------------------------------------------------
# dynamics
# --------------------------------------------------------------------------


def _preload_function(preload_N: Any) -> Callable[[float], float]:
    """A callable ``f_p(t_s)`` from a callable, a ``(t_s, preload_N)`` pair or a constant."""
    if callable(preload_N):
        return lambda t: float(preload_N(t))
    if isinstance(preload_N, tuple) and len(preload_N) == 2:
        t_arr = np.asarray(preload_N[0], dtype=float)
        f_arr = np.asarray(preload_N[1], dtype=float)
        if t_arr.ndim != 1 or t_arr.shape != f_arr.shape or t_arr.size < 1:
            raise InputError(
                "preload_N: expected (t_s, preload_N) as two 1-D arrays of equal length, got shapes "
                f"{t_arr.shape} and {f_arr.shape}"
            )
        if np.any(np.diff(t_arr) <= 0):
            raise InputError("preload_N: t_s must be strictly increasing")
        _as_preload(f_arr)
        return lambda t: float(np.interp(t, t_arr, f_arr))
    f, scalar = _as_preload(preload_N)
    if not scalar:
        raise InputError(
            "preload_N: expected a callable f(t_s) -> N, a (t_s, preload_N) pair of arrays or a constant"
        )
    value = float(f)
    return lambda t: value


def simulate(
    p: FingerParams,
    preload_N: Callable[[float], float] | tuple[ArrayLike, ArrayLike] | float,
    *,
    t_end_s: float,
    theta0_deg: float = 0.1,
    omega0_deg_per_s: float = 0.0,
    dyn: Dynamics = Dynamics(),
    max_step_s: float | None = None,
    sample_step_s: float | None = None,
    stop_at_slip: bool = True,
    bias_torque_N_mm: float = 0.0,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> pd.DataFrame:
    """Integrate the damped equation of motion under a (time-varying) preload.

    ``I theta'' = 2 r (f_n sin theta - f_t cos theta) - c theta'`` (the
    paper's equation of motion plus viscous damping, :class:`Dynamics`),
    solved in SI units with :func:`scipy.integrate.solve_ivp` (RK45).  A
    terminal event stops the run at the first Coulomb violation
    ``|f_t| = mu f_n`` (slip onset); after slip the model no longer holds.

    ``theta = 0`` is an equilibrium for every preload, so an exact 0 start
    never leaves it even when unstable: ``theta0_deg`` (default 0.1°) is the
    small perturbation that lets the instability show.

    Parameters
    ----------
    p : FingerParams
    preload_N : callable, (t_s, preload_N) pair of arrays, or float
        Preload per finger in N as a function of time in s: a callable
        ``f(t_s) -> N``, two equal-length 1-D arrays (linearly interpolated,
        held constant outside their time range), or a constant.
    t_end_s : float
        End time, s (the run starts at 0).
    theta0_deg, omega0_deg_per_s : float
        Initial angle (degrees) and angular velocity (degrees/s).
    dyn : Dynamics
        Inertia and damping.
    max_step_s : float, optional
        Largest solver step, s; default ``t_end_s / 1000`` so that features of
        the preload are not stepped over.
    sample_step_s : float, optional
        If given, report on a uniform grid ``0, dt, 2dt, ...`` (plus the slip
        time) from the dense solution; by default the solver's own steps.
    stop_at_slip : bool
        Stop at slip onset (default).  If False the run continues to
        ``t_end_s`` and only the first onset is reported.
    bias_torque_N_mm : float
        A constant torque on the object, N·mm (positive = towards positive
        θ): an asymmetric grip (fingers slightly offset or unequal), which
        the paper names as the reason real objects turn earlier and more
        gently than the symmetric model.  Default 0: the paper's model.
    rtol, atol : float
        Solver tolerances (``atol`` in rad and rad/s).

    Returns
    -------
    pandas.DataFrame
        Columns ``time_s``, ``theta_deg``, ``omega_deg_per_s``, ``preload_N``,
        ``f_n_N``, ``f_t_N`` (per finger) and ``slipping``
        (``|f_t| > mu f_n``; the slip-onset row, where ``|f_t| = mu f_n`` to
        solver tolerance, is marked True).  ``df.attrs``: ``slip_time_s``,
        ``slip_theta_deg``, ``slip_preload_N`` (NaN if no slip before
        ``t_end_s``), ``damping_N_mm_s_per_rad``, ``inertia_kg_mm2``.
    """
    _check_number("t_end_s", t_end_s, allow_zero=False)
    if max_step_s is None:
        max_step_s = t_end_s / 1000.0
    _check_number("max_step_s", max_step_s, allow_zero=False)
    if sample_step_s is not None:
        _check_number("sample_step_s", sample_step_s, allow_zero=False)
    fp = _preload_function(preload_N)

    # SI: N/m, m, kg·m², N·m·s/rad
    kn = p.k_n_N_per_mm * 1e3
    kt = p.k_t_N_per_mm * 1e3
    r = p.radius_mm * 1e-3
    mu = float(p.mu)
    inertia = dyn.inertia_kg_mm2 * 1e-6
    c_damp = dyn._damping_SI(p)
    bias = float(bias_torque_N_mm) * 1e-3  # N·m
    if not math.isfinite(bias):
        raise InputError(f"bias_torque_N_mm = {bias_torque_N_mm!r} is invalid: expected a finite number (N·mm)")

    def forces(t: float, th: float) -> tuple[float, float]:
        f_n = fp(t) - kn * r * (1.0 - math.cos(th))
        f_t = kt * r * math.sin(th)
        return f_n, f_t

    def rhs(t: float, y: np.ndarray) -> list[float]:
        th, om = y
        f_n, f_t = forces(t, th)
        torque = 2.0 * r * (f_n * math.sin(th) - f_t * math.cos(th)) + bias  # N·m
        return [om, (torque - c_damp * om) / inertia]

    def slip_event(t: float, y: np.ndarray) -> float:
        f_n, f_t = forces(t, y[0])
        return abs(f_t) - mu * f_n  # N; crosses 0 upwards at slip onset

    slip_event.terminal = bool(stop_at_slip)
    slip_event.direction = 1.0

    y0 = [math.radians(theta0_deg), math.radians(omega0_deg_per_s)]
    attrs = {
        "slip_time_s": math.nan,
        "slip_theta_deg": math.nan,
        "slip_preload_N": math.nan,
        "damping_N_mm_s_per_rad": dyn.damping_N_mm_s_per_rad(p),
        "inertia_kg_mm2": float(dyn.inertia_kg_mm2),
    }

    if slip_event(0.0, np.asarray(y0)) > 0:  # already slipping at t = 0: the event cannot fire
        attrs.update(slip_time_s=0.0, slip_theta_deg=float(theta0_deg), slip_preload_N=fp(0.0))
        if stop_at_slip:
            t_out = np.array([0.0])
            y_out = np.array(y0, dtype=float).reshape(2, 1)
            return _frame(p, fp, t_out, y_out, attrs, onset_index=0)

    sol = solve_ivp(
        rhs,
        (0.0, float(t_end_s)),
        y0,
        method="RK45",
        events=slip_event,
        max_step=max_step_s,
        rtol=rtol,
        atol=atol,
        dense_output=sample_step_s is not None,
    )
    if sol.status == -1:
        raise RuntimeError(f"simulate: integration failed: {sol.message}")

    t_slip = None
    if math.isnan(attrs["slip_time_s"]) and sol.t_events[0].size:
        t_slip = float(sol.t_events[0][0])
        th_slip = float(sol.y_events[0][0][0])
        attrs.update(
            slip_time_s=t_slip, slip_theta_deg=math.degrees(th_slip), slip_preload_N=fp(t_slip)
        )

    if sample_step_s is None:
        t_out, y_out = sol.t, sol.y
    else:
        t_stop = float(sol.t[-1])
        t_out = np.arange(0.0, t_stop, sample_step_s)
        extra = [t_stop] if t_stop - (t_out[-1] if t_out.size else -1.0) > 1e-12 else []
        if t_slip is not None and not stop_at_slip:
            extra.append(t_slip)
        t_out = np.unique(np.concatenate([t_out, extra]))
        y_out = sol.sol(t_out)
    onset = None
    if t_slip is not None and stop_at_slip:
        y_out = y_out.copy()
        y_out[:, -1] = sol.y_events[0][0]  # the exact event state on the last row
        onset = len(t_out) - 1
    return _frame(p, fp, t_out, y_out, attrs, onset_index=onset)


def _frame(
    p: FingerParams,
    fp: Callable[[float], float],
    t: np.ndarray,
    y: np.ndarray,
    attrs: dict,
    *,
    onset_index: int | None,
) -> pd.DataFrame:
    theta_deg = np.degrees(y[0])
    preload = np.array([fp(ti) for ti in t], dtype=float)
    f_n = preload - p.k_n_N_per_mm * p.radius_mm * (1.0 - np.cos(y[0]))
    f_t = p.k_t_N_per_mm * p.radius_mm * np.sin(y[0])
    slipping = np.abs(f_t) > p.mu * f_n
    if onset_index is not None:
        slipping[onset_index] = True
    df = pd.DataFrame(
        {
            "time_s": np.asarray(t, dtype=float),
            "theta_deg": theta_deg,
            "omega_deg_per_s": np.degrees(y[1]),
            "preload_N": preload,
            "f_n_N": f_n,
            "f_t_N": f_t,
            "slipping": slipping,
        }
    )
    df.attrs.update(attrs)
    return df


# --------------------------------------------------------------------------
# summaries
# --------------------------------------------------------------------------


def _json_float(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def predictions(p: FingerParams, preload_N: float | None = None) -> dict:
    """The model's predictions as a plain, JSON-serialisable dict.

    Parameters
    ----------
    p : FingerParams
    preload_N : float, optional
        Preload per finger, N.

    Returns
    -------
    dict
        Always ``k_n_N_per_mm``, ``k_t_N_per_mm``, ``mu``, ``radius_mm``,
        ``instability_preload_N`` (``f_p^i``) and ``slip_preload_N``
        (:func:`slip_preload`).  With a preload also ``preload_N``,
        ``stable`` (``f_p < f_p^i``), ``rest_angle_deg``, ``slip_angle_deg``,
        ``slips`` (``theta_r >= theta_f``: the quasi-static rest is beyond
        slip; with no rest angle the object turns on towards 180° and slips
        iff ``theta_f`` exists; False when ``theta_f`` does not exist), and
        ``f_n_N``, ``f_t_N`` at the rest angle.  Values the model cannot give
        (no rest angle, never slips) are ``None``.
    """
    out: dict = {
        "k_n_N_per_mm": float(p.k_n_N_per_mm),
        "k_t_N_per_mm": float(p.k_t_N_per_mm),
        "mu": float(p.mu),
        "radius_mm": float(p.radius_mm),
        "instability_preload_N": instability_preload(p),
        "slip_preload_N": slip_preload(p),
    }
    if preload_N is None:
        return out
    f, scalar = _as_preload(preload_N)
    if not scalar:
        raise InputError("preload_N: expected one number (N) for predictions")
    f = float(f)
    th_r = rest_angle_deg(p, f)
    th_f = slip_angle_deg(p, f)
    if math.isnan(th_r):
        # no rest angle: the object keeps turning towards 180 deg and so passes theta_f if it exists
        slips = not math.isnan(th_f)
        f_n = f_t = math.nan
    else:
        slips = bool(not math.isnan(th_f) and th_r >= th_f)
        f_n = normal_force_N(p, f, th_r)
        f_t = transverse_force_N(p, th_r)
    out.update(
        preload_N=f,
        stable=bool(f < instability_preload(p)),
        rest_angle_deg=_json_float(th_r),
        slip_angle_deg=_json_float(th_f),
        slips=slips,
        f_n_N=_json_float(f_n),
        f_t_N=_json_float(f_t),
    )
    return out


def format_report(p: FingerParams, preload_N: float | None = None) -> str:
    """The lines ``rotrack model ... [--preload N]`` prints (no trailing newline).

    Example::

        fingers: k_n = 0.5 N/mm, k_t = 0.16 N/mm, mu = 0.5, r = 30 mm
        instability preload f_p^i = k_t r = 4.8 N (theta = 0 unstable above)
        slip preload (rest angle reaches slip angle) = 5.877 N
        at preload 6 N: unstable, rest angle 28.07 deg, slip angle 27.03 deg
          forces at rest: f_n = 4.235 N, f_t = 2.259 N -> slips
    """
    d = predictions(p, preload_N)
    lines = [
        f"fingers: k_n = {fmt_g(p.k_n_N_per_mm)} N/mm, k_t = {fmt_g(p.k_t_N_per_mm)} N/mm, "
        f"mu = {fmt_g(p.mu)}, r = {fmt_g(p.radius_mm)} mm",
        f"instability preload f_p^i = k_t r = {fmt_g(d['instability_preload_N'])} N "
        "(theta = 0 unstable above)",
        f"slip preload (rest angle reaches slip angle) = {fmt_g(d['slip_preload_N'])} N",
    ]
    if preload_N is None:
        return "\n".join(lines)
    th_r, th_f = d["rest_angle_deg"], d["slip_angle_deg"]
    rest = "none (object turns away)" if th_r is None else f"{th_r:.2f} deg"
    slip = "never (0..180 deg)" if th_f is None else f"{th_f:.2f} deg"
    state = "stable" if d["stable"] else "unstable"
    lines.append(f"at preload {fmt_g(d['preload_N'])} N: {state}, rest angle {rest}, slip angle {slip}")
    if th_r is None:
        end = f"slips at {th_f:.2f} deg" if d["slips"] else "does not slip"
        lines.append(f"  no rest angle: the object turns on towards 180 deg and {end}")
    else:
        verdict = "slips" if d["slips"] else "holds"
        lines.append(
            f"  forces at rest: f_n = {fmt_g(d['f_n_N'])} N, f_t = {fmt_g(d['f_t_N'])} N -> {verdict}"
        )
    return "\n".join(lines)
