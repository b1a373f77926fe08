"""The simulated AIRGAIT leg (the plant), ROS-free, advanced in fixed steps ``dt``.

Rigid 2-link dynamics, joint friction, end-stops, six McKibben muscles behind six
pressure regulators, and two potentiometers.

What the plant shares with the controller, and what it does not
----------------------------------------------------------------
* **Shared**: the orthosis geometry (``airgait_control.model.geometry.LegGeometry``:
  contractions and moment arms) and the rigid-body equations
  (``airgait_control.model.dynamics.LegDynamics``: ``τ = M(q) q̈ + h(q, q̇)``), both built
  from ``config/airgait_model.yaml``.  A wrong geometry or a wrong segment model therefore
  shows up as wrong motion of the leg, which is the point.
* **Plant only** (``config/sim_plant_model.yaml``): the muscles' Tondu–Lopez physics
  (:mod:`.pam`, never the controller's polynomial fit), the regulators' lag and dead time
  (:mod:`.regulator`), sensor noise / quantization / rate (:mod:`.sensors`), joint friction,
  end-stops and the mismatch factors on masses, inertias and muscle forces.

Equations of one step
---------------------
With anatomical joint angles ``q = (q_hip, q_knee)`` (``conventions``), muscle forces
``F_i = F_TL(P_i, ε_i(q))`` and moment arms ``r_ji = −∂L_i/∂q_j`` from the geometry::

    τ_j = Σ_i r_ji F_i  − c_v,j q̇_j − τ_c,j tanh(q̇_j / v_s)  + τ_stop,j  + τ_ext,j
          + τ_subject,j
    q̈   = M(q)⁻¹ (τ − h(q, q̇))

With a subject in the orthosis (:mod:`airgait_sim.subject`), the body is the subject's
segments lumped with the orthosis links (no mismatch factors: the subject is the truth),
and ``τ_subject`` is the subject's passive, reflex, effort and treadmill torques at the
state.  The reflex and effort parts are held over a step and advanced after it; they
are not part of :meth:`LegPlant.state_vector`.

End-stops are one-sided spring-dampers beyond each limit, ``k·pen + c·pen_rate``, applied
only while penetrating and clipped so that a stop pushes but never pulls.

Integration
-----------
``velocity_verlet`` (default), one force evaluation per step, reusing the one from the
end of the previous step::

    qₙ₊₁ = qₙ + dt q̇ₙ + ½ dt² q̈ₙ
    q̈ₙ₊₁ = q̈(qₙ₊₁, q̇ₙ + dt q̈ₙ, Pₙ₊₁)       (rate-dependent terms at the predicted rate)
    q̇ₙ₊₁ = q̇ₙ + ½ dt (q̈ₙ + q̈ₙ₊₁)

Second order and close to symplectic for the conservative part: the energy of the free
leg oscillates and drifts only slowly (7e-5 of the swing energy in 60 s).
``semi_implicit_euler`` (first order, one evaluation) and ``rk4`` (classical, four
evaluations with the pressures held over the step) are there for comparison.  Measured
against ``solve_ivp`` (DOP853, rtol 1e-12) at ``dt`` = 1 ms over 5 s, default leg
(``tests/sim/test_plant.py`` checks the bounds):

=====================  =================  ==============  ==============================
method                 free swing, q err  driven, q err   free swing, max |E − E0|
=====================  =================  ==============  ==============================
velocity_verlet        2.3e-4 rad         7.5e-5 rad      1.1e-4 J (of 4.46 J), 3e-4 J
                                                          after 60 s
semi_implicit_euler    2.2e-1 rad         3.0e-3 rad      1.4e-1 J
rk4                    1.4e-9 rad         6.0e-6 rad      7.7e-10 J
=====================  =================  ==============  ==============================

(free swing: released at rest from q = (0.5, 0.8) rad, no friction, stops or pressure;
driven: constant pressures, friction and stops on, from (0.1, 0.3) rad.)  Cost per plant
step (regulators and sensors included, 200 Hz commands) on the 2-core development
machine: velocity_verlet 7.5 µs, semi_implicit_euler 7.4 µs, rk4 23 µs, velocity_verlet
with hysteresis 8.6 µs.

Step order: the position update uses the accelerations at ``tₙ``; then the regulators
advance to ``tₙ₊₁``, the forces are evaluated at the new state (these are what
:meth:`LegPlant.muscle_forces` returns for the default method), and the potentiometers
sample the new state if a reading is due.
"""

import math
from collections import namedtuple

import numpy as np

from airgait_common.conventions import JOINTS, MUSCLES, N_MUSCLES
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.dynamics import LegDynamics, LegParams
from airgait_control.model.geometry import LegGeometry

from .config import SimPlantConfig, parse_sim_config
from .regulator import PressureRegulators
from .sensors import Potentiometers

__all__ = ['LegPlant', 'PlantDivergedError', 'PlantState']

PlantState = namedtuple('PlantState', ['q', 'qd', 't'])
PlantState.__doc__ = 'Plant state: ``q`` (rad), ``qd`` (rad/s) as ``(hip, knee)``; ``t`` (s).'

# Bounds on ω·dt and c·dt/m for the explicit stiff terms (stop spring, stop damping,
# smoothed Coulomb slope): the explicit schemes are stable below ~2; 0.5 keeps a margin and
# a usable accuracy for the stops.
_STABILITY_LIMIT = 0.5


class PlantDivergedError(FloatingPointError):
    """The plant state became non-finite (a bug or an unstable configuration)."""


class LegPlant:
    """The simulated leg.  Build it with :meth:`from_config`.

    Parameters
    ----------
    geometry : object
        Has ``evaluate(q_hip, q_knee) -> (lengths, contractions, arm_hip, arm_knee)``,
        each six values in ``conventions.MUSCLES`` order (m, -, m, m).
    dynamics : airgait_control.model.dynamics.LegDynamics
        Uses ``forward_dynamics(q, qd, tau) -> qdd`` (``τ = M q̈ + h`` in joint
        coordinates), ``mass_matrix`` (kg·m²) and ``kinetic_energy`` /
        ``potential_energy`` (J).  It is the plant's own (mismatched) body, not the
        controller's instance.
    sim : SimPlantConfig
        Parsed ``sim_plant_model.yaml``; its muscles are nominal, the mismatch force
        factor is applied here.
    seed : int, optional
        Seed of the sensor noise; default ``sim.seed``.
    subject : airgait_sim.subject.Subject, optional
        A person in the orthosis: external joint torques (``dynamics`` should then be
        built from :meth:`Subject.leg_params`).
    """

    def __init__(self, geometry, dynamics, sim, seed=None, subject=None):
        if not isinstance(sim, SimPlantConfig):
            raise InputError('LegPlant: sim must be a SimPlantConfig (see config.py)')
        self.geometry = geometry
        self.dynamics = dynamics
        self.config = sim
        self.dt = sim.dt_s
        self.method = sim.method
        _, _, force_factor = sim.mismatch.factors
        self.muscles = tuple(m.scaled(force_factor) for m in sim.muscles)

        # Hot-path constants, unpacked once into flat tuples of floats.
        self._evaluate = geometry.evaluate
        self._mass_matrix = dynamics.mass_matrix
        self._forward = dynamics.forward_dynamics
        self._mus = tuple(
            (m.area_m2 * m.force_factor, m.a, m.b, m.tondu_k, m.max_contraction)
            for m in self.muscles
        )
        self._hyst = tuple(m.hysteresis_fraction for m in self.muscles)
        self._hyst_scale = tuple(m.hysteresis_rate_scale_per_s for m in self.muscles)
        self._use_hyst = any(h > 0.0 for h in self._hyst)
        fh, fk = sim.friction
        self._fric = (
            fh.viscous_nm_s_per_rad,
            fh.coulomb_nm,
            fk.viscous_nm_s_per_rad,
            fk.coulomb_nm,
            1.0 / sim.friction_velocity_scale_rad_s,
        )
        sh, sk = sim.end_stops
        self._stops_on = sim.end_stops_enabled
        self._stops = (
            sh.min_rad,
            sh.max_rad,
            sh.stiffness_nm_per_rad,
            sh.damping_nm_s_per_rad,
            sk.min_rad,
            sk.max_rad,
            sk.stiffness_nm_per_rad,
            sk.damping_nm_s_per_rad,
        )
        self._vmax = sim.max_speed_rad_s

        # Rest lengths (m) from the geometry (for ε̇ = −L̇ / l_m); L = l_m (1 − ε) at any
        # pose gives them for a geometry object that does not list its muscles.
        if hasattr(geometry, 'muscles'):
            self.rest_lengths_m = tuple(float(m.rest_length_m) for m in geometry.muscles)
        else:
            lengths, eps, _, _ = geometry.evaluate(0.0, 0.0)
            self.rest_lengths_m = tuple(
                float(L) / (1.0 - float(e)) for L, e in zip(lengths, eps, strict=True)
            )
        self._inv_rest = tuple(1.0 / r for r in self.rest_lengths_m)
        self._check_stability()

        reg = sim.regulators
        self.regulators = PressureRegulators(
            N_MUSCLES,
            reg.tau_s,
            reg.dead_time_s,
            self.dt,
            reg.p_min_pa,
            reg.p_max_pa,
            reg.initial_pa,
        )
        self.seed = sim.seed if seed is None else int(seed)
        self._rng = np.random.default_rng(self.seed)
        sen = sim.sensors
        self.sensors = Potentiometers(
            sen.noise_rad, sen.adc_bits, sen.ranges_rad, sen.rate_hz, self._rng
        )
        self._tau_ext = (0.0, 0.0)
        self.subject = subject
        self._subject_torques = subject.torques if subject is not None else None
        if subject is not None:
            self._check_contact_stability()
        self.guard_events = 0
        self.reset()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, model_cfg, sim_cfg, seed=None, subject=None):
        """Build the plant from ``airgait_model.yaml`` and ``sim_plant_model.yaml`` mappings.

        Parameters
        ----------
        model_cfg : Mapping
            Parsed ``config/airgait_model.yaml`` (the controller's model: ``leg``,
            ``orthosis``, ``muscles`` geometry, ``joint_limits``).  The masses and
            inertias of the lumped (human + orthosis) segments are multiplied by the
            mismatch factors of ``sim_cfg`` for the plant's body; the geometry is used
            as is.
        sim_cfg : Mapping or SimPlantConfig
            Parsed ``config/sim_plant_model.yaml``.
        seed : int, optional
            Sensor-noise seed (default: ``seed`` of ``sim_cfg``).
        subject : airgait_sim.subject.SubjectConfig, optional
            A person in the orthosis: the body is then the subject's segments with the
            orthosis links of ``model_cfg`` (mass and inertia mismatch factors unused).

        Raises
        ------
        ConfigError
            Naming the key path of a bad value in either file.
        """
        sim = sim_cfg if isinstance(sim_cfg, SimPlantConfig) else parse_sim_config(sim_cfg)
        geometry = LegGeometry.from_dict(model_cfg)
        if subject is not None:
            import dataclasses

            from airgait_sim.subject import Subject

            person = Subject(subject, model_cfg, sim.dt_s)
            dynamics = LegDynamics(person.leg_params())
            # A light subject has less inertia behind the stops than the default leg: the
            # stops' damping is lowered to what the fixed step integrates (reported in
            # describe()), since the stops are not what the subject runs measure.
            adjusted = []
            for _ in range(8):
                try:
                    plant = cls(geometry, dynamics, sim, seed=seed, subject=person)
                except ConfigError as exc:
                    if 'damping_nm_s_per_rad: too high' not in str(exc):
                        raise
                    stops = tuple(
                        dataclasses.replace(st, damping_nm_s_per_rad=0.7 * st.damping_nm_s_per_rad)
                        for st in sim.end_stops
                    )
                    sim = dataclasses.replace(sim, end_stops=stops)
                    adjusted = [st.damping_nm_s_per_rad for st in stops]
                    continue
                plant.stop_damping_adjusted_nm_s_per_rad = adjusted or None
                return plant
            raise ConfigError('end_stops: no integrable damping for this subject')
        mass_f, inertia_f, _ = sim.mismatch.factors
        params = LegParams.from_dict(model_cfg)
        if (mass_f, inertia_f) != (1.0, 1.0):
            params = params.scaled(mass_factor=mass_f, inertia_factor=inertia_f)
        dynamics = LegDynamics(params)
        return cls(geometry, dynamics, sim, seed=seed)

    def _check_stability(self):
        """Refuse stop / friction parameters the fixed step cannot integrate stably.

        The stiffest explicit terms act on one joint coordinate each, so the relevant
        mobility is ``(M⁻¹)_jj``, taken at its largest over the joint ranges.
        """
        sh, sk = self.config.end_stops
        mob = [0.0, 0.0]
        for qh in np.linspace(sh.min_rad - 0.1, sh.max_rad + 0.1, 7):
            for qk in np.linspace(sk.min_rad - 0.1, sk.max_rad + 0.1, 7):
                m11, m12, m22 = self._mass_matrix(float(qh), float(qk))
                det = m11 * m22 - m12 * m12
                if not (math.isfinite(det) and det > 0.0):
                    raise ConfigError(
                        'leg: the mass matrix is not positive definite at '
                        f'q = ({qh:.3f}, {qk:.3f}) rad'
                    )
                mob[0] = max(mob[0], m22 / det)
                mob[1] = max(mob[1], m11 / det)
        dt = self.dt
        v_s = self.config.friction_velocity_scale_rad_s
        for j, name in enumerate(JOINTS):
            stop = self.config.end_stops[j]
            fr = self.config.friction[j]
            if self.config.end_stops_enabled:
                if dt * math.sqrt(stop.stiffness_nm_per_rad * mob[j]) > _STABILITY_LIMIT:
                    raise ConfigError(
                        f'end_stops.{name}.stiffness_nm_per_rad: too stiff for '
                        f'integration.dt_s = {dt} s (omega*dt > '
                        f'{_STABILITY_LIMIT})'
                    )
                if dt * stop.damping_nm_s_per_rad * mob[j] > _STABILITY_LIMIT:
                    raise ConfigError(
                        f'end_stops.{name}.damping_nm_s_per_rad: too high for '
                        f'integration.dt_s = {dt} s'
                    )
            slope = fr.viscous_nm_s_per_rad + fr.coulomb_nm / v_s
            if dt * slope * mob[j] > _STABILITY_LIMIT:
                raise ConfigError(
                    f'friction.{name}: coulomb_nm / velocity_scale_rad_s + '
                    f'viscous is too steep for integration.dt_s = {dt} s'
                )

    def _check_contact_stability(self):
        """Refuse a treadmill contact the fixed step cannot integrate stably.

        The ankle's mobility is the largest eigenvalue of ``J M⁻¹ Jᵀ`` over the stance
        poses of the joint range.
        """
        from airgait_control.model.subject import ankle_point

        k, c, slope = self.subject.stiffest()
        if k == 0.0:
            return
        thigh, shank = self.subject.segments
        mob = 0.0
        for qh in np.linspace(-0.35, 0.45, 9):
            for qk in np.linspace(0.0, 0.6, 7):
                m11, m12, m22 = self._mass_matrix(float(qh), float(qk))
                minv = np.linalg.inv(np.array([[m11, m12], [m12, m22]]))
                jac = np.array(
                    ankle_point(float(qh), float(qk), thigh.length_m, shank.length_m)[2]
                )
                mob = max(mob, float(np.linalg.eigvalsh(jac @ minv @ jac.T).max()))
        dt = self.dt
        for name, value in (
            ('stiffness_n_per_m', dt * math.sqrt(k * mob)),
            ('damping_n_s_per_m', dt * c * mob),
            ('friction_coefficient / slip_velocity_m_s', dt * slope * mob),
        ):
            if value > _STABILITY_LIMIT:
                raise ConfigError(
                    f'treadmill.{name}: too stiff for integration.dt_s = {dt} s '
                    f'({value:.2f} > {_STABILITY_LIMIT})'
                )

    # ------------------------------------------------------------------ inputs
    def set_pressure_command(self, pressures_pa):
        """Command the six regulators (Pa, ``conventions.MUSCLES`` order).

        Values are clipped to the regulator range; a non-finite value is ignored on its
        channel (the regulator keeps its previous set-point).

        Raises
        ------
        InputError
            If there are not six values.
        """
        self.regulators.set_command(pressures_pa)

    def set_external_torque(self, tau_hip_nm=0.0, tau_knee_nm=0.0):
        """Apply a constant external joint torque (N·m, flexion positive) until changed."""
        if not (math.isfinite(tau_hip_nm) and math.isfinite(tau_knee_nm)):
            raise InputError('set_external_torque: torques must be finite')
        self._tau_ext = (float(tau_hip_nm), float(tau_knee_nm))
        self._acc = None  # the cached acceleration used the old torque

    def reset(self, q0=(0.0, 0.0), qd0=(0.0, 0.0), pressures_pa=None, seed=None):
        """Restart at time 0 from angles ``q0`` (rad) and rates ``qd0`` (rad/s).

        Parameters
        ----------
        q0, qd0 : sequence of 2 floats
            Initial joint angles (rad) and rates (rad/s), ``(hip, knee)``.
        pressures_pa : float or sequence of 6 floats, optional
            Regulator outputs, held commands and dead-time buffer (Pa), as if settled;
            default the configured initial pressure.
        seed : int, optional
            Re-seed the sensor noise (default: continue the current stream).
        """
        vals = [float(v) for v in (*q0, *qd0)]
        if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
            raise InputError(f'reset: need finite q0 and qd0 of 2 values, got {q0!r}, {qd0!r}')
        self._qh, self._qk, self._vh, self._vk = vals
        self._n = 0
        self.t = 0.0
        self.regulators.reset(
            self.config.regulators.initial_pa if pressures_pa is None else pressures_pa
        )
        self._p = list(self.regulators.pressures())
        if seed is not None:
            self.seed = int(seed)
            self._rng = np.random.default_rng(self.seed)
            self.sensors.reseed(self._rng)
        self._acc = None
        if self.subject is not None:
            self.subject.reset()
        self._accel(self._qh, self._qk, self._vh, self._vk, self._p)
        self._forces = self._last_f
        self._contractions = self._last_e
        self.guard_events = 0
        self.sensors.reset(0.0, (self._qh, self._qk))

    # ------------------------------------------------------------------ physics
    def _accel(self, qh, qk, vh, vk, p):
        """Joint accelerations (rad/s²) at a state under pressures ``p`` (Pa).

        Also stores the muscle forces (N) and contractions in ``self._last_f`` /
        ``self._last_e`` for the caller.
        """
        _, eps, rh, rk = self._evaluate(qh, qk)
        th = self._tau_ext[0]
        tk = self._tau_ext[1]
        if self._subject_torques is not None:
            sh, sk = self._subject_torques(qh, qk, vh, vk)
            th += sh
            tk += sk
        forces = [0.0] * 6
        use_hyst = self._use_hyst
        i = 0
        for c, a, b, k, emax in self._mus:
            e = eps[i]
            pi = p[i]
            if e >= 0.0 and pi > 0.0 and e < emax:  # slack below 0, no push past emax
                u = 1.0 - k * e
                f = c * pi * (a * u * u - b)
                if use_hyst and self._hyst[i] > 0.0:
                    # ε̇ = −L̇ / l_m = (r_h q̇_h + r_k q̇_k) / l_m, since r = −∂L/∂q.
                    rate = (rh[i] * vh + rk[i] * vk) * self._inv_rest[i]
                    f *= 1.0 - self._hyst[i] * math.tanh(rate / self._hyst_scale[i])
                if f > 0.0:
                    forces[i] = f
                    th += rh[i] * f
                    tk += rk[i] * f
            i += 1
        cvh, cch, cvk, cck, inv_vs = self._fric
        th -= cvh * vh + cch * math.tanh(vh * inv_vs)
        tk -= cvk * vk + cck * math.tanh(vk * inv_vs)
        if self._stops_on:
            lo_h, hi_h, kh, dh, lo_k, hi_k, kk, dk = self._stops
            if qh < lo_h:
                s = kh * (lo_h - qh) - dh * vh
                if s > 0.0:
                    th += s
            elif qh > hi_h:
                s = kh * (qh - hi_h) + dh * vh
                if s > 0.0:
                    th -= s
            if qk < lo_k:
                s = kk * (lo_k - qk) - dk * vk
                if s > 0.0:
                    tk += s
            elif qk > hi_k:
                s = kk * (qk - hi_k) + dk * vk
                if s > 0.0:
                    tk -= s
        self._last_f = forces
        self._last_e = eps
        try:
            return self._forward((qh, qk), (vh, vk), (th, tk))
        except InputError as exc:
            raise PlantDivergedError(
                f'plant dynamics failed at t = {self.t:.4f} s, '
                f'q = ({qh}, {qk}), qd = ({vh}, {vk}), '
                f'tau = ({th}, {tk}): {exc}'
            ) from exc

    def step(self):
        """Advance the plant by one ``dt``.

        Raises
        ------
        PlantDivergedError
            If the state became non-finite (never expected; guards against silent NaN).
        """
        qh, qk, vh, vk = self._qh, self._qk, self._vh, self._vk
        dt = self.dt
        method = self.method
        if method == 'velocity_verlet':
            acc = self._acc
            if acc is None:  # after reset / a new external torque
                acc = self._accel(qh, qk, vh, vk, self._p)
            ah, ak = acc
            half_dt2 = 0.5 * dt * dt
            qh += dt * vh + half_dt2 * ah
            qk += dt * vk + half_dt2 * ak
            # Forces at t_{n+1} use the regulator outputs at t_{n+1} (trapezoidal in time)
            # and the predicted rate for the rate-dependent terms (friction, Coriolis).
            p = self._p = self.regulators.step()
            bh, bk = self._acc = self._accel(qh, qk, vh + dt * ah, vk + dt * ak, p)
            half_dt = 0.5 * dt
            vh += half_dt * (ah + bh)
            vk += half_dt * (ak + bk)
        elif method == 'semi_implicit_euler':
            ah, ak = self._accel(qh, qk, vh, vk, self._p)
            vh += dt * ah
            vk += dt * ak
            qh += dt * vh
            qk += dt * vk
            self._p = self.regulators.step()
        else:
            qh, qk, vh, vk = self._rk4(qh, qk, vh, vk, self._p, dt)
            self._p = self.regulators.step()
        vmax = self._vmax
        if vh > vmax or vh < -vmax or vk > vmax or vk < -vmax:
            vh, vk = self._clip_speed(vh, vk)
        if not (
            math.isfinite(qh) and math.isfinite(qk) and math.isfinite(vh) and math.isfinite(vk)
        ):
            self._acc = None
            raise PlantDivergedError(
                f'plant state non-finite at t = {self.t:.4f} s: '
                f'q = ({qh}, {qk}), qd = ({vh}, {vk})'
            )
        self._forces = self._last_f
        self._contractions = self._last_e
        self._qh, self._qk, self._vh, self._vk = qh, qk, vh, vk
        if self.subject is not None:
            self.subject.advance(vh, vk)
        self._n += 1
        # t from the step count, so a long run does not accumulate rounding.
        self.t = t = self._n * dt
        self.sensors.update(t, (qh, qk))

    def _rk4(self, qh, qk, vh, vk, p, dt):
        a1h, a1k = self._accel(qh, qk, vh, vk, p)
        f1, e1 = self._last_f, self._last_e
        h = 0.5 * dt
        v2h, v2k = vh + h * a1h, vk + h * a1k
        a2h, a2k = self._accel(qh + h * vh, qk + h * vk, v2h, v2k, p)
        v3h, v3k = vh + h * a2h, vk + h * a2k
        a3h, a3k = self._accel(qh + h * v2h, qk + h * v2k, v3h, v3k, p)
        v4h, v4k = vh + dt * a3h, vk + dt * a3k
        a4h, a4k = self._accel(qh + dt * v3h, qk + dt * v3k, v4h, v4k, p)
        s = dt / 6.0
        qh += s * (vh + 2.0 * v2h + 2.0 * v3h + v4h)
        qk += s * (vk + 2.0 * v2k + 2.0 * v3k + v4k)
        vh += s * (a1h + 2.0 * a2h + 2.0 * a3h + a4h)
        vk += s * (a1k + 2.0 * a2k + 2.0 * a3k + a4k)
        # Report the forces at the start of the step, as the Euler path does.
        self._last_f, self._last_e = f1, e1
        return qh, qk, vh, vk

    def _clip_speed(self, vh, vk):
        # A guard, not physics: a real leg never gets near max_speed_rad_s; if something
        # does, clipping keeps the run finite and guard_events reports it.
        vmax = self._vmax
        self.guard_events += 1
        self._acc = None
        return max(-vmax, min(vmax, vh)), max(-vmax, min(vmax, vk))

    def run(self, n_steps):
        """Advance ``n_steps`` steps with the current command."""
        step = self.step
        for _ in range(int(n_steps)):
            step()

    def state_vector(self, steps_per_command):
        """The full state as one vector (for planning and linearization).

        ``(q_hip, q_knee, qd_hip, qd_knee, six pressures, the commands in the dead time
        oldest first)`` in rad, rad/s and Pa, for a controller commanding every
        ``steps_per_command`` plant steps (``airgait_control.model.planned_law.STATE_LAYOUT``).
        """
        regs = self.regulators
        return np.array(
            [
                self._qh,
                self._qk,
                self._vh,
                self._vk,
                *regs.pressures(),
                *(v for c in regs.pending(steps_per_command) for v in c),
            ]
        )

    def set_state_vector(self, x, steps_per_command):
        """Put the plant in the state ``x`` of :meth:`state_vector` (time and noise kept).

        The integrator's cached acceleration is recomputed from ``x`` (velocity Verlet
        caches it with a predicted rate, so a restored plant differs from the original by
        O(dt²) per step; two plants restored to the same ``x`` agree exactly).
        """
        x = np.asarray(x, dtype=float)
        n_pending = self.regulators.delay_steps // int(steps_per_command)
        if x.shape != (10 + N_MUSCLES * n_pending,) or not np.isfinite(x).all():
            raise InputError(
                f'set_state_vector: expected {10 + N_MUSCLES * n_pending} '
                f'finite values, got shape {x.shape}'
            )
        self._qh, self._qk, self._vh, self._vk = (float(v) for v in x[:4])
        self.regulators.restore(x[4:10], x[10:].reshape(n_pending, N_MUSCLES), steps_per_command)
        self._p = list(self.regulators.pressures())
        self._acc = None

    # ------------------------------------------------------------------ outputs
    @property
    def state(self):
        """True state :class:`PlantState` (rad, rad/s, s)."""
        return PlantState((self._qh, self._qk), (self._vh, self._vk), self.t)

    @property
    def steps(self):
        """Number of steps since the last reset."""
        return self._n

    def pressures(self):
        """Actual muscle pressures after the regulators (Pa), ``MUSCLES`` order."""
        return tuple(self._p)

    def pressure_command(self):
        """The regulators' held (clipped) set-points (Pa), ``MUSCLES`` order."""
        return self.regulators.command

    def muscle_forces(self):
        """Muscle forces (N), ``MUSCLES`` order, as last evaluated.

        For ``velocity_verlet`` these are the forces at the current state and pressures;
        for the other methods, those at the start of the last step.
        """
        return tuple(self._forces)

    def contractions(self):
        """Muscle contractions (dimensionless) where :meth:`muscle_forces` was evaluated."""
        return tuple(self._contractions)

    def measured_angles(self):
        """Last potentiometer reading ``(hip, knee)`` (rad): noisy, quantized, held."""
        return self.sensors.read()

    @property
    def measurement_stamp(self):
        """Plant time (s) of the reading returned by :meth:`measured_angles`."""
        return self.sensors.stamp_s

    def energy(self):
        """``(kinetic, potential)`` energy of the plant's body (J), via its dynamics."""
        qh, qk, vh, vk = self._qh, self._qk, self._vh, self._vk
        return (
            self.dynamics.kinetic_energy(qh, qk, vh, vk),
            self.dynamics.potential_energy(qh, qk),
        )

    def describe(self):
        """Return a short mapping of what the plant runs with (for logs and reports)."""
        mass_f, inertia_f, force_f = self.config.mismatch.factors
        return {
            'dt_s': self.dt,
            'method': self.method,
            'seed': self.seed,
            'stop_damping_adjusted_nm_s_per_rad': getattr(
                self, 'stop_damping_adjusted_nm_s_per_rad', None
            ),
            'mismatch': {
                'mass_factor': mass_f,
                'inertia_factor': inertia_f,
                'muscle_force_factor': force_f,
            },
            'muscles': {name: m.to_dict() for name, m in zip(MUSCLES, self.muscles, strict=True)},
            'rest_lengths_m': dict(zip(MUSCLES, self.rest_lengths_m, strict=True)),
        }
