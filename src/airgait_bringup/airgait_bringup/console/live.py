"""What the console shows, gathered from the graph's messages (ROS-free).

The console node converts each message into a call here (:class:`LiveState`); the
streaming thread asks for :meth:`LiveState.frame` at the page's refresh rate and for
:meth:`LiveState.update_metrics` a few times a second.  Every call is cheap and holds one
lock briefly, so the ROS callbacks that feed it never wait on the web side.

Times are wall-clock seconds (the messages' header stamps, ``time.time()`` on the same
machine), angles rad, pressures Pa.
"""

import collections
import math
import threading
import time
from typing import NamedTuple

import numpy as np

from airgait_common.conventions import JOINTS
from airgait_common.errors import InputError
from airgait_control.model.metrics import tracking_metrics

#: The controller is reported silent after this long without a controller_state (s).
CONTROLLER_STALE_S = 0.5
#: The bridge is reported silent after this long without its /diagnostics (s).
BRIDGE_STALE_S = 3.0


class Sample(NamedTuple):
    """One control step as the page draws it."""

    t_s: float
    ref_hip_rad: float
    ref_knee_rad: float
    meas_hip_rad: float
    meas_knee_rad: float
    commanding: bool


class RegulatorEstimate:
    """Pressures behind the regulators estimated from the commands sent to them.

    The controller's own regulator model: a dead time ``dead_time_s`` then a first-order
    lag ``tau_s`` towards the command, per muscle.  Only where nothing measures the
    pressure; it is an estimate, and the page says so.

    Parameters
    ----------
    tau_s : float
        Lag time constant, s, > 0.
    dead_time_s : float
        Transport delay, s, >= 0.
    initial_pa : float
        Pressure assumed before the first command, Pa.
    """

    def __init__(self, tau_s: float, dead_time_s: float, initial_pa: float = 0.0):
        if not (math.isfinite(tau_s) and tau_s > 0.0):
            raise InputError(f'tau_s: must be > 0, got {tau_s!r}')
        if not (math.isfinite(dead_time_s) and dead_time_s >= 0.0):
            raise InputError(f'dead_time_s: must be >= 0, got {dead_time_s!r}')
        self.tau_s = float(tau_s)
        self.dead_time_s = float(dead_time_s)
        self.pressures_pa = [float(initial_pa)] * 6
        self._pending = collections.deque()  # (t_s, commands) not yet past the dead time
        self._applied = list(self.pressures_pa)
        self._t = None

    def command(self, t_s: float, pressures_pa) -> None:
        """A command sent at ``t_s`` (s); advances the estimate to ``t_s``."""
        self.advance(t_s)
        values = [float(p) for p in pressures_pa]
        if len(values) == 6 and all(math.isfinite(p) for p in values):
            self._pending.append((t_s, values))

    def vent(self, t_s: float, safe_pa: float = 0.0) -> None:
        """The regulators were told to vent at ``t_s`` (no command holds any more)."""
        self.command(t_s, [safe_pa] * 6)

    def advance(self, t_s: float) -> None:
        """Advance the estimate to ``t_s`` (s); an older time is ignored."""
        if self._t is None:
            self._t = t_s
            return
        while self._t < t_s:
            # Integrate piecewise: up to the next command that leaves the dead time.
            nxt = self._pending[0][0] + self.dead_time_s if self._pending else math.inf
            t_end = min(t_s, nxt)
            if t_end > self._t:
                a = -math.expm1(-(t_end - self._t) / self.tau_s)
                self.pressures_pa = [
                    p + a * (u - p) for p, u in zip(self.pressures_pa, self._applied, strict=True)
                ]
                self._t = t_end
            if self._pending and self._t >= nxt:
                self._applied = self._pending.popleft()[1]


class LiveState:
    """The console's picture of the running graph.

    Parameters
    ----------
    history_s : float
        Seconds of joint history kept (and sent to a page that connects), s.
    metrics_cycles : float
        Running RMSE and time shift are computed over this many last gait cycles.
    regulator : RegulatorEstimate, optional
        Estimate of the regulator pressures; None shows the commands only.
    bridge_name : str
        Substring of the /diagnostics status name of the plant boundary
        (``hw_bridge`` or ``sim_plant``).
    clock : callable
        Wall time, s (default ``time.time``).
    """

    def __init__(
        self,
        history_s: float = 12.0,
        metrics_cycles: float = 3.0,
        regulator: RegulatorEstimate | None = None,
        bridge_name: str = '',
        clock=time.time,
    ):
        if not (math.isfinite(history_s) and history_s > 0.0):
            raise InputError(f'history_s: must be > 0, got {history_s!r}')
        if not (math.isfinite(metrics_cycles) and metrics_cycles > 0.0):
            raise InputError(f'metrics_cycles: must be > 0, got {metrics_cycles!r}')
        self.history_s = float(history_s)
        self.metrics_cycles = float(metrics_cycles)
        self.regulator = regulator
        self.bridge_name = bridge_name
        self._clock = clock
        self._lock = threading.Lock()
        self._samples = collections.deque()
        self._seq = 0  # samples received so far
        self._sent_seq = 0  # samples already handed to a frame
        self._controller = None
        self._controller_t = None
        self._pressures = None
        self._clamped = None
        self._reference = None
        self._bridge = None
        self._bridge_t = None
        self._metrics = {'status': 'waiting for samples'}
        self.controls = {}
        self.recording = None
        self.rejected = 0

    # -- inputs (ROS callbacks) ------------------------------------------------------------

    def on_controller_state(
        self,
        t_s,
        reference_rad,
        measured_rad,
        pressures_pa,
        commanding,
        mode,
        status,
        clamped=(),
        feedback_gain=1.0,
    ):
        """One controller_state step; a non-finite angle or time is counted and skipped.

        ``feedback_gain``: the share of the PD correction the law applied (1 = all); a
        non-finite value is shown as unknown (None).
        """
        values = (t_s, *reference_rad, *measured_rad)
        if len(values) != 5 or not all(math.isfinite(v) for v in values):
            with self._lock:
                self.rejected += 1
            return
        sample = Sample(float(t_s), *(float(v) for v in values[1:]), bool(commanding))
        with self._lock:
            if self._samples and sample.t_s <= self._samples[-1].t_s:
                self.rejected += 1  # out of order or repeated: the chart needs rising t
                return
            self._samples.append(sample)
            self._seq += 1
            while self._samples and self._samples[0].t_s < sample.t_s - self.history_s:
                self._samples.popleft()
            self._controller = {
                'mode': str(mode),
                'commanding': bool(commanding),
                'status': str(status),
                'feedback_gain': (float(feedback_gain) if math.isfinite(feedback_gain) else None),
            }
            self._controller_t = self._clock()
            latched = self._bridge is not None and self._bridge['values'].get('estop') == 'latched'
            if commanding:
                self._pressures = [float(p) for p in pressures_pa]
                self._clamped = [bool(c) for c in clamped]
            if self.regulator is not None:
                if commanding and not latched:
                    self.regulator.command(sample.t_s, self._pressures)
                else:
                    # No command, or the bridge drops them: its vent holds.
                    self.regulator.vent(sample.t_s)

    def on_reference(self, period_s, phase):
        """The latest gait_reference (period in s, phase in [0, 1))."""
        if math.isfinite(period_s) and period_s > 0.0 and math.isfinite(phase):
            with self._lock:
                self._reference = {'period_s': float(period_s), 'phase': float(phase)}

    def on_diagnostics(self, name, level, message, values):
        """One DiagnosticStatus; kept if its name contains ``bridge_name``."""
        if self.bridge_name and self.bridge_name not in name:
            return
        with self._lock:
            self._bridge = {
                'name': str(name),
                'level': int(level),
                'message': str(message),
                'values': {str(k): str(v) for k, v in dict(values).items()},
            }
            self._bridge_t = self._clock()

    def set_controls(self, controls: dict) -> None:
        """The nodes' current run-time parameters (what the controls show)."""
        with self._lock:
            self.controls = dict(controls)

    def set_recording(self, recording) -> None:
        """The trial being recorded (dict) or None."""
        with self._lock:
            self.recording = None if recording is None else dict(recording)

    # -- outputs (streaming thread) --------------------------------------------------------

    def update_metrics(self):
        """Recompute RMSE and time shift over the last ``metrics_cycles`` gait cycles."""
        with self._lock:
            period = None if self._reference is None else self._reference['period_s']
            rows = [s for s in self._samples if s.commanding]
        if period is None or not rows:
            result = {'status': 'waiting for the reference and commanding steps'}
        else:
            window = self.metrics_cycles * period
            t = np.array([s.t_s for s in rows])
            keep = t >= t[-1] - window
            data = np.array([s[1:5] for s in rows])[keep]
            span = float(t[keep][-1] - t[keep][0]) if keep.any() else 0.0
            if span < 0.95 * window:
                result = {'status': f'collecting: {span:.1f} of {window:.1f} s'}
            else:
                try:
                    m = tracking_metrics(t[keep], data[:, 0:2], data[:, 2:4], period_s=period)
                except InputError as exc:
                    result = {'status': f'not computed: {exc}'}
                else:
                    result = {
                        'status': 'ok',
                        'window_s': window,
                        'period_s': period,
                        'cycles': self.metrics_cycles,
                    }
                    for joint in JOINTS:
                        result[joint] = {
                            'rmse_deg': m[joint]['rmse_deg'],
                            'time_shift_ms': m[joint]['time_shift_ms'],
                        }
        with self._lock:
            self._metrics = result
        return result

    def frame(self, full: bool = False) -> dict:
        """What the page needs now: the new samples (all kept ones if ``full``) and state."""
        now = self._clock()
        with self._lock:
            if full:
                samples = list(self._samples)
            else:
                new = self._seq - self._sent_seq
                samples = list(self._samples)[-new:] if new > 0 else []
                self._sent_seq = self._seq
            controller = None if self._controller is None else dict(self._controller)
            if controller is not None and now - self._controller_t > CONTROLLER_STALE_S:
                controller.update(
                    commanding=False,
                    status=(f'no controller_state for {now - self._controller_t:.1f} s'),
                )
            if self.regulator is not None and self._samples:
                self.regulator.advance(self._samples[-1].t_s)
            bridge = None if self._bridge is None else dict(self._bridge)
            if bridge is not None:
                bridge['age_s'] = now - self._bridge_t
                bridge['stale'] = bridge['age_s'] > BRIDGE_STALE_S
            frame = {
                'server_time_s': now,
                'full': full,
                'history_s': self.history_s,
                'samples': [
                    [
                        s.t_s,
                        s.ref_hip_rad,
                        s.ref_knee_rad,
                        s.meas_hip_rad,
                        s.meas_knee_rad,
                        int(s.commanding),
                    ]
                    for s in samples
                ],
                'latest_sample_s': self._samples[-1].t_s if self._samples else None,
                'controller': controller,
                'pressure_command_pa': self._pressures,
                'pressure_estimate_pa': (
                    None
                    if self.regulator is None or self._pressures is None
                    else list(self.regulator.pressures_pa)
                ),
                'clamped': self._clamped,
                'reference': self._reference,
                'bridge': bridge,
                'metrics': self._metrics,
                'controls': dict(self.controls),
                'recording': self.recording,
            }
        return frame
