"""The couple control law: desired hip/knee motion to six regulator pressures.

One control step (paper Fig. 5, eqs. 10-21):

1. Couples from the reference motion by the Newton-Euler model (eqs. 8-9,
   :mod:`.dynamics`), plus an optional PD correction on the measured state
   (``kp``, ``kd``; zero gains reproduce the paper's pure model):
   ``tau = ID(q_ref, qd_ref, qdd_ref) + Kp (q_ref - q) + Kd (qd_ref - qd)``.
2. The six contractions and moment arms from the orthosis geometry (eqs. 2-7,
   :mod:`.geometry`) at the reference pose (default: the muscles are then set for
   the pose they should be in, so a lagging leg meets the extra force of a less
   contracted agonist, the muscles' own position feedback) or at the measured pose.
3. Forces over the base force R (eqs. 15-16 with the bi-articular pair,
   :mod:`.allocation`).
4. Pressures by the closed-form inversion of the PAM fit (eqs. 17-21,
   :mod:`.muscle_fit`), clamped to ``[min_pressure_pa, max_pressure_pa]`` and flagged.

Regulator-lag compensation (not in the paper; off when both times are 0).  The
electro-pneumatic regulators follow their set-point with a dead time ``d`` and a
first-order lag ``tau``; the paper's 0.2 s time shift is mostly that lag.  With
``regulator_dead_time_s`` plus ``loop_latency_s`` (the loop's own sample-to-set-point
delay) ``= d`` the reference is taken ``d`` ahead (Taylor from its position, rate and
acceleration), and with ``regulator_tau_s = tau``
:meth:`CoupleControlLaw.command` adds the inverse of the lag,
``p_cmd = p + tau dp/dt`` (the rate through a ``lead_filter_s`` low-pass so sensor
noise is not amplified without bound), before the final clamp.  The preview moves the
feed-forward part only (couples and, with ``contraction_source = 'reference'``, the pose
of the contractions): the PD error compares the measured state with the reference of the
same instant, so a leg that follows its reference gets no feedback torque.

Feedback gain on slew saturation (not in the paper; off when ``saturation_min_gain`` is
1): :meth:`CoupleControlLaw.command` scales the PD correction by a factor that falls while
the feedback drives the commands into the slew limit, whose phase lag otherwise turns a
large error into a growing orbit (:mod:`.saturation_gain`).

:meth:`CoupleControlLaw.step` is the stateless scalar hot path (pure Python, a few µs);
:meth:`CoupleControlLaw.command` adds the stateful lag compensation (time enters as
``dt``); :meth:`CoupleControlLaw.step_batch` is the numpy twin of ``step`` over N states.
"""

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from airgait_common.conventions import HAMSTRING, N_MUSCLES, RECTUS_FEMORIS, paper_couples
from airgait_common.errors import ConfigError, InputError

from .allocation import allocate, allocate_batch
from .inputs import Measured, Reference
from .lead import RegulatorLead
from .muscle_fit import CONTRACTION_CLIPPED, PRESSURE_STATUS_MASK
from .saturation_gain import SaturationGain, slew_excess
from .settings import CONTROLLER_SPEC, SettingsMixin, check_fit_range, check_settings
from .settings import spec_default as _default
from .slew import SlewLimiter

CONTRACTION_SOURCES = CONTROLLER_SPEC['contraction_source'].choices
#: Rows per chunk of :meth:`CoupleControlLaw.step_batch`.
BATCH_CHUNK = 4096


@dataclasses.dataclass(frozen=True)
class LawSettings(SettingsMixin):
    """Tunable settings of the couple control law (SI units).

    Defaults and bounds are couple_controller's parameter specification
    (``airgait_control/params/couple_controller.yaml``): the paper's pure model.

    Attributes
    ----------
    base_force_n : float
        Base (antagonist) force R, N: the joint stiffness of the paper (eq. 16).
    kp_hip_nm_per_rad, kp_knee_nm_per_rad : float
        Proportional feedback gains on the joint error, N·m/rad (0 = the paper's model).
    kd_hip_nms_per_rad, kd_knee_nms_per_rad : float
        Derivative feedback gains on the joint-rate error, N·m·s/rad.
    max_feedback_nm : float
        Bound on the magnitude of each joint's feedback torque, N·m, so a bad
        measurement cannot ask for an arbitrary couple.
    use_biarticular : bool
        False runs the mono-articular pairs only (the paper's comparison).
    biarticular_share : float
        Fraction (0..1) of the feasible bi-articular help taken (see :mod:`.allocation`).
    contraction_source : str
        ``'reference'`` or ``'measured'``: the pose at which contractions are taken.
    min_pressure_pa, max_pressure_pa : float
        Regulator command range, Pa.
    regulator_tau_s : float
        Regulators' first-order time constant to compensate, s (0 = off).
    regulator_dead_time_s : float
        Regulators' dead time to compensate by previewing the reference, s (0 = off).
    loop_latency_s : float
        The control loop's own delay from sample to regulator set-point, s (transport,
        the hold of a control period, the slew limit's lag), previewed with the dead time
        (0 = off).  Mode plan takes its feed-forward this far ahead as well; mode mpc's
        regulator model counts the dead time alone, in whole control steps.
    lead_filter_s : float
        Time constant of the low-pass on the pressure rate of the lag compensation, s.
    max_slew_pa_per_s : float
        The bridge's set-point rate limit, Pa/s (0: none); :meth:`CoupleControlLaw.command`
        never asks for a faster change (:mod:`.slew`).
    saturation_min_gain : float
        Least factor on the feedback torque while the commands saturate the slew limit
        (1 = off); with ``saturation_threshold``, ``saturation_sensitivity``,
        ``saturation_filter_s`` (s), ``saturation_recovery_s`` (s) and
        ``saturation_max_hold_s`` (s) the settings of
        :class:`.saturation_gain.SaturationGain`.
    """

    base_force_n: float = _default('base_force_n')
    kp_hip_nm_per_rad: float = _default('kp_hip_nm_per_rad')
    kp_knee_nm_per_rad: float = _default('kp_knee_nm_per_rad')
    kd_hip_nms_per_rad: float = _default('kd_hip_nms_per_rad')
    kd_knee_nms_per_rad: float = _default('kd_knee_nms_per_rad')
    max_feedback_nm: float = _default('max_feedback_nm')
    use_biarticular: bool = _default('use_biarticular')
    biarticular_share: float = _default('biarticular_share')
    contraction_source: str = _default('contraction_source')
    min_pressure_pa: float = 0.0
    max_pressure_pa: float = 600000.0
    regulator_tau_s: float = _default('regulator_tau_s')
    regulator_dead_time_s: float = _default('regulator_dead_time_s')
    loop_latency_s: float = _default('loop_latency_s')
    lead_filter_s: float = _default('lead_filter_s')
    max_slew_pa_per_s: float = 0.0
    saturation_min_gain: float = _default('saturation_min_gain')
    saturation_threshold: float = _default('saturation_threshold')
    saturation_sensitivity: float = _default('saturation_sensitivity')
    saturation_filter_s: float = _default('saturation_filter_s')
    saturation_recovery_s: float = _default('saturation_recovery_s')
    saturation_max_hold_s: float = _default('saturation_max_hold_s')

    @property
    def preview_s(self) -> float:
        """How far ahead the reference is previewed, s: dead time plus loop latency."""
        return self.regulator_dead_time_s + self.loop_latency_s

    def __post_init__(self):
        """Validate every field; raise ConfigError naming the bad one."""
        # Types, ranges and choices: couple_controller's parameter specification.
        check_settings(self)


class ControlOutput(NamedTuple):
    """Everything one control step computed (muscle tuples in conventions.MUSCLES order).

    ``clamped[i]`` says the pressure of muscle ``i`` was limited to the pressure range (the
    force asked for could not be produced); ``contraction_clipped[i]`` says its contraction
    lay outside the PAM fit's contraction range and the inversion used the nearest end.
    """

    pressures: tuple
    forces: tuple
    contractions: tuple
    clamped: tuple
    c1: float
    c2: float
    tau_hip: float
    tau_knee: float
    singular: bool
    slew_limited: tuple = (False,) * N_MUSCLES
    contraction_clipped: tuple = (False,) * N_MUSCLES
    feedback_gain: float = 1.0


class CoupleControlLaw:
    """Reference motion (and measured state) to six pressures.

    Parameters
    ----------
    dynamics : airgait_control.model.dynamics.LegDynamics
        The controller's model of the leg (inverse dynamics in joint coordinates).
    geometry : airgait_control.model.geometry.LegGeometry
        Contraction and moment-arm model of the six muscles.
    fit : airgait_control.model.muscle_fit.PamFit
        PAM force surface, degree <= 2 in pressure (closed-form invertible).
    settings : LawSettings
        Tunable settings; replace them at run time with :meth:`set_settings`.
    """

    def __init__(self, dynamics, geometry, fit, settings=None):
        fit.check_invertible()
        self.dynamics = dynamics
        self.geometry = geometry
        self.fit = fit
        self.set_settings(settings or LawSettings())

    def set_settings(self, settings):
        """Swap in new (already validated) settings between two steps."""
        if not isinstance(settings, LawSettings):
            raise ConfigError(f'settings: expected LawSettings, got {type(settings).__name__}')
        check_fit_range(settings, self.fit)
        self.settings = settings
        self._use_measured = settings.contraction_source == 'measured'
        if getattr(self, 'slew', None) is None:
            self.slew = SlewLimiter(settings.max_slew_pa_per_s)
        else:
            self.slew.max_slew_pa_per_s = float(settings.max_slew_pa_per_s)
        saturation = SaturationGain(
            settings.saturation_min_gain,
            settings.saturation_threshold,
            settings.saturation_sensitivity,
            settings.saturation_filter_s,
            settings.saturation_recovery_s,
            settings.saturation_max_hold_s,
        )
        previous = getattr(self, 'saturation_gain', None)
        if previous is not None:
            # New settings between two steps: the gain goes on from where it is.
            saturation.carry_on(previous)
        self.saturation_gain = saturation
        if not hasattr(self, '_lead'):
            self._lead = RegulatorLead()
            self._feedforward_lead = RegulatorLead()
            self.reset()

    def set_phase(self, phase, period_s):
        """The reference's gait phase and period (s): a subject model's belt speed.

        Only a dynamics model with ``set_period`` (a subject on the treadmill,
        :class:`~.subject.SubjectDynamics`) uses it.
        """
        set_period = getattr(self.dynamics, 'set_period', None)
        if set_period is not None:
            set_period(period_s)

    def reset(self):
        """Forget the lag compensator's history (call when commanding resumes)."""
        self._lead.reset()
        self._feedforward_lead.reset()
        self.slew.reset()
        self.saturation_gain.reset()

    def step(
        self, reference: Reference, measured: Measured, feedback_gain: float = 1.0
    ) -> 'ControlOutput':
        """Compute one control step (scalar hot path).

        Parameters
        ----------
        reference : Reference
            Reference joint angles (rad), rates (rad/s) and accelerations (rad/s²).
        measured : Measured
            Measured joint angles (rad) and estimated rates (rad/s).
        feedback_gain : float
            Factor on the PD correction (before its bound ``max_feedback_nm``).

        Returns
        -------
        ControlOutput

        Raises
        ------
        InputError
            If any input is not finite (the caller then commands nothing).
        """
        q_hip_ref, q_knee_ref, qd_hip_ref, qd_knee_ref, qdd_hip_ref, qdd_knee_ref = reference
        q_hip, q_knee, qd_hip, qd_knee = measured
        s = self.settings
        values = (*reference, *measured)
        if not all(map(math.isfinite, values)):
            raise InputError(f'non-finite controller input: {values}')
        # Feedback on the error now (before the preview: the measurement is of now).
        fb_h = s.kp_hip_nm_per_rad * (q_hip_ref - q_hip) + s.kd_hip_nms_per_rad * (
            qd_hip_ref - qd_hip
        )
        fb_k = s.kp_knee_nm_per_rad * (q_knee_ref - q_knee) + s.kd_knee_nms_per_rad * (
            qd_knee_ref - qd_knee
        )
        if feedback_gain != 1.0:
            fb_h *= feedback_gain
            fb_k *= feedback_gain
        d = s.preview_s
        if d > 0.0:
            # Preview: what the reference will be once this command reaches the muscle.
            half_d2 = 0.5 * d * d
            q_hip_ref += d * qd_hip_ref + half_d2 * qdd_hip_ref
            q_knee_ref += d * qd_knee_ref + half_d2 * qdd_knee_ref
            qd_hip_ref += d * qdd_hip_ref
            qd_knee_ref += d * qdd_knee_ref
        tau_h, tau_k = self.dynamics.inverse_dynamics(
            q_hip_ref, q_knee_ref, qd_hip_ref, qd_knee_ref, qdd_hip_ref, qdd_knee_ref
        )
        c1, c2 = paper_couples(tau_h, tau_k)
        lim = s.max_feedback_nm
        tau_h += lim if fb_h > lim else -lim if fb_h < -lim else fb_h
        tau_k += lim if fb_k > lim else -lim if fb_k < -lim else fb_k
        if self._use_measured:
            _, kk, arm_h, arm_k = self.geometry.evaluate(q_hip, q_knee)
        else:
            _, kk, arm_h, arm_k = self.geometry.evaluate(q_hip_ref, q_knee_ref)
        alloc = allocate(
            tau_h, tau_k, arm_h, arm_k, s.base_force_n, s.biarticular_share, s.use_biarticular
        )
        forces = alloc.forces
        invert = self.fit.pressure
        p_lo, p_hi = s.min_pressure_pa, s.max_pressure_pa
        pressures = [0.0] * N_MUSCLES
        clamped = [False] * N_MUSCLES
        clipped = [False] * N_MUSCLES
        for i in range(N_MUSCLES):
            p, flag = invert(forces[i], kk[i])
            status = flag & PRESSURE_STATUS_MASK
            if p > p_hi:
                p, status = p_hi, 2
            elif p < p_lo:
                p, status = p_lo, 1
            pressures[i] = p
            clamped[i] = status != 0
            clipped[i] = (flag & CONTRACTION_CLIPPED) != 0
        if not s.use_biarticular:
            # Mono-articular mode: the bi-articular pair is vented, not "clamped".
            pressures[RECTUS_FEMORIS] = pressures[HAMSTRING] = p_lo
            clamped[RECTUS_FEMORIS] = clamped[HAMSTRING] = False
            clipped[RECTUS_FEMORIS] = clipped[HAMSTRING] = False
        return ControlOutput(
            tuple(pressures),
            forces,
            tuple(kk),
            tuple(clamped),
            c1,
            c2,
            tau_h,
            tau_k,
            alloc.singular,
            contraction_clipped=tuple(clipped),
            feedback_gain=feedback_gain,
        )

    def command(
        self,
        dt: float,
        reference: Reference,
        measured: Measured,
        *,
        schedule_gain: bool = True,
    ) -> 'ControlOutput':
        """One control step with regulator-lag compensation (stateful).

        Parameters
        ----------
        dt : float
            Time since the previous call, s (> 0).
        reference, measured
            As :meth:`step`.
        schedule_gain : bool
            Scale the feedback by :attr:`saturation_gain` and update it from this step's
            command (:mod:`.saturation_gain`).  A law that sends something else than this
            command (the predictive law, a plan) passes False on those steps: the feedback
            is then at full gain, and the gain learns nothing from a command that was not
            sent.

        Returns
        -------
        ControlOutput
            As :meth:`step`, with the compensated, clamped pressures, each within
            ``max_slew_pa_per_s * dt`` of the previous command (``slew_limited`` says
            which were held back).
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f'dt: must be > 0, got {dt!r}')
        scheduled = schedule_gain and self.saturation_gain.active
        gain = self.saturation_gain.gain if scheduled else 1.0
        out = self._compensated(dt, self.step(reference, measured, gain))
        slew = self.slew
        sent = slew.limit(out.pressures, dt)
        if scheduled:
            self._schedule(dt, reference, out.pressures)
        return out._replace(pressures=sent, slew_limited=slew.last_limited)

    def _schedule(self, dt, reference, asked):
        """Update the saturation gain from this step's asked command (Pa).

        The feed-forward alone (the law on a leg that is on its reference: no feedback),
        through its own lead, tells which part of the slew excess is the gait's: the gain
        answers only the rest (:mod:`.saturation_gain`).
        """
        s = self.settings
        still = Measured(*reference[:4])
        feedforward = self.step(reference, still).pressures
        if s.regulator_tau_s > 0.0:
            lo, hi = s.min_pressure_pa, s.max_pressure_pa
            led = self._feedforward_lead.apply(feedforward, dt, s.regulator_tau_s, s.lead_filter_s)
            feedforward = tuple(min(max(v, lo), hi) for v in led)
        total, own = slew_excess(asked, feedforward, self.slew.base_pa, self.slew.step_pa)
        self.saturation_gain.update(total, own, dt)

    def _compensated(self, dt, out):
        """``out`` with the regulator-lag lead applied (when ``regulator_tau_s`` > 0)."""
        s = self.settings
        tau = s.regulator_tau_s
        if tau <= 0.0:
            if self._lead.prev is not None:
                # Compensation switched off: forget the history, or re-enabling it later
                # would differentiate across the gap and kick the pressures.
                self._lead.reset()
                self._feedforward_lead.reset()
            return out
        led = self._lead.apply(out.pressures, dt, tau, s.lead_filter_s)
        p_lo, p_hi = s.min_pressure_pa, s.max_pressure_pa
        cmd = [0.0] * N_MUSCLES
        clamped = list(out.clamped)
        for i in range(N_MUSCLES):
            c = led[i]
            if c > p_hi:
                c, clamped[i] = p_hi, True
            elif c < p_lo:
                c, clamped[i] = p_lo, True
            cmd[i] = c
        if not s.use_biarticular:
            cmd[RECTUS_FEMORIS] = cmd[HAMSTRING] = p_lo
            clamped[RECTUS_FEMORIS] = clamped[HAMSTRING] = False
        return out._replace(pressures=tuple(cmd), clamped=tuple(clamped))

    def step_batch(self, reference, measured):
        """Vectorized twin of :meth:`step` over N states (offline sweeps).

        Parameters
        ----------
        reference : array_like, shape (N, 6)
            Columns q_hip, q_knee (rad), qd_hip, qd_knee (rad/s), qdd_hip, qdd_knee (rad/s²).
        measured : array_like, shape (N, 2) or (N, 4)
            Columns q_hip, q_knee (rad) and optionally qd_hip, qd_knee (rad/s).

        Returns
        -------
        dict of ndarray
            ``pressures``, ``forces``, ``contractions``, ``clamped``,
            ``contraction_clipped`` (N, 6);
            ``c1``, ``c2``, ``tau`` ((N, 2)), ``singular`` (N,).
        """
        ref = np.asarray(reference, dtype=float)
        meas = np.asarray(measured, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != 6:
            raise InputError(f'reference: expected shape (N, 6), got {ref.shape}')
        if meas.ndim != 2 or meas.shape[1] not in (2, 4) or meas.shape[0] != ref.shape[0]:
            raise InputError(
                f'measured: expected shape ({ref.shape[0]}, 2 or 4), got {meas.shape}'
            )
        if not (np.isfinite(ref).all() and np.isfinite(meas).all()):
            raise InputError('non-finite controller input in batch')
        if meas.shape[1] == 2:
            meas = np.hstack([meas, np.zeros_like(meas)])
        n = ref.shape[0]
        if n <= BATCH_CHUNK:
            return self._step_chunk(ref, meas)
        # Chunks keep numpy's temporaries in cache: 2-2.5x the throughput of one pass
        # over 1e5 states (make bench).
        out = None
        for i in range(0, n, BATCH_CHUNK):
            part = self._step_chunk(ref[i : i + BATCH_CHUNK], meas[i : i + BATCH_CHUNK])
            if out is None:  # the outputs, allocated once from the first chunk's
                out = {key: np.empty((n, *v.shape[1:]), dtype=v.dtype) for key, v in part.items()}
            for key, v in part.items():
                out[key][i : i + len(v)] = v
        return out

    def _step_chunk(self, ref, meas):
        """:meth:`step_batch` on validated arrays of one chunk."""
        s = self.settings
        kp = np.array([s.kp_hip_nm_per_rad, s.kp_knee_nm_per_rad])
        kd = np.array([s.kd_hip_nms_per_rad, s.kd_knee_nms_per_rad])
        # Feedback on the error now, before the preview (as in step).
        fb = kp * (ref[:, 0:2] - meas[:, 0:2]) + kd * (ref[:, 2:4] - meas[:, 2:4])
        d = s.preview_s
        if d > 0.0:
            ref = ref.copy()
            ref[:, 0:2] += d * ref[:, 2:4] + 0.5 * d * d * ref[:, 4:6]
            ref[:, 2:4] += d * ref[:, 4:6]
        tau = self.dynamics.inverse_dynamics_batch(ref[:, 0:2], ref[:, 2:4], ref[:, 4:6])
        c1 = tau[:, 0].copy()
        c2 = -tau[:, 1]
        tau = tau + np.clip(fb, -s.max_feedback_nm, s.max_feedback_nm)
        pose = meas[:, 0:2] if self._use_measured else ref[:, 0:2]
        _, kk, arm_h, arm_k = self.geometry.evaluate_batch(pose[:, 0], pose[:, 1])
        out = self.allocate_batch(tau, kk, arm_h, arm_k)
        out.update({'contractions': kk, 'c1': c1, 'c2': c2, 'tau': tau})
        return out

    def allocate_batch(self, tau, contractions, arm_hip, arm_knee):
        """Steps 3-4 of the law over N states: joint torques to clamped pressures.

        Parameters
        ----------
        tau : ndarray, shape (N, 2)
            Hip and knee torques to produce, N·m.
        contractions, arm_hip, arm_knee : ndarray, shape (N, 6)
            The muscles' contractions and moment arms (m) at the pose of each state.

        Returns
        -------
        dict of ndarray
            ``pressures``, ``forces``, ``clamped``, ``contraction_clipped`` (N, 6);
            ``singular`` (N,).
        """
        s = self.settings
        forces, singular = allocate_batch(
            tau, arm_hip, arm_knee, s.base_force_n, s.biarticular_share, s.use_biarticular
        )
        p, flag = self.fit.pressure_batch(forces, contractions)
        clamped = (flag & PRESSURE_STATUS_MASK) != 0
        clamped |= p > s.max_pressure_pa
        clamped |= p < s.min_pressure_pa
        clipped = (flag & CONTRACTION_CLIPPED) != 0
        p = np.clip(p, s.min_pressure_pa, s.max_pressure_pa)
        if not s.use_biarticular:
            p[:, [RECTUS_FEMORIS, HAMSTRING]] = s.min_pressure_pa
            clamped[:, [RECTUS_FEMORIS, HAMSTRING]] = False
            clipped[:, [RECTUS_FEMORIS, HAMSTRING]] = False
        return {
            'pressures': p,
            'forces': forces,
            'clamped': clamped,
            'contraction_clipped': clipped,
            'singular': singular,
        }
