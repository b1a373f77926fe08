"""Electro-pneumatic pressure regulators: first-order lag plus dead time, saturating.

Each of the six regulators is modelled as::

    u_sat(t)  = clip(u(t), p_min, p_max)          (a regulator cannot exceed its range)
    τ ṗ(t)    = u_sat(t − T_d) − p(t)             (lag τ after a pure dead time T_d)

discretised *exactly* for a command held over each step (zero-order hold), so the
step response is ``p(t) = u (1 − exp(−(t − T_d) / τ))`` at every sample and reaches
63.2 % at ``T_d + τ`` whatever ``dt``.  The dead time is a ring buffer of commands,
``round(T_d / dt)`` steps long.  Clipping the command before a linear lag keeps the
output in ``[p_min, p_max]`` too.  A non-finite command on a channel is ignored and that
channel keeps its last valid command (a regulator holds its set-point if its analogue
input glitches); the count of ignored values is kept in :attr:`ignored_commands`.

The defaults in ``config/sim_plant_model.yaml`` (τ = 0.1 s, T_d = 20 ms) are
assumptions, not measurements of the AIRGAIT regulators.
"""

import math

from airgait_common.errors import InputError

__all__ = ['PressureRegulators']


class PressureRegulators:
    """A bank of identical first-order-lag + dead-time regulators.

    Parameters
    ----------
    n : int
        Number of channels (6 for AIRGAIT, in ``conventions.MUSCLES`` order).
    tau_s : float
        Time constant τ (s), > 0.
    dead_time_s : float
        Dead time T_d (s), ≥ 0; rounded to a whole number of steps.
    dt_s : float
        Step (s), > 0.
    p_min_pa, p_max_pa : float
        Output range (Pa).
    initial_pa : float
        Pressure (and held command) at start and after :meth:`reset` (Pa).
    """

    def __init__(self, n, tau_s, dead_time_s, dt_s, p_min_pa=0.0, p_max_pa=6.0e5, initial_pa=0.0):
        for name, value in (
            ('tau_s', tau_s),
            ('dead_time_s', dead_time_s),
            ('dt_s', dt_s),
            ('p_min_pa', p_min_pa),
            ('p_max_pa', p_max_pa),
            ('initial_pa', initial_pa),
        ):
            if not math.isfinite(value):
                raise InputError(f'PressureRegulators.{name}: must be finite, got {value!r}')
        if tau_s <= 0.0 or dt_s <= 0.0 or dead_time_s < 0.0:
            raise InputError('PressureRegulators: need tau_s > 0, dt_s > 0, dead_time_s >= 0')
        if not p_min_pa < p_max_pa:
            raise InputError('PressureRegulators: need p_min_pa < p_max_pa')
        self.n = int(n)
        self.tau_s = float(tau_s)
        self.dt_s = float(dt_s)
        self.p_min_pa = float(p_min_pa)
        self.p_max_pa = float(p_max_pa)
        self.delay_steps = int(round(dead_time_s / dt_s))
        self.dead_time_s = self.delay_steps * self.dt_s  # effective, after rounding
        # Exact ZOH discretisation of the lag: p += alpha (u - p).
        self.alpha = -math.expm1(-self.dt_s / self.tau_s)
        self.ignored_commands = 0
        self.reset(initial_pa)

    def _clip(self, value):
        lo, hi = self.p_min_pa, self.p_max_pa
        return lo if value < lo else (hi if value > hi else value)

    def reset(self, pressure_pa=0.0):
        """Set every output, the held command and the dead-time buffer to ``pressure_pa``.

        Parameters
        ----------
        pressure_pa : float or sequence of ``n`` floats
            One pressure for all channels or one per channel (Pa), clipped to the range.
        """
        values = (
            [pressure_pa] * self.n if isinstance(pressure_pa, (int, float)) else list(pressure_pa)
        )
        if len(values) != self.n:
            raise InputError(
                f'PressureRegulators.reset: expected {self.n} pressures, got {len(values)}'
            )
        if not all(math.isfinite(v) for v in values):
            raise InputError(f'PressureRegulators.reset: non-finite pressure {pressure_pa!r}')
        self._cmd = tuple(self._clip(float(v)) for v in values)
        self._p = list(self._cmd)
        self._buf = [self._cmd] * self.delay_steps
        self._idx = 0

    def set_command(self, commands_pa):
        """Set the six commanded pressures (Pa), clipped to the range.

        Non-finite entries are ignored: that channel keeps its previous command.

        Raises
        ------
        InputError
            If ``commands_pa`` does not have ``n`` entries or one is not a number.
        """
        if len(commands_pa) != self.n:
            raise InputError(f'pressure command: expected {self.n} values, got {len(commands_pa)}')
        lo, hi = self.p_min_pa, self.p_max_pa
        old = self._cmd
        new = []
        for i in range(self.n):
            try:
                v = float(commands_pa[i])
            except (TypeError, ValueError):
                raise InputError(
                    f'pressure command[{i}]: not a number: {commands_pa[i]!r}'
                ) from None
            if v != v or v in (math.inf, -math.inf):
                self.ignored_commands += 1
                new.append(old[i])
            else:
                new.append(lo if v < lo else (hi if v > hi else v))
        self._cmd = tuple(new)

    @property
    def command(self):
        """The held (clipped) command (Pa), as a tuple."""
        return self._cmd

    def pending(self, steps_per_command):
        """Commands still in the dead time, oldest first, one per ``steps_per_command``.

        For a controller that changes its command every ``steps_per_command`` steps (and
        whose dead time is a whole number of its steps): the state the regulators carry
        besides their outputs.

        Raises
        ------
        InputError
            If the dead time is not a whole number of such commands.
        """
        every = self._every(steps_per_command)
        return [
            self._buf[(self._idx + every * j) % self.delay_steps]
            for j in range(self.delay_steps // every)
        ]

    def restore(self, pressures_pa, pending, steps_per_command):
        """Set the outputs (Pa) and the commands in the dead time (oldest first, Pa).

        The inverse of :meth:`pressures` and :meth:`pending` (for linearization).
        """
        every = self._every(steps_per_command)
        p = [float(v) for v in pressures_pa]
        cmds = [tuple(float(v) for v in c) for c in pending]
        if (
            len(p) != self.n
            or len(cmds) != self.delay_steps // every
            or any(len(c) != self.n for c in cmds)
        ):
            raise InputError('PressureRegulators.restore: wrong number of values')
        self._p = p
        self._buf = [c for c in cmds for _ in range(every)]
        self._idx = 0
        if cmds:
            self._cmd = cmds[-1]

    def _every(self, steps_per_command):
        every = int(steps_per_command)
        if every < 1 or self.delay_steps % every:
            raise InputError(
                f'dead time of {self.delay_steps} steps is not a whole number '
                f'of commands every {steps_per_command!r} steps'
            )
        return every

    def step(self):
        """Advance all channels by one ``dt``; return the output pressures (Pa), a list."""
        if self.delay_steps:
            idx = self._idx
            u = self._buf[idx]
            self._buf[idx] = self._cmd
            idx += 1
            self._idx = 0 if idx == self.delay_steps else idx
        else:
            u = self._cmd
        a = self.alpha
        p = self._p
        self._p = p = [pi + a * (ui - pi) for pi, ui in zip(p, u, strict=True)]
        return p

    def pressures(self):
        """Return the current output pressures (Pa), a tuple in channel order."""
        return tuple(self._p)
