"""The safety configuration as the controllers see it, and the hazard it is checked against.

:func:`safety_limits` gives the settings fields every controller takes from
``config/safety.yaml`` (pressure range and slew limit), so a controller never asks the
bridge for what it will not pass.  :func:`worst_case_torque_rate` is the single-channel
hazard of ``docs/safety.md``: the fastest joint torque change one muscle's set-point can
cause when it moves at the slew limit, at the worst pose, pressure and contraction of the
model.
"""

import numpy as np


def safety_limits(safety) -> dict:
    """Controller settings fields from a :class:`airgait_common.safety_config.SafetyConfig`."""
    return {
        'min_pressure_pa': safety.min_pressure_pa,
        'max_pressure_pa': safety.max_pressure_pa,
        'max_slew_pa_per_s': safety.max_slew_pa_per_s,
    }


def worst_case_torque_per_pa(
    geometry, fit, *, n_poses: int = 61, n_pressures: int = 31, max_pressure_pa: float = 6.0e5
):
    """Largest joint torque sensitivity to one muscle's pressure, N·m/Pa, and where.

    ``|dF/dp(p, k(q))| * |r(q)|`` maximized over a grid of poses in the geometry's joint
    range and pressures in ``[0, max_pressure_pa]``, for each muscle and both joints.

    Returns
    -------
    (float, dict)
        The maximum (N·m/Pa) and ``{'muscle', 'joint', 'q_hip_rad', 'q_knee_rad',
        'pressure_pa'}`` of the worst case.
    """
    from airgait_common.conventions import JOINTS, MUSCLES

    (hip_lo, hip_hi), (knee_lo, knee_hi) = geometry.joint_range.hip, geometry.joint_range.knee
    hip = np.linspace(hip_lo, hip_hi, n_poses)
    knee = np.linspace(knee_lo, knee_hi, n_poses)
    qh, qk = (a.ravel() for a in np.meshgrid(hip, knee))
    _, k, arm_hip, arm_knee = geometry.evaluate_batch(qh, qk)
    best, where = -1.0, None
    for p in np.linspace(0.0, max_pressure_pa, n_pressures):
        dfdp = np.abs(fit.dforce_dpressure_batch(np.full_like(k, p), k))
        for j, arm in enumerate((arm_hip, arm_knee)):
            sens = dfdp * np.abs(arm)
            i = int(np.argmax(sens))
            if sens.flat[i] > best:
                pose, muscle = divmod(i, sens.shape[1])
                best = float(sens.flat[i])
                where = {
                    'muscle': MUSCLES[muscle],
                    'joint': JOINTS[j],
                    'q_hip_rad': float(qh[pose]),
                    'q_knee_rad': float(qk[pose]),
                    'pressure_pa': float(p),
                }
    return best, where


def worst_case_torque_rate(
    geometry, fit, max_slew_pa_per_s: float, max_pressure_pa: float = 6.0e5
) -> float:
    """Fastest joint torque change (N·m/s) one set-point moving at the slew limit causes."""
    sens, _ = worst_case_torque_per_pa(geometry, fit, max_pressure_pa=max_pressure_pa)
    return sens * max_slew_pa_per_s


def max_slew_for_hazard(
    geometry,
    fit,
    max_fault_torque_nm: float,
    reaction_time_s: float,
    max_pressure_pa: float = 6.0e5,
) -> float:
    """Highest slew limit (Pa/s) that keeps the single-channel hazard within its bound.

    One set-point ramping at the limit adds at most ``max_fault_torque_nm`` (N·m) to a
    joint within ``reaction_time_s`` (s), at the worst pose of the model.
    """
    sens, _ = worst_case_torque_per_pa(geometry, fit, max_pressure_pa=max_pressure_pa)
    return max_fault_torque_nm / (sens * reaction_time_s)
