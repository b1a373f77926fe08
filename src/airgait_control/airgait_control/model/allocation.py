"""Couples to six muscle forces over a base force R (paper eqs. 15-16, extended).

The paper states the allocation for the mono-articular pairs only: with one lever
arm ``l`` per joint, ``C = (F_ag - F_ant) l`` and the antagonist held at the base
force ``R`` (the joint stiffness) give ``F_ag = C/l + R`` (eq. 16).  Here the lever
arms are the exact, pose-dependent moment arms of :mod:`.geometry`
(``r = -dL/dq``, > 0 when pulling flexes the joint), so a joint torque is
``tau_j = sum_i r_ij F_i`` and the rule becomes:

1. Every active muscle starts at the base force ``R`` (so none is ever slack and the
   pair is pre-tensioned, as the paper's "base force").
2. The torque those base forces already make (arms are not symmetric) is removed
   from the demand: ``tau' = tau - sum_i r_i R``.
3. Bi-articular sharing.  The rectus femoris flexes the hip and extends the knee,
   the hamstring extends the hip and flexes the knee.  When the residual demand has
   exactly that sign pattern (``tau'_hip > 0 > tau'_knee`` for the rectus femoris,
   the mirror for the hamstring) the bi-articular muscle helps both joints at once;
   it takes ``share`` (0..1) of the largest extra force it can carry *without
   overshooting either joint*: ``dF = share * min(tau'_hip / r_hip, tau'_knee / r_knee)``.
   In the other two sign quadrants it would help one joint and fight the other, so it
   stays at ``R``.
4. The mono-articular agonist of each joint (flexor for a positive remaining torque,
   extensor for a negative one) covers what is left: ``dF = tau''_j / r_j`` (eq. 16),
   its antagonist stays at ``R``.

Every force is therefore ``>= R >= 0`` (no muscle pushes) and, when nothing has to be
clamped, ``sum_i r_ij F_i = tau_j`` holds exactly.  With ``use_biarticular=False``
(the paper's mono-articular comparison) the two bi-articular muscles carry no force
and are left out of the torque balance.
"""

import math
from typing import NamedTuple

import numpy as np

from airgait_common.conventions import (
    HAMSTRING,
    HIP_EXTENSOR,
    HIP_FLEXOR,
    KNEE_EXTENSOR,
    KNEE_FLEXOR,
    RECTUS_FEMORIS,
)

#: Moment arms smaller than this (m) are treated as a singular pose for that muscle.
MIN_ARM_M = 1e-4


class Allocation(NamedTuple):
    """Six muscle forces (N, conventions.MUSCLES order) and whether the pose was singular."""

    forces: tuple
    singular: bool


def allocate(tau_hip, tau_knee, arm_hip, arm_knee, base_force, share=0.5, use_biarticular=True):
    """Split joint torques into six muscle forces (scalar hot path).

    Parameters
    ----------
    tau_hip, tau_knee : float
        Anatomical joint torques to produce, N·m (flexion positive).
    arm_hip, arm_knee : sequence of 6 float
        Moment arms ``r = -dL/dq`` of each muscle about the hip and knee, m.
    base_force : float
        Base (antagonist) force R, N, ``>= 0``.
    share : float
        Fraction (0..1) of the bi-articular pair's feasible help that it takes.
    use_biarticular : bool
        False runs the two mono-articular pairs only; the bi-articular forces are 0.

    Returns
    -------
    Allocation
        ``forces`` (N) and ``singular``: a needed moment arm was below
        :data:`MIN_ARM_M`, in which case that muscle's extra force is left out (the
        torque is not fully produced, but no force is ever infinite or NaN).
    """
    r = base_force
    h0, h1, h2, h3, h4, h5 = arm_hip
    k0, k1, k2, k3, k4, k5 = arm_knee
    # Residual demand after the base forces (step 2).
    if use_biarticular:
        rem_h = tau_hip - r * (h0 + h1 + h2 + h3 + h4 + h5)
        rem_k = tau_knee - r * (k0 + k1 + k2 + k3 + k4 + k5)
        f_bi = r
    else:
        rem_h = tau_hip - r * (h0 + h1 + h2 + h3)
        rem_k = tau_knee - r * (k0 + k1 + k2 + k3)
        f_bi = 0.0
    f_rf = f_ham = f_bi
    singular = False
    # Step 3: a bi-articular muscle helps only where it helps both joints.
    if use_biarticular and share > 0.0:
        if rem_h > 0.0 and rem_k < 0.0:
            if h4 > MIN_ARM_M and k4 < -MIN_ARM_M:
                extra = share * min(rem_h / h4, rem_k / k4)
                f_rf += extra
                rem_h -= h4 * extra
                rem_k -= k4 * extra
        elif rem_h < 0.0 and rem_k > 0.0:
            if h5 < -MIN_ARM_M and k5 > MIN_ARM_M:
                extra = share * min(rem_h / h5, rem_k / k5)
                f_ham += extra
                rem_h -= h5 * extra
                rem_k -= k5 * extra
    # Step 4: mono-articular agonist per joint (eq. 16).
    f_hf = f_he = f_ke = f_kf = r
    if rem_h > 0.0:
        if h0 > MIN_ARM_M:
            f_hf += rem_h / h0
        else:
            singular = True
    elif rem_h < 0.0:
        if h1 < -MIN_ARM_M:
            f_he += rem_h / h1
        else:
            singular = True
    if rem_k > 0.0:
        if k3 > MIN_ARM_M:
            f_kf += rem_k / k3
        else:
            singular = True
    elif rem_k < 0.0:
        if k2 < -MIN_ARM_M:
            f_ke += rem_k / k2
        else:
            singular = True
    forces = [0.0] * 6
    forces[HIP_FLEXOR] = f_hf
    forces[HIP_EXTENSOR] = f_he
    forces[KNEE_EXTENSOR] = f_ke
    forces[KNEE_FLEXOR] = f_kf
    forces[RECTUS_FEMORIS] = f_rf
    forces[HAMSTRING] = f_ham
    return Allocation(tuple(forces), singular)


def allocate_batch(tau, arm_hip, arm_knee, base_force, share=0.5, use_biarticular=True):
    """Vectorized twin of :func:`allocate` over N states.

    Parameters
    ----------
    tau : array_like, shape (N, 2)
        Joint torques (hip, knee), N·m.
    arm_hip, arm_knee : array_like, shape (N, 6)
        Moment arms, m.
    base_force : float
        Base force R, N.
    share : float
        Bi-articular share, 0..1.
    use_biarticular : bool
        False leaves the bi-articular pair out (forces 0).

    Returns
    -------
    forces : ndarray, shape (N, 6)
        Muscle forces, N.
    singular : ndarray of bool, shape (N,)
        Rows where a needed moment arm was below :data:`MIN_ARM_M`.
    """
    tau = np.asarray(tau, dtype=float)
    ah = np.asarray(arm_hip, dtype=float)
    ak = np.asarray(arm_knee, dtype=float)
    n = tau.shape[0]
    active = np.ones(6) if use_biarticular else np.array([1.0, 1, 1, 1, 0, 0])
    forces = np.broadcast_to(base_force * active, (n, 6)).copy()
    rem_h = tau[:, 0] - base_force * (ah @ active)
    rem_k = tau[:, 1] - base_force * (ak @ active)
    if use_biarticular and share > 0.0:
        for idx, sign_h in ((RECTUS_FEMORIS, 1.0), (HAMSTRING, -1.0)):
            rh, rk = ah[:, idx], ak[:, idx]
            ok = (
                (sign_h * rem_h > 0.0)
                & (sign_h * rem_k < 0.0)
                & (sign_h * rh > MIN_ARM_M)
                & (sign_h * rk < -MIN_ARM_M)
            )
            with np.errstate(divide='ignore', invalid='ignore'):
                extra = share * np.minimum(rem_h / rh, rem_k / rk)
            extra = np.where(ok, extra, 0.0)
            forces[:, idx] += extra
            rem_h = rem_h - rh * extra
            rem_k = rem_k - rk * extra
    singular = np.zeros(n, dtype=bool)
    for rem, pos_idx, neg_idx, arms in (
        (rem_h, HIP_FLEXOR, HIP_EXTENSOR, ah),
        (rem_k, KNEE_FLEXOR, KNEE_EXTENSOR, ak),
    ):
        for idx, sign in ((pos_idx, 1.0), (neg_idx, -1.0)):
            need = sign * rem > 0.0
            arm = arms[:, idx]
            ok = need & (sign * arm > MIN_ARM_M)
            with np.errstate(divide='ignore', invalid='ignore'):
                extra = np.where(ok, rem / arm, 0.0)
            forces[:, idx] += extra
            singular |= need & ~ok
    return forces, singular


def joint_torques(forces, arm_hip, arm_knee):
    """Joint torques ``(tau_hip, tau_knee)``, N·m, of six forces (N) through the arms (m)."""
    return (
        math.fsum(f * a for f, a in zip(forces, arm_hip, strict=True)),
        math.fsum(f * a for f, a in zip(forces, arm_knee, strict=True)),
    )
