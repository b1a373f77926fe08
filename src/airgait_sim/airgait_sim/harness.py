"""Offline lockstep harness: gait reference, controller and plant in one process (ROS-free).

The same classes the nodes wrap, stepped together deterministically for a seed: the
gait generator and the control law at the control rate, the plant at its own fixed
step in between, the controller seeing only the potentiometer readings (noise,
quantization) and its own rate estimate, just as couple_controller sees joint_states.
Tests, sweeps and experiments use it; the live graph must agree with it.
"""

import collections
import dataclasses
import math
import os

import numpy as np

from airgait_common.config_files import config_dir as shipped_config_dir
from airgait_common.config_files import read_yaml
from airgait_common.param_spec import node_parameters
from airgait_common.safety import SampleTime
from airgait_control.model.estimation import VelocityEstimator
from airgait_control.model.gait import GaitGenerator
from airgait_control.model.inputs import Measured, Reference
from airgait_control.model.metrics import tracking_metrics
from airgait_control.model.params import load_model

TRACE_COLUMNS = (
    't_s',
    'ref_hip_rad',
    'ref_knee_rad',
    'meas_hip_rad',
    'meas_knee_rad',
    'true_hip_rad',
    'true_knee_rad',
    'tau_hip_nm',
    'tau_knee_nm',
    'p0_pa',
    'p1_pa',
    'p2_pa',
    'p3_pa',
    'p4_pa',
    'p5_pa',
    'n_clamped',
    'n_contraction_clipped',
    'n_slew_limited',
)


@dataclasses.dataclass
class Trace:
    """A closed-loop run, one row per control step (see :data:`TRACE_COLUMNS`)."""

    data: np.ndarray
    period_s: float
    ramp_s: float
    control_rate_hz: float
    loop: dict = dataclasses.field(default_factory=dict)

    @property
    def t(self):
        """Control-step times, s."""
        return self.data[:, 0]

    def column(self, name):
        """One column by name."""
        return self.data[:, TRACE_COLUMNS.index(name)]

    def metrics(self, settle_cycles=1.0, use_true=False):
        """Tracking metrics after the ramp and ``settle_cycles`` gait cycles.

        Parameters
        ----------
        settle_cycles : float
            Cycles after the start ramp left out as transient.
        use_true : bool
            Measure the plant's true angles instead of the potentiometer readings.
        """
        t = self.t
        keep = t >= t[0] + self.ramp_s + settle_cycles * self.period_s
        cols = (5, 6) if use_true else (3, 4)
        m = tracking_metrics(
            t[keep], self.data[keep][:, 1:3], self.data[keep][:, cols], period_s=self.period_s
        )
        p = self.data[keep][:, 9:15]
        m.update(
            {
                'period_s': self.period_s,
                'peak_pressure_pa': float(p.max()),
                'rms_pressure_pa': float(math.sqrt(float(np.mean(p**2)))),
                'clamped_step_share': float(np.mean(self.data[keep][:, 15] > 0)),
                'clipped_step_share': float(np.mean(self.data[keep][:, 16] > 0)),
                # Steps at which the controller held a command back at the slew limit.
                'slew_limited_share': float(np.mean(self.data[keep][:, 17] > 0)),
                'control_steps': int(keep.sum()),
            }
        )
        for key in ('watchdog_trips', 'estop', 'stalls', 'control_steps_skipped'):
            if key in self.loop:
                m[key] = self.loop[key]
        return m


def build(
    config_dir,
    *,
    seed=None,
    law_overrides=None,
    mismatch=True,
    q0=(0.0, 0.0),
    sim_overrides=None,
    subject=None,
    model_path=None,
):
    """The shipped controller and plant, as the live graph would run them.

    Parameters
    ----------
    config_dir : str
        Folder with ``airgait_model.yaml``, ``sim_plant_model.yaml`` and the node YAMLs.
    seed : int, optional
        Sensor-noise seed of the plant (default: the sim config's).
    law_overrides : dict, optional
        couple_controller parameters replacing those of ``couple_controller.yaml``
        (``mode`` picks the law), and safety fields (``max_slew_pa_per_s``...) replacing
        those of ``safety.yaml`` for an offline study.
    mismatch : bool
        Keep the sim config's model-mismatch factors (False: exact body model).
    q0 : tuple of float
        Initial joint angles, rad.
    sim_overrides : dict, optional
        ``mismatch`` factors (``mass_factor``, ``inertia_factor``,
        ``muscle_force_factor``), ``hysteresis_fraction`` (every muscle) and
        ``end_stop_damping_factor`` (scales both stops' damping: a lighter leg needs
        less for the 1 ms step to stay stable) replacing the sim config's.
    subject : airgait_sim.subject.SubjectConfig, optional
        A person in the orthosis (the plant's body and external torques); the orthosis
        links, geometry and muscles stay those of ``config_dir``.
    model_path : str, optional
        The controller's model YAML (default ``config_dir/airgait_model.yaml``), e.g.
        one written by ``airgait subject`` or ``airgait identify``.

    Returns
    -------
    (law, LegPlant, dict)
        The law of the parameters' ``mode`` (:func:`airgait_control.model.factory.
        build_controller`, as couple_controller builds it), the reset plant, and every
        controller parameter used with the safety limits.
    """
    from airgait_common.safety_config import load_safety_config
    from airgait_control.model.factory import build_controller
    from airgait_control.model.settings import SAFETY_FIELDS
    from airgait_sim.plant.leg import LegPlant

    model = load_model(model_path or os.path.join(config_dir, 'airgait_model.yaml'))
    params = node_parameters(config_dir, 'couple_controller')
    over = dict(law_overrides or {})
    limits = {k: over.pop(k) for k in SAFETY_FIELDS if k in over}
    params.update(over)
    mode = params['mode']
    # As couple_controller does: the pressure range and slew limit are the bridge's.
    ctl = build_controller(
        params,
        model=model,
        modes=(mode,) if mode != 'couple' else (),
        safety=load_safety_config(os.path.join(config_dir, 'safety.yaml')),
        limits=limits,
    )
    law = ctl.law(mode)
    params = {**ctl.params, **ctl.limits}
    sim_cfg = read_yaml(os.path.join(config_dir, 'sim_plant_model.yaml'))
    if not mismatch:
        sim_cfg = dict(sim_cfg, mismatch=dict(sim_cfg.get('mismatch', {}), enabled=False))
    over = dict(sim_overrides or {})
    hysteresis = over.pop('hysteresis_fraction', None)
    damping = over.pop('end_stop_damping_factor', None)
    if over:
        sim_cfg = dict(sim_cfg, mismatch=dict(sim_cfg.get('mismatch', {}), **over))
    if hysteresis is not None:
        sim_cfg = dict(
            sim_cfg,
            muscles={
                name: dict(m, hysteresis_fraction=float(hysteresis))
                for name, m in sim_cfg['muscles'].items()
            },
        )
    if damping is not None:
        stops = dict(sim_cfg['end_stops'])
        for joint in ('hip', 'knee'):
            stops[joint] = dict(
                stops[joint],
                damping_nm_s_per_rad=float(damping) * stops[joint]['damping_nm_s_per_rad'],
            )
        sim_cfg = dict(sim_cfg, end_stops=stops)
    plant_cfg = model.raw
    if subject is not None:
        from airgait_sim.subject.model import plant_model

        plant_cfg = plant_model(
            load_model(os.path.join(config_dir, 'airgait_model.yaml')).raw, subject
        )
    plant = LegPlant.from_config(plant_cfg, sim_cfg, seed=seed, subject=subject)
    plant.reset(q0=q0)
    return law, plant, params


def shipped_engage_blend(config_dir=None):
    """The engage blend of ``config_dir``'s couple_controller.yaml (default: shipped)."""
    from airgait_control.model.engage import EngageBlend

    params = node_parameters(config_dir or shipped_config_dir(), 'couple_controller')
    return EngageBlend(params['engage_rate_rad_per_s'])


def shipped_safety_layer(config_dir=None, update_rate_hz=None):
    """The bridge's safety layer from ``config_dir``'s safety.yaml and hw_calibration.yaml."""
    from airgait_common.calibration import Calibration
    from airgait_common.safety_config import load_safety_config, simulated_safety_layer

    folder = config_dir or shipped_config_dir()
    safety = load_safety_config(os.path.join(folder, 'safety.yaml'))
    calibration = Calibration.load(os.path.join(folder, 'hw_calibration.yaml'))
    return simulated_safety_layer(safety, calibration, update_rate_hz)


def _stall_windows(stalls):
    """Validated, sorted ``(start_s, end_s)`` windows."""
    windows = []
    for window in stalls:
        start, end = (float(v) for v in window)
        if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end):
            raise ValueError(
                f'stalls: expected (start_s, end_s) with 0 <= start < end, got {window!r}'
            )
        windows.append((start, end))
    return sorted(windows)


def run_closed_loop(
    law,
    plant,
    duration_s,
    *,
    period_s=2.0,
    ramp_time_s=None,
    control_rate_hz=200.0,
    velocity_cutoff_hz=20.0,
    gait=None,
    on_step=None,
    safety='shipped',
    timing='shipped',
    timing_seed=None,
    engage='shipped',
    engage_after_s=0.0,
    stalls=None,
):
    """Walk the plant under the control law for ``duration_s`` and return the :class:`Trace`.

    The loop is the live graph's: the controller's commands pass the bridge's safety layer
    (clamp, slew limit, watchdog, interlocks), which updates the plant's set-points every
    plant step (1 kHz, the bridge's I/O rate), and each command reaches it after the
    live graph's sample-to-command delay, with the live period jitter and stalls.

    Parameters
    ----------
    law : object
        Has ``command(dt, Reference, Measured) -> ControlOutput`` (or ``None``
        to send nothing this step) like
        :class:`airgait_control.model.couple_law.CoupleControlLaw`, and optionally
        ``set_phase(phase, period_s)``, called with each reference sample first.
    plant : airgait_sim.plant.leg.LegPlant
        Reset by the caller (pose, seed); its ``dt`` must divide the control period.
    duration_s : float
        Simulated time, s.
    period_s : float
        Gait cycle period, s.
    ramp_time_s : float, optional
        Start ramp of the gait generator, s (default one period).
    control_rate_hz : float
        Controller rate, Hz.
    velocity_cutoff_hz : float
        Cut-off of the controller's joint-rate estimate, Hz.
    gait : GaitGenerator, optional
        A prepared generator (otherwise a default one is built).
    on_step : callable, optional
        ``on_step(k, t, gait, law)`` before each control step (e.g. to change the period).
    safety : SafetyLayer, 'shipped' or None
        The safety layer between controller and plant: ``'shipped'`` builds the bridge's
        from the shipped safety.yaml; ``None`` runs the ideal loop without one (for
        comparisons only: no figure of the orthosis comes from it).
    timing : TimingProfile, 'shipped' or None
        The live graph's timing: ``'shipped'`` loads ``config/live_timing.yaml``;
        ``None`` is the lockstep loop (a command acts from the next plant step).
    timing_seed : int, optional
        Seed of the timing draws (default: 0).
    engage : EngageBlend, 'shipped' or None
        How the law engages (:mod:`airgait_control.model.engage`), as couple_controller
        does: ``'shipped'`` fades the error out at the shipped ``engage_rate_rad_per_s``;
        ``None`` engages with a step.
    engage_after_s : float
        The law commands nothing before this time (s, ≥ 0) and is reset when it begins,
        as on the live graph, where the controller waits for its first ``joint_states``
        while ``gait_reference`` already ramps (0.5-1.5 s on this machine).
    stalls : sequence of (float, float), optional
        Windows ``(start_s, end_s)`` of walk time over which the controller neither
        samples nor commands, in place of the ones ``timing`` draws (a stall on purpose).
    """
    from airgait_sim.timing import TimingProfile, load_timing_profile

    ctrl_dt = 1.0 / control_rate_hz
    n_sub = int(round(ctrl_dt / plant.dt))
    if n_sub < 1 or abs(n_sub * plant.dt - ctrl_dt) > 1e-9:
        raise ValueError(f'plant dt {plant.dt} s does not divide the control period {ctrl_dt} s')
    if isinstance(safety, str):
        if safety != 'shipped':
            raise ValueError(f"safety: 'shipped', None or a SafetyLayer, got {safety!r}")
        safety = shipped_safety_layer(update_rate_hz=1.0 / plant.dt)
    if isinstance(timing, str):
        if timing != 'shipped':
            raise ValueError(f"timing: 'shipped', None or a TimingProfile, got {timing!r}")
        timing = load_timing_profile()
    timing = timing or TimingProfile.ideal()
    draws = timing.sampler(0 if timing_seed is None else timing_seed)
    stalls = draws.stalls(duration_s) if stalls is None else _stall_windows(stalls)
    ramp = period_s if ramp_time_s is None else ramp_time_s
    if gait is None:
        gait = GaitGenerator(period_s=period_s, ramp_time_s=ramp, start_pose=tuple(plant.state.q))
    estimator = VelocityEstimator(velocity_cutoff_hz)
    law.reset()
    if isinstance(engage, str):
        if engage != 'shipped':
            raise ValueError(f"engage: 'shipped', None or an EngageBlend, got {engage!r}")
        engage = shipped_engage_blend()
    engage_after_s = float(engage_after_s)
    if not (math.isfinite(engage_after_s) and engage_after_s >= 0.0):
        raise ValueError(f'engage_after_s: must be finite and >= 0, got {engage_after_s!r}')
    engaged = False
    t_last_cmd = None
    n_steps = int(round(duration_s / ctrl_dt))
    n_ticks = n_steps * n_sub
    rows = np.full((n_steps, len(TRACE_COLUMNS)), np.nan)
    command = law.command
    # Laws that play a plan by gait phase (model.planned_law.PlannedCoupleLaw) are told it.
    set_phase = getattr(law, 'set_phase', None)
    person = getattr(plant, 'subject', None)
    last_stamp = None
    dt = plant.dt
    t0 = plant.t
    # Commands in flight to the plant: (arrival tick, pressures, SampleTime), in order of
    # arrival.
    in_flight = collections.deque()
    stall_i = 0
    k = 0
    next_ctrl_tick = 0
    last_out = None
    counts = {'control_steps_skipped': 0, 'vented_ticks': 0}
    # Bound once: this loop runs a thousand times per simulated second.
    plant_step = plant.step
    measured = plant.measured_angles
    set_command = plant.set_pressure_command
    for tick in range(n_ticks):
        now = t0 + tick * dt
        while in_flight and in_flight[0][0] <= tick:
            _, pressures, sample = in_flight.popleft()
            safety_offer(safety, plant, pressures, now, sample)
        while k < n_steps and tick >= next_ctrl_tick:
            t_nominal = k * ctrl_dt
            while stall_i < len(stalls) and stalls[stall_i][1] <= t_nominal:
                stall_i += 1
            stalled = stall_i < len(stalls) and stalls[stall_i][0] <= t_nominal
            if on_step is not None:
                on_step(k, now, gait, law)
            r = gait.step(ctrl_dt)
            if person is not None:
                person.set_gait(now, r.phase, r.period_s)
            q_meas = plant.measured_angles()
            stamp = plant.measurement_stamp
            out = None
            reference = Reference(r.hip, r.knee, r.hip_vel, r.knee_vel, r.hip_acc, r.knee_acc)
            if not stalled:
                # The rate estimate follows every sample, commanding or not (as the node's
                # joint_states callback does).
                if last_stamp is None or not math.isfinite(stamp):
                    qd = estimator.update(q_meas, 0.0)
                else:
                    qd = estimator.update(q_meas, stamp - last_stamp)
                last_stamp = stamp
            if not engaged and t_nominal >= engage_after_s - 1e-12:
                law.reset()
                engaged = True
                if engage is not None:
                    engage.start(reference, Measured(q_meas[0], q_meas[1]))
            if engaged and not stalled:
                if set_phase is not None:
                    set_phase(r.phase, r.period_s)
                if engage is not None:
                    # By elapsed time, as the node steps it: a stall does not hold it back.
                    since = ctrl_dt if t_last_cmd is None else t_nominal - t_last_cmd
                    reference = engage.reference(since, reference)
                t_last_cmd = t_nominal
                out = command(ctrl_dt, reference, Measured(q_meas[0], q_meas[1], qd[0], qd[1]))
            st = plant.state
            if out is None:
                # A stalled loop, or a law that declined to command: nothing is sent.
                counts['control_steps_skipped'] += 1
                rows[k, :9] = (
                    t0 + t_nominal,
                    r.hip,
                    r.knee,
                    q_meas[0],
                    q_meas[1],
                    st.q[0],
                    st.q[1],
                    0.0,
                    0.0,
                )
                if last_out is not None:
                    rows[k, 9:15] = last_out
                rows[k, 15:18] = 0
            else:
                rows[k] = (
                    t0 + t_nominal,
                    r.hip,
                    r.knee,
                    q_meas[0],
                    q_meas[1],
                    st.q[0],
                    st.q[1],
                    out.tau_hip,
                    out.tau_knee,
                    *out.pressures,
                    sum(out.clamped),
                    sum(out.contraction_clipped),
                    sum(getattr(out, 'slew_limited', ())),
                )
                last_out = out.pressures
                arrival = tick + max(1, int(math.ceil((draws.delay_s() - 1e-12) / dt)))
                if in_flight and arrival < in_flight[-1][0]:
                    arrival = in_flight[-1][0]  # one DDS stream keeps its order
                in_flight.append((arrival, out.pressures, SampleTime(stamp, stamp)))
            k += 1
            next_ctrl_tick = k * n_sub + int(draws.jitter_s() / dt)
        if safety is not None:
            setpoints = safety.update(now)
            if safety.guard.vented:
                counts['vented_ticks'] += 1
            set_command(setpoints)
            q = measured()
            safety.check_reading((float(q[0]), float(q[1])))
        plant_step()
    loop = {
        'safety': 'none' if safety is None else 'bridge rules (safety.yaml)',
        'timing': timing.source or 'given profile',
        'stalls': len(stalls),
        'watchdog_trips': 0 if safety is None else safety.guard.watchdog_trips,
        'commands_stale': 0 if safety is None else safety.guard.stale,
        'estop': None if safety is None else safety.guard.estop_reason,
        'ticks': n_ticks,
        **counts,
    }
    return Trace(rows, period_s, ramp, control_rate_hz, loop=loop)


def safety_offer(safety, plant, pressures, now, sample):
    """Hand a command that reached the plant to its safety layer (or straight on).

    ``sample`` (a :class:`~airgait_common.safety.SampleTime`) holds the plant time of the
    reading the command was computed from, as its header stamp does on the live graph.
    """
    if safety is None:
        plant.set_pressure_command(pressures)
    else:
        safety.offer(pressures, now, sample)
