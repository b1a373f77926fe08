r"""Baseline: AIRGAIT's earlier co-contraction position control (ROS-free).

The paper compares couple control with "the co-contraction model of position control
[3]", AIRGAIT's earlier controller, and cites it without details.  What the paper says
of it: the joint angles are turned into muscle contraction patterns ("the mono- and
bi-articular actuators model as a function of joint's angle was designed to estimate
the agonist and antagonist co-contraction's value", §III); it was "efficient in
actuating the antagonistic actuators" but its performance "dropped at 2 s (0.70 m/s)
gait cycle when the operating gait cycle speed was increased from 5 s (0.28 m/s) up to
1 s (1.40 m/s)" (§VII), which the paper attributes to the inertia and gravity of the
leg that this controller does not model (§VIII).  Everything else here (the static
muscle model, where the correction enters, the gains, the bi-articular rule) is a
**reconstruction**: a plausible controller of that family, not the original, whose
structure and numbers are not published in this paper.

One control step
----------------
1. **Contraction pattern** (eqs. 2-7, :mod:`.geometry`): the six contractions
   ``k_i(q_ref)`` the muscles have at the *reference* pose.
2. **Static pressure–contraction model at a co-contraction level**: each muscle gets
   the pressure at which it pulls the co-contraction force ``F_cc`` at that contraction,
   ``p0_i = P(F_cc, k_i(q_ref))`` by the inverted PAM fit (eqs. 17-21, :mod:`.muscle_fit`),
   i.e. one static pressure–contraction curve ``P(k)`` at the load ``F_cc``.  With both
   muscles of a pair tensioned this way the leg rests where the reference is (without
   gravity): a lagging joint leaves its agonist less contracted than planned, which then
   pulls harder, and its antagonist more contracted, which pulls less, so the muscles'
   own force-length property is the position feedback (equilibrium-point control).
   Raising ``F_cc`` stiffens the joints.
3. **Correction on the joint error** ``e = q_ref - q`` (rad): a PID in pressure units,
   ``dp_j = Kp e + Ki \int e dt + Kd (qd_ref - qd)`` (Pa), bounded to
   ``±max_correction_pa``, added to the agonist and subtracted from the antagonist of
   joint ``j`` (flexor ``+dp``, extensor ``-dp``).  The bi-articular muscles take the mean
   of their two joints' corrections with their signs (rectus femoris, a hip flexor and
   knee extensor: ``(dp_hip - dp_knee) / 2``; the hamstring the opposite).  The integral
   stops growing while its joint's correction is saturated (anti-windup).
4. Pressures clamped to ``[min_pressure_pa, max_pressure_pa]`` and flagged.

What it does *not* have, by construction: no model of the leg's inertia or gravity, no
feed-forward of the reference velocity or acceleration (``qdd_ref`` is ignored), no
compensation of the regulators' lag.  Those are what couple control adds.

The default settings (couple_controller's parameter specification) were chosen by a grid
over ``F_cc`` and the PID gains on the offline harness (simulated leg, default model
mismatch): the best 5 s tracking that stays stable at 2 s, the speeds the original was
used at.  Much higher gains oscillate: without lag compensation the loop sees the
regulators' ~0.12 s lag and dead time in full.

:meth:`CoContractionLaw.step` is the stateless scalar hot path (the integral is passed
in); :meth:`CoContractionLaw.command` keeps the integral (time enters as ``dt``) and has
the call signature of :meth:`.couple_law.CoupleControlLaw.command`, so the harness and
the node can run either law; :meth:`CoContractionLaw.step_batch` is the numpy twin of
``step``.
"""

import dataclasses
import math

import numpy as np

from airgait_common.conventions import HAMSTRING, N_MUSCLES, RECTUS_FEMORIS, paper_couples
from airgait_common.errors import ConfigError, InputError

from .couple_law import ControlOutput
from .inputs import Measured, Reference
from .muscle_fit import CONTRACTION_CLIPPED, PRESSURE_STATUS_MASK
from .settings import SettingsMixin, check_fit_range, check_settings
from .settings import spec_default as _default
from .slew import SlewLimiter

#: Sign of each joint's correction per muscle (+1 agonist of flexion), conventions.MUSCLES
#: order; the bi-articular muscles take half of each joint's.
_HIP_SIGN = (1.0, -1.0, 0.0, 0.0, 0.5, -0.5)
_KNEE_SIGN = (0.0, 0.0, -1.0, 1.0, -0.5, 0.5)

_GAIN_FIELDS = (
    'cocontraction_kp_hip_pa_per_rad',
    'cocontraction_kp_knee_pa_per_rad',
    'cocontraction_ki_hip_pa_per_rad_s',
    'cocontraction_ki_knee_pa_per_rad_s',
    'cocontraction_kd_hip_pa_s_per_rad',
    'cocontraction_kd_knee_pa_s_per_rad',
)


@dataclasses.dataclass(frozen=True)
class CoContractionSettings(SettingsMixin):
    """Tunable settings of the co-contraction baseline (SI units).

    Field names are the ``couple_controller`` parameter names, so a node's parameter
    values map onto them directly (:meth:`from_mapping`); defaults and bounds are its
    parameter specification's.

    Attributes
    ----------
    cocontraction_force_n : float
        Co-contraction level ``F_cc``, N: the tension every active muscle is set to hold
        at its reference contraction (the joints' stiffness).
    cocontraction_kp_hip_pa_per_rad, cocontraction_kp_knee_pa_per_rad : float
        Proportional gains, Pa/rad.
    cocontraction_ki_hip_pa_per_rad_s, cocontraction_ki_knee_pa_per_rad_s : float
        Integral gains, Pa/(rad·s) (0 = P or PD control).
    cocontraction_kd_hip_pa_s_per_rad, cocontraction_kd_knee_pa_s_per_rad : float
        Derivative gains on the rate error, Pa·s/rad.
    cocontraction_max_correction_pa : float
        Bound on each joint's correction ``|dp|``, Pa.
    use_biarticular : bool
        False vents the bi-articular pair (mono-articular pairs only).
    min_pressure_pa, max_pressure_pa : float
        Regulator command range, Pa.
    max_slew_pa_per_s : float
        The bridge's set-point rate limit, Pa/s (0: none); commands never change faster.
    """

    cocontraction_force_n: float = _default('cocontraction_force_n')
    cocontraction_kp_hip_pa_per_rad: float = _default('cocontraction_kp_hip_pa_per_rad')
    cocontraction_kp_knee_pa_per_rad: float = _default('cocontraction_kp_knee_pa_per_rad')
    cocontraction_ki_hip_pa_per_rad_s: float = _default('cocontraction_ki_hip_pa_per_rad_s')
    cocontraction_ki_knee_pa_per_rad_s: float = _default('cocontraction_ki_knee_pa_per_rad_s')
    cocontraction_kd_hip_pa_s_per_rad: float = _default('cocontraction_kd_hip_pa_s_per_rad')
    cocontraction_kd_knee_pa_s_per_rad: float = _default('cocontraction_kd_knee_pa_s_per_rad')
    cocontraction_max_correction_pa: float = _default('cocontraction_max_correction_pa')
    use_biarticular: bool = _default('use_biarticular')
    min_pressure_pa: float = 0.0
    max_pressure_pa: float = 600000.0
    max_slew_pa_per_s: float = 0.0

    def __post_init__(self):
        """Validate every field; raise ConfigError naming the bad one."""
        # Types and ranges: couple_controller's parameter specification.
        check_settings(self)


class CoContractionLaw:
    """Reference joint angles (and measured state) to six pressures, without a body model.

    Parameters
    ----------
    geometry : airgait_control.model.geometry.LegGeometry
        Contraction and moment-arm model of the six muscles.
    fit : airgait_control.model.muscle_fit.PamFit
        PAM force surface, degree <= 2 in pressure (closed-form invertible).
    settings : CoContractionSettings
        Tunable settings; replace them at run time with :meth:`set_settings`.
    """

    def __init__(self, geometry, fit, settings=None):
        fit.check_invertible()
        self.geometry = geometry
        self.fit = fit
        self._integral = [0.0, 0.0]
        self.set_settings(settings or CoContractionSettings())

    def set_settings(self, settings):
        """Swap in new (already validated) settings between two steps."""
        if not isinstance(settings, CoContractionSettings):
            raise ConfigError(
                f'settings: expected CoContractionSettings, got {type(settings).__name__}'
            )
        check_fit_range(settings, self.fit)
        self.settings = settings
        if getattr(self, 'slew', None) is None:
            self.slew = SlewLimiter(settings.max_slew_pa_per_s)
        else:
            self.slew.max_slew_pa_per_s = float(settings.max_slew_pa_per_s)
        if settings.cocontraction_ki_hip_pa_per_rad_s == 0.0:
            self._integral[0] = 0.0
        if settings.cocontraction_ki_knee_pa_per_rad_s == 0.0:
            self._integral[1] = 0.0

    def reset(self):
        """Forget the integral of the joint error (call when commanding resumes)."""
        self._integral = [0.0, 0.0]
        self.slew.reset()

    @property
    def integral(self):
        """``(hip, knee)`` integral of the joint error, rad·s."""
        return tuple(self._integral)

    def corrections(self, e_hip, e_knee, ed_hip, ed_knee, i_hip=0.0, i_knee=0.0):
        """Per-joint pressure corrections ``(dp_hip, dp_knee)``, Pa, and whether each saturated.

        Parameters
        ----------
        e_hip, e_knee : float
            Joint errors ``q_ref - q``, rad.
        ed_hip, ed_knee : float
            Rate errors ``qd_ref - qd``, rad/s.
        i_hip, i_knee : float
            Integrals of the joint errors, rad·s.

        Returns
        -------
        (float, float, bool, bool)
        """
        s = self.settings
        lim = s.cocontraction_max_correction_pa
        dh = (
            s.cocontraction_kp_hip_pa_per_rad * e_hip
            + s.cocontraction_ki_hip_pa_per_rad_s * i_hip
            + s.cocontraction_kd_hip_pa_s_per_rad * ed_hip
        )
        dk = (
            s.cocontraction_kp_knee_pa_per_rad * e_knee
            + s.cocontraction_ki_knee_pa_per_rad_s * i_knee
            + s.cocontraction_kd_knee_pa_s_per_rad * ed_knee
        )
        sat_h = abs(dh) > lim
        sat_k = abs(dk) > lim
        if sat_h:
            dh = math.copysign(lim, dh)
        if sat_k:
            dk = math.copysign(lim, dk)
        return dh, dk, sat_h, sat_k

    def step(
        self,
        reference: Reference,
        measured: Measured,
        integral_rad_s: tuple[float, float] = (0.0, 0.0),
    ) -> ControlOutput:
        """Compute one control step (scalar hot path; the integral is an input).

        Parameters
        ----------
        reference : Reference
            Reference joint angles (rad), rates (rad/s) and accelerations (rad/s²;
            checked but unused: no body model).
        measured : Measured
            Measured joint angles (rad) and estimated rates (rad/s).
        integral_rad_s : (float, float)
            Integrals of the hip and knee errors, rad·s.

        Returns
        -------
        ControlOutput
            ``forces`` are the fit's forces at the commanded pressures and the reference
            contractions (N); ``tau_hip``, ``tau_knee`` the joint torques they make at the
            reference pose (N·m), ``c1``, ``c2`` the same in the paper's signs.

        Raises
        ------
        InputError
            If any input is not finite (the caller then commands nothing).
        """
        q_hip_ref, q_knee_ref, qd_hip_ref, qd_knee_ref = reference[:4]
        q_hip, q_knee, qd_hip, qd_knee = measured
        i_hip, i_knee = integral_rad_s
        values = (*reference, *measured, i_hip, i_knee)
        if not all(map(math.isfinite, values)):
            raise InputError(f'non-finite controller input: {values}')
        s = self.settings
        dh, dk, _, _ = self.corrections(
            q_hip_ref - q_hip,
            q_knee_ref - q_knee,
            qd_hip_ref - qd_hip,
            qd_knee_ref - qd_knee,
            i_hip,
            i_knee,
        )
        _, kk, arm_h, arm_k = self.geometry.evaluate(q_hip_ref, q_knee_ref)
        invert = self.fit.pressure
        force = self.fit.force
        f_cc = s.cocontraction_force_n
        p_lo, p_hi = s.min_pressure_pa, s.max_pressure_pa
        pressures = [0.0] * N_MUSCLES
        forces = [0.0] * N_MUSCLES
        clamped = [False] * N_MUSCLES
        clipped = [False] * N_MUSCLES
        tau_h = tau_k = 0.0
        n_active = N_MUSCLES if s.use_biarticular else 4
        for i in range(n_active):
            p0, flag = invert(f_cc, kk[i])
            status = flag & PRESSURE_STATUS_MASK
            p = p0 + _HIP_SIGN[i] * dh + _KNEE_SIGN[i] * dk
            if p > p_hi:
                p, status = p_hi, 2
            elif p < p_lo:
                p, status = p_lo, 1
            pressures[i] = p
            clamped[i] = status != 0
            clipped[i] = (flag & CONTRACTION_CLIPPED) != 0
            f = force(p, kk[i])
            forces[i] = f
            tau_h += arm_h[i] * f
            tau_k += arm_k[i] * f
        if not s.use_biarticular:
            # Mono-articular mode: the bi-articular pair is vented, not "clamped".
            pressures[RECTUS_FEMORIS] = pressures[HAMSTRING] = p_lo
        c1, c2 = paper_couples(tau_h, tau_k)
        return ControlOutput(
            tuple(pressures),
            tuple(forces),
            tuple(kk),
            tuple(clamped),
            c1,
            c2,
            tau_h,
            tau_k,
            False,
            contraction_clipped=tuple(clipped),
        )

    def command(self, dt: float, reference: Reference, measured: Measured) -> ControlOutput:
        """One control step that also integrates the joint error (stateful).

        Parameters
        ----------
        dt : float
            Time since the previous call, s (> 0).
        reference, measured
            As :meth:`step`.

        Returns
        -------
        ControlOutput
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f'dt: must be > 0, got {dt!r}')
        out = self.step(reference, measured, (self._integral[0], self._integral[1]))
        s = self.settings
        e = (reference.q_hip_rad - measured.q_hip_rad, reference.q_knee_rad - measured.q_knee_rad)
        ed = (
            reference.qd_hip_rad_s - measured.qd_hip_rad_s,
            reference.qd_knee_rad_s - measured.qd_knee_rad_s,
        )
        gains = (
            (s.cocontraction_ki_hip_pa_per_rad_s, 0),
            (s.cocontraction_ki_knee_pa_per_rad_s, 1),
        )
        _, _, sat_h, sat_k = self.corrections(e[0], e[1], ed[0], ed[1], *self._integral)
        for (ki, j), sat in zip(gains, (sat_h, sat_k), strict=True):
            # Anti-windup: integrate only while the correction is not saturated, or when
            # the error would bring it back.
            if ki > 0.0 and (not sat or e[j] * self._integral[j] < 0.0):
                self._integral[j] += e[j] * dt
        sent = self.slew.limit(out.pressures, dt)
        return out._replace(pressures=sent, slew_limited=self.slew.last_limited)

    def step_batch(self, reference, measured, integral=None):
        """Vectorized twin of :meth:`step` over N states (offline sweeps).

        Parameters
        ----------
        reference : array_like, shape (N, 6) or (N, 4)
            Columns q_hip, q_knee (rad), qd_hip, qd_knee (rad/s) and optionally the
            accelerations (rad/s², unused).
        measured : array_like, shape (N, 2) or (N, 4)
            Columns q_hip, q_knee (rad) and optionally qd_hip, qd_knee (rad/s).
        integral : array_like, shape (N, 2), optional
            Integrals of the joint errors, rad·s (default 0).

        Returns
        -------
        dict of ndarray
            ``pressures``, ``forces``, ``contractions``, ``clamped``,
            ``contraction_clipped`` (N, 6); ``c1``, ``c2`` (N,), ``tau`` (N, 2).
        """
        s = self.settings
        ref = np.asarray(reference, dtype=float)
        meas = np.asarray(measured, dtype=float)
        if ref.ndim != 2 or ref.shape[1] not in (4, 6):
            raise InputError(f'reference: expected shape (N, 4 or 6), got {ref.shape}')
        n = ref.shape[0]
        if meas.ndim != 2 or meas.shape[1] not in (2, 4) or meas.shape[0] != n:
            raise InputError(f'measured: expected shape ({n}, 2 or 4), got {meas.shape}')
        integ = np.zeros((n, 2)) if integral is None else np.asarray(integral, dtype=float)
        if integ.shape != (n, 2):
            raise InputError(f'integral: expected shape ({n}, 2), got {integ.shape}')
        if not (np.isfinite(ref).all() and np.isfinite(meas).all() and np.isfinite(integ).all()):
            raise InputError('non-finite controller input in batch')
        if meas.shape[1] == 2:
            meas = np.hstack([meas, np.zeros_like(meas)])
        kp = np.array([s.cocontraction_kp_hip_pa_per_rad, s.cocontraction_kp_knee_pa_per_rad])
        ki = np.array([s.cocontraction_ki_hip_pa_per_rad_s, s.cocontraction_ki_knee_pa_per_rad_s])
        kd = np.array([s.cocontraction_kd_hip_pa_s_per_rad, s.cocontraction_kd_knee_pa_s_per_rad])
        dp = kp * (ref[:, 0:2] - meas[:, 0:2]) + ki * integ + kd * (ref[:, 2:4] - meas[:, 2:4])
        lim = s.cocontraction_max_correction_pa
        dp = np.clip(dp, -lim, lim)
        _, kk, arm_h, arm_k = self.geometry.evaluate_batch(ref[:, 0], ref[:, 1])
        p0, flag = self.fit.pressure_batch(np.full((n, N_MUSCLES), s.cocontraction_force_n), kk)
        p = p0 + dp[:, 0:1] * np.array(_HIP_SIGN) + dp[:, 1:2] * np.array(_KNEE_SIGN)
        clamped = (
            ((flag & PRESSURE_STATUS_MASK) != 0)
            | (p > s.max_pressure_pa)
            | (p < s.min_pressure_pa)
        )
        clipped = (flag & CONTRACTION_CLIPPED) != 0
        p = np.clip(p, s.min_pressure_pa, s.max_pressure_pa)
        forces = self.fit.force_batch(p, kk)
        if not s.use_biarticular:
            idle = [RECTUS_FEMORIS, HAMSTRING]
            p[:, idle] = s.min_pressure_pa
            clamped[:, idle] = False
            clipped[:, idle] = False
            forces[:, idle] = 0.0
        tau = np.column_stack([np.sum(arm_h * forces, axis=1), np.sum(arm_k * forces, axis=1)])
        return {
            'pressures': p,
            'forces': forces,
            'contractions': kk,
            'clamped': clamped,
            'contraction_clipped': clipped,
            'c1': tau[:, 0].copy(),
            'c2': -tau[:, 1],
            'tau': tau,
        }
