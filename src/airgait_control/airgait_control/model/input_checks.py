"""Checks every controller input passes before it is used, and the count of refusals.

Anyone on the DDS domain can publish ``joint_states`` or ``gait_reference``; a sample
that could not come from the leg or from a gait reference is refused, counted and its
reason kept (``controller_state``), and the previous good sample stays in use:

joint_states (:func:`check_joint_sample`)
    both ``hip`` and ``knee`` named (in any order, each once) with a position each; finite
    angles within one potentiometer turn (|q| <= pi); a stamp not older than the last
    accepted one and not ahead of the controller's clock by more than
    :data:`MAX_STAMP_AHEAD_S`.
gait_reference (:func:`check_reference_sample`)
    every number finite; phase within [0, 1]; period within :data:`PERIOD_RANGE_S`;
    angles within the safety configuration's soft limits (a reference beyond them would
    drive the leg into the e-stop); rates and accelerations within
    :data:`MAX_RATE_RAD_S` and :data:`MAX_ACCELERATION_RAD_S2`; the same stamp rules.

An out-of-order stamp is refused (the estimator would take a negative interval, and a
replayed old sample would move the leg back in time); an equal one is accepted (a repeat
changes nothing).  A stamp from the future is refused, so a forged sample cannot make
every real one that follows look out of order: hosts of one graph keep their clocks
within :data:`MAX_STAMP_AHEAD_S` of each other (chrony or PTP).
"""

import math
from collections.abc import Sequence

from airgait_common.conventions import JOINTS
from airgait_control.model.gaps import ReferencePoint

# s: how far ahead of the controller's clock a stamp may be (clock offsets between hosts
# and the transit of a sample are well below it).
MAX_STAMP_AHEAD_S = 0.1
# rad: a single-turn potentiometer reads within one turn.
MAX_JOINT_ANGLE_RAD = math.pi
# s: gait cycles a leg can walk (the paper's fastest is 1 s).
PERIOD_RANGE_S = (0.2, 60.0)
# rad/s, rad/s^2: far beyond the fastest gait (about 6 rad/s, 150 rad/s^2 at the 1 s cycle
# and amplitude 1.5); only a corrupted sample comes near them.
MAX_RATE_RAD_S = 30.0
MAX_ACCELERATION_RAD_S2 = 3000.0

INPUTS = ('joint_states', 'gait_reference')


def _stamp_problem(stamp_s: float, last_stamp_s: float | None, now_s: float) -> str | None:
    if not math.isfinite(stamp_s):
        return 'stamp is not finite'
    if last_stamp_s is not None and stamp_s < last_stamp_s:
        return (
            f'stamp {1e3 * (last_stamp_s - stamp_s):.1f} ms older than the last '
            'accepted sample (out of order)'
        )
    if stamp_s > now_s + MAX_STAMP_AHEAD_S:
        return f'stamp {stamp_s - now_s:.3f} s in the future'
    return None


def check_joint_sample(
    names: Sequence[str],
    positions: Sequence[float],
    stamp_s: float,
    last_stamp_s: float | None,
    now_s: float,
):
    """The hip and knee angles (rad) of a joint_states sample, or why it is refused.

    Parameters
    ----------
    names, positions : sequence
        The message's joint names and positions (rad).
    stamp_s : float
        The message's stamp, s.
    last_stamp_s : float or None
        Stamp of the last accepted sample, s (``None``: none yet).
    now_s : float
        The controller's clock (the clock the stamps are on), s.

    Returns
    -------
    tuple of 2 float or str
        ``(q_hip, q_knee)`` in rad, or the reason the sample is refused.
    """
    names = list(names)
    angles = []
    for joint in JOINTS:
        if names.count(joint) != 1:
            return f'joint_states names {names!r}: need hip and knee once each'
        i = names.index(joint)
        if i >= len(positions):
            return f'joint_states has {len(positions)} positions for {len(names)} names'
        q = float(positions[i])
        if not math.isfinite(q):
            return f'non-finite {joint} angle'
        if abs(q) > MAX_JOINT_ANGLE_RAD:
            return f'{joint} angle {q:.4g} rad beyond one potentiometer turn'
        angles.append(q)
    return _stamp_problem(stamp_s, last_stamp_s, now_s) or tuple(angles)


def check_reference_sample(
    point: ReferencePoint,
    stamp_s: float,
    last_stamp_s: float | None,
    now_s: float,
    soft_limits_rad: Sequence[float],
) -> str | None:
    """``None`` if a gait_reference sample may be used, else why it is refused.

    ``soft_limits_rad`` is ``(hip_min, hip_max, knee_min, knee_max)`` (rad, the safety
    configuration's); the other arguments are those of :func:`check_joint_sample`.
    """
    numbers = (point.phase, point.period_s, *point.q, *point.qd, *point.qdd)
    if not all(math.isfinite(float(v)) for v in numbers):
        return 'gait_reference has a non-finite value'
    if not 0.0 <= point.phase <= 1.0:
        return f'phase {point.phase:.4g} outside [0, 1]'
    low, high = PERIOD_RANGE_S
    if not low <= point.period_s <= high:
        return f'period {point.period_s:.4g} s outside [{low:g}, {high:g}] s'
    for j, joint in enumerate(JOINTS):
        q_min, q_max = soft_limits_rad[2 * j], soft_limits_rad[2 * j + 1]
        if not q_min <= point.q[j] <= q_max:
            return (
                f'{joint} reference {point.q[j]:.4g} rad beyond the soft limits '
                f'[{q_min:g}, {q_max:g}] rad'
            )
        if abs(point.qd[j]) > MAX_RATE_RAD_S:
            return f'{joint} reference rate {point.qd[j]:.4g} rad/s beyond {MAX_RATE_RAD_S:g}'
        if abs(point.qdd[j]) > MAX_ACCELERATION_RAD_S2:
            return (
                f'{joint} reference acceleration {point.qdd[j]:.4g} rad/s^2 beyond '
                f'{MAX_ACCELERATION_RAD_S2:g}'
            )
    return _stamp_problem(stamp_s, last_stamp_s, now_s)


class RejectionCount:
    """Refused samples per input since start, and the reason of the last one."""

    def __init__(self):
        self.counts = dict.fromkeys(INPUTS, 0)
        self.last_reason = ''

    def refuse(self, source: str, reason: str) -> str:
        """Count one refused sample of ``source``; return the reason with its source."""
        self.counts[source] += 1
        self.last_reason = f'{source}: {reason}'
        return self.last_reason
