"""Least-squares identification of the leg (subject + orthosis) from a recorded walk.

Inputs are what the graph records: the potentiometer angles (``joint_states``) and the
six pressure commands (``pressure_command``), on one time base.  The muscle torques are
not measured; they are rebuilt from the commands through a regulator model (first-order
lag ``tau`` + dead time ``d``), the PAM fit and the orthosis geometry of the model YAML::

    p_i = lag_d,tau(u_i),  F_i = max(0, f(p_i, k_i(q))),  tau_m = Σ_i r_i(q) F_i

The Newton-Euler couples (:mod:`.dynamics`) are linear in four base inertial parameters
(with the hip-knee distance ``l1`` and ``g`` known)::

    a1 = I11 + I22 + m1 d1² + m2 (l1² + d2²),  a3 = I22 + m2 d2²,
    beta = m2 d2   (a2 = beta l1, G2 = beta g),  gamma = m1 d1 + m2 l1   (G1 = gamma g)

and the joint model is linear in the passive terms (:mod:`.passive`: Riener & Edrich
stiffness scales ``s_hip``, ``s_knee``, viscous dampings ``b_hip``, ``b_knee``) and a
smoothed Coulomb friction per joint.  So for one regulator model::

    tau_m(t) = Y(q, q̇, q̈) theta,  theta = (a1, a3, beta, gamma, s_h, s_k, b_h, b_k, c_h, c_k)

is solved by weighted least squares (each joint's equations weighted by its residual
variance, two passes).  The regulator model is either given (the lab's measurement, as
in ``couple_controller.yaml``) or searched on a grid for the smallest residual of the
swing samples.  Measured on simulated walks: without a treadmill the search finds the
plant's 0.10 s / 20 ms exactly; on the treadmill it picks 0.13 s / 10 ms (the lag is
weakly visible in a 2 s walk and trades against the belt force), and the inertial
parameters are then 8-16 % off instead of 1-4 %: give the regulators when they are
known.  Angles are low-passed with a zero-phase Butterworth filter and differentiated;
the same filter is applied to the rebuilt torques, so both sides of the regression see
the same delay-free smoothing.

On the treadmill the belt force is not recorded, so it is identified too: with the belt
height, belt speed (``stride_length_m / period_s``) and slip scale ``v_slip`` of the model,
the treadmill law (:mod:`airgait_sim.subject.treadmill`) is linear in the contact
stiffness ``k``, damping ``c`` and the products ``μ k``, ``μ c``, four more columns
``Jᵀ (F_t, N)`` built from the measured ankle penetration and velocity.

Uncertainties are the standard errors ``sqrt(diag(σ² (YᵀWY)⁻¹))`` of the final pass.
They assume white residuals; the residuals of a filtered recording are correlated, so
they are a lower bound (the tests compare with the truth instead).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, sosfiltfilt

from airgait_common.conventions import N_MUSCLES
from airgait_common.errors import InputError

from .passive import riener_edrich_moments_batch
from .subject import ankle_point_batch

PARAMETERS = (
    'a1_kgm2',
    'a3_kgm2',
    'beta_kgm',
    'gamma_kgm',
    'hip_stiffness_scale',
    'knee_stiffness_scale',
    'hip_damping_nm_s_per_rad',
    'knee_damping_nm_s_per_rad',
    'hip_coulomb_nm',
    'knee_coulomb_nm',
)
CONTACT_PARAMETERS = (
    'contact_stiffness_n_per_m',
    'contact_damping_n_s_per_m',
    'friction_x_stiffness_n_per_m',
    'friction_x_damping_n_s_per_m',
)
BASE_INERTIAL = PARAMETERS[:4]
#: Velocity scale of the smoothed Coulomb regressor, rad/s (the plant's friction law).
COULOMB_VELOCITY_RAD_S = 0.02
#: Regulator models searched when none is given: time constants and dead times, s.
TAU_GRID_S = tuple(round(0.04 + 0.01 * i, 3) for i in range(13))
DEAD_GRID_S = tuple(round(0.005 * i, 3) for i in range(9))
#: Least walk accepted, s.
MIN_DURATION_S = 20.0
#: Share of samples with a command at the regulator limit above which a recording is
#: refused as saturated (the muscle forces are then not what the model assumes).
MAX_SATURATED_SHARE = 0.10


class IdentificationError(InputError):
    """The recording cannot be identified; the message says why."""


@dataclass
class Identification:
    """Result of :func:`identify`."""

    theta: dict
    stderr: dict
    regulator_tau_s: float
    regulator_dead_time_s: float
    residual_rms_nm: tuple
    samples_used: int
    duration_s: float
    grid: list = field(default_factory=list)

    def segments(self, thigh_length_m, thigh_com_m, shank_com_m):
        """One set of effective segments with these base parameters (see module doc).

        The COM distances of a prior model are kept where they give positive masses and
        inertias; the base parameters (all the dynamics depends on) are reproduced
        exactly.

        Returns
        -------
        dict
            ``thigh`` and ``shank`` mappings (``length_m`` of the thigh only; the caller
            adds the shank length), for the model YAML's ``leg:`` section.
        """
        a1, a3, beta, gamma = (self.theta[k] for k in BASE_INERTIAL)
        l1 = thigh_length_m
        if not (a1 > 0 and a3 > 0 and beta > 0 and gamma > 0):
            raise IdentificationError(
                f'identified base parameters are not physical '
                f'(a1 {a1:.4g}, a3 {a3:.4g}, beta {beta:.4g}, '
                f'gamma {gamma:.4g}); the recording does not excite '
                'the leg enough'
            )
        d2 = min(shank_com_m, 0.9 * a3 / beta)  # I22 = a3 - beta d2 > 0
        m2 = beta / d2
        i2 = a3 - beta * d2
        m1d1 = gamma - m2 * l1
        if m1d1 <= 0.0:
            raise IdentificationError(
                'identified gamma is smaller than the shank moment m2 l1: not a physical leg'
            )
        rest = a1 - a3 - m2 * l1 * l1  # I11 + m1 d1²
        d1 = min(thigh_com_m, 0.9 * rest / m1d1)
        if d1 <= 0.0:
            raise IdentificationError('identified a1 leaves no thigh inertia: not a physical leg')
        m1 = m1d1 / d1
        i1 = rest - m1d1 * d1
        return {
            'thigh': {'length_m': l1, 'mass_kg': m1, 'com_m': d1, 'inertia_com_kgm2': i1},
            'shank': {'mass_kg': m2, 'com_m': d2, 'inertia_com_kgm2': i2},
        }


def base_parameters(params):
    """True base parameters ``(a1, a3, beta, gamma)`` of a :class:`~.dynamics.LegParams`."""
    th, sh = params.thigh, params.shank
    l1 = th.length_m
    a1 = (
        th.inertia_com_kgm2
        + sh.inertia_com_kgm2
        + th.mass_kg * th.com_m**2
        + sh.mass_kg * (l1**2 + sh.com_m**2)
    )
    a3 = sh.inertia_com_kgm2 + sh.mass_kg * sh.com_m**2
    return {
        'a1_kgm2': a1,
        'a3_kgm2': a3,
        'beta_kgm': sh.mass_kg * sh.com_m,
        'gamma_kgm': th.mass_kg * th.com_m + sh.mass_kg * l1,
    }


def lag_pressures(t_s, commands_pa, tau_s, dead_time_s, dt_s):
    """Regulator outputs on the uniform grid ``t_s`` for held commands (exact ZOH)."""
    # A dead time between samples is split linearly between the two neighbours.
    steps = dead_time_s / dt_s
    n_delay = int(math.floor(steps + 1e-9))
    frac = steps - n_delay

    def shifted(n):
        v = np.empty_like(commands_pa)
        v[n:] = commands_pa[: len(commands_pa) - n] if n else commands_pa
        v[:n] = commands_pa[0]
        return v

    u = shifted(n_delay)
    if frac > 1e-9:
        u = (1.0 - frac) * u + frac * shifted(n_delay + 1)
    alpha = 1.0 - math.exp(-dt_s / tau_s) if tau_s > 0.0 else 1.0
    from scipy.signal import lfilter

    # p[n] = p[n-1] + alpha (u[n-1] - p[n-1]) ⇒ p = lfilter([0, alpha], [1, alpha - 1], u).
    zi = (1.0 - alpha) * u[0]
    p, _ = lfilter([0.0, alpha], [1.0, alpha - 1.0], u, axis=0, zi=np.full((1, u.shape[1]), zi))
    return p


def _regressor(q, qd, qdd, l1, g):
    n = q.shape[0]
    qh, qk = q[:, 0], q[:, 1]
    vh, vk = qd[:, 0], qd[:, 1]
    ah, ak = qdd[:, 0], qdd[:, 1]
    ck, sk = np.cos(qk), np.sin(qk)
    s12 = np.sin(qh - qk)
    y = np.zeros((2 * n, len(PARAMETERS)))
    hip, knee = slice(0, n), slice(n, 2 * n)
    y[hip, 0] = ah
    y[hip, 1] = -ak
    y[knee, 1] = ak - ah
    y[hip, 2] = l1 * (2.0 * ck * ah - ck * ak + sk * (vk - 2.0 * vh) * vk) + g * s12
    y[knee, 2] = l1 * (-ck * ah + sk * vh * vh) - g * s12
    y[hip, 3] = g * np.sin(qh)
    m = riener_edrich_moments_batch(q)
    y[hip, 4] = -m[:, 0]
    y[knee, 5] = -m[:, 1]
    y[hip, 6] = vh
    y[knee, 7] = vk
    y[hip, 8] = np.tanh(vh / COULOMB_VELOCITY_RAD_S)
    y[knee, 9] = np.tanh(vk / COULOMB_VELOCITY_RAD_S)
    return y


def _contact_columns(q, qd, thigh_m, shank_m, hip_height_m, belt_speed_m_s, slip_m_s):
    """Columns of k, c, μk, μc in ``tau_m = ... - Jᵀ F`` (stacked hip; knee rows)."""
    n = q.shape[0]
    _, y, jac = ankle_point_batch(q, thigh_m, shank_m)
    pen = np.maximum(-hip_height_m - y, 0.0)
    inside = pen > 0.0
    vx = np.einsum('nj,nj->n', jac[:, 0, :], qd)
    vy = np.einsum('nj,nj->n', jac[:, 1, :], qd)
    press = np.where(inside, np.maximum(-vy, 0.0), 0.0)
    slip = np.tanh((vx - belt_speed_m_s) / slip_m_s)
    cols = np.zeros((2 * n, 4))
    for c, (fx, fy) in enumerate(
        ((0.0, pen), (0.0, press), (-pen * slip, 0.0), (-press * slip, 0.0))
    ):
        fx = np.broadcast_to(fx, (n,))
        fy = np.broadcast_to(fy, (n,))
        cols[:n, c] = -(jac[:, 0, 0] * fx + jac[:, 1, 0] * fy)
        cols[n:, c] = -(jac[:, 0, 1] * fx + jac[:, 1, 1] * fy)
    return cols


def _wls(y, b, n):
    """Two-pass weighted LS over stacked (hip; knee) rows: theta, stderr, rms per joint."""
    w = np.ones(2 * n)
    for _ in range(2):
        sw = np.sqrt(w)
        theta, *_ = np.linalg.lstsq(y * sw[:, None], b * sw, rcond=None)
        r = b - y @ theta
        var = (float(np.mean(r[:n] ** 2)), float(np.mean(r[n:] ** 2)))
        w = np.concatenate(
            (np.full(n, 1.0 / max(var[0], 1e-12)), np.full(n, 1.0 / max(var[1], 1e-12)))
        )
    sw = np.sqrt(w)
    a = y * sw[:, None]
    chi2 = float(np.sum((r * sw) ** 2))
    dof = max(2 * n - y.shape[1], 1)
    cov = np.linalg.pinv(a.T @ a) * chi2 / dof
    return (
        theta,
        np.sqrt(np.maximum(np.diag(cov), 0.0)),
        (math.sqrt(var[0]), math.sqrt(var[1])),
        chi2,
    )


def identify(
    t_s,
    q_rad,
    commands_pa,
    geometry,
    fit,
    *,
    thigh_length_m,
    shank_length_m,
    gravity_mps2=9.81,
    max_pressure_pa=6.0e5,
    hip_height_m=None,
    belt_speed_m_s=0.0,
    slip_velocity_m_s=0.25,
    cutoff_hz=8.0,
    rate_hz=200.0,
    tau_grid_s=TAU_GRID_S,
    dead_grid_s=DEAD_GRID_S,
):
    """Identify the leg from angles and commands (see the module docstring).

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Sample times of the angles, s (increasing).
    q_rad : array_like, shape (N, 2)
        Measured hip and knee angles, rad.
    commands_pa : array_like, shape (N, 6)
        The pressure command held at each sample, Pa.
    geometry, fit
        The orthosis geometry and PAM fit of the model YAML.
    thigh_length_m, shank_length_m : float
        Link lengths, m (known from the model).
    hip_height_m : float, optional
        Hip above the treadmill belt, m: the belt force is then identified as well.
    belt_speed_m_s, slip_velocity_m_s : float
        Belt velocity along x (negative: backward) and the friction's slip scale, m/s.
    gravity_mps2 : float
        Gravity, m/s².
    max_pressure_pa : float
        Regulator limit, Pa (for the saturation check).
    cutoff_hz, rate_hz : float
        Low-pass cut-off of angles and torques, and the resampling rate, Hz.
    tau_grid_s, dead_grid_s : tuple of float
        Regulator models tried (one each: the regulators are given), s.

    Raises
    ------
    IdentificationError
        Too short, non-finite, saturated, or nothing left to fit.
    """
    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q_rad, dtype=float)
    u = np.asarray(commands_pa, dtype=float)
    if t.ndim != 1 or q.shape != (t.size, 2) or u.shape != (t.size, N_MUSCLES):
        raise IdentificationError(
            f'identify: expected t (N,), q (N, 2), commands (N, 6); got '
            f'{t.shape}, {q.shape}, {u.shape}'
        )
    if not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(u).all()):
        raise IdentificationError('the recording has non-finite angles or pressures')
    if t.size < 2 or t[-1] - t[0] < MIN_DURATION_S:
        dur = t[-1] - t[0] if t.size > 1 else 0.0
        raise IdentificationError(
            f'the recording is too short: {dur:.1f} s of joint_states '
            f'with pressure_command, need at least {MIN_DURATION_S:g} s'
        )
    saturated = float(np.mean(np.any(u >= 0.99 * max_pressure_pa, axis=1)))
    if saturated > MAX_SATURATED_SHARE:
        raise IdentificationError(
            f'the recording is saturated: {100 * saturated:.0f} % of the '
            f'samples command a muscle at the {max_pressure_pa / 1e3:g} '
            f'kPa limit (at most {100 * MAX_SATURATED_SHARE:g} %)'
        )
    # Uniform grid at rate_hz; commands held (the regulators hold the last command).
    dt = 1.0 / rate_hz
    grid = np.arange(t[0], t[-1], dt)
    qg = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(2)])
    idx = np.clip(np.searchsorted(t, grid, side='right') - 1, 0, t.size - 1)
    ug = u[idx]
    sos = butter(4, cutoff_hz, fs=rate_hz, output='sos')
    qf = sosfiltfilt(sos, qg, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    _, kk, arm_h, arm_k = geometry.evaluate_batch(qf[:, 0], qf[:, 1])
    # Leave out the ends (filter transients) and stance.
    edge = int(round(1.0 * rate_hz))
    keep = np.zeros(grid.size, dtype=bool)
    keep[edge:-edge] = True
    n = int(keep.sum())
    if n < 10 * len(PARAMETERS):
        raise IdentificationError(
            f'only {n} samples left after leaving out the ends and the '
            'stance phase: nothing to identify'
        )
    y = _regressor(qf[keep], qd[keep], qdd[keep], thigh_length_m, gravity_mps2)
    names = PARAMETERS
    # The regulator model is chosen on the swing samples only: in stance the belt-force
    # columns can absorb a wrong lag (measured: 0.13 s / 10 ms picked for 0.1 s / 20 ms).
    swing = np.ones(n, dtype=bool)
    if hip_height_m is not None:
        _, y_ankle, _ = ankle_point_batch(qf, thigh_length_m, shank_length_m)
        stance = (y_ankle <= -hip_height_m + 0.005).astype(float)
        reach = int(round(rate_hz / cutoff_hz))
        stance = np.convolve(stance, np.ones(2 * reach + 1), mode='same') > 0.0
        swing = ~stance[keep]
        if swing.sum() < 10 * len(PARAMETERS):
            raise IdentificationError(
                'too little swing in the recording to identify the regulators'
            )
    n_sw = int(swing.sum())
    y_sw = y[np.concatenate((swing, swing))]
    if hip_height_m is not None:
        cols = _contact_columns(
            qf, qd, thigh_length_m, shank_length_m, hip_height_m, belt_speed_m_s, slip_velocity_m_s
        )
        # The same filter as the torques: the belt force enters through the filtered side.
        n_all = qf.shape[0]
        cols = np.vstack(
            (sosfiltfilt(sos, cols[:n_all], axis=0), sosfiltfilt(sos, cols[n_all:], axis=0))
        )
        mask = np.concatenate((keep, keep))
        y = np.hstack((y, cols[mask]))
        names = PARAMETERS + CONTACT_PARAMETERS
    best = None
    results = []
    for tau in tau_grid_s:
        for dead in dead_grid_s:
            p = lag_pressures(grid, ug, float(tau), float(dead), dt)
            forces = np.where(
                (p > 0.0) & (kk >= 0.0), fit.force_batch(np.maximum(p, 0.0), kk), 0.0
            )
            forces = np.maximum(forces, 0.0)
            tau_m = np.column_stack(
                (np.sum(arm_h * forces, axis=1), np.sum(arm_k * forces, axis=1))
            )
            tau_m = sosfiltfilt(sos, tau_m, axis=0)
            b = np.concatenate((tau_m[keep, 0], tau_m[keep, 1]))
            b_sw = b[np.concatenate((swing, swing))]
            _, _, rms, _ = _wls(y_sw, b_sw, n_sw)
            # Compare grid points on the unweighted residual sum of both joints.
            score = rms[0] ** 2 + rms[1] ** 2
            results.append((float(tau), float(dead), score))
            if best is None or score < best[0]:
                best = (score, float(tau), float(dead), b)
    _, tau, dead, b = best
    theta, se, rms, _ = _wls(y, b, n)
    return Identification(
        theta=dict(zip(names, map(float, theta), strict=True)),
        stderr=dict(zip(names, map(float, se), strict=True)),
        regulator_tau_s=tau,
        regulator_dead_time_s=dead,
        residual_rms_nm=rms,
        samples_used=n,
        duration_s=float(t[-1] - t[0]),
        grid=results,
    )
