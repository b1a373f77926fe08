"""Fault tests on the real hw_bridge executable, over the DAQ emulator on a real pty.

Each test runs the installed ``hw_bridge`` (device ``serial``), a DAQ (which logs every
output it applies, with its time) and a stand-in controller (``walker.py``), each in its
own process, as on the real system.  The DAQ is, in turn, the Python emulator and the
reference firmware on an emulated ATmega2560 (``firmware_sim``, skipped with the reason
where the AVR toolchain or simavr is not installed).  Times are ``time.monotonic()``: one
clock for all processes on this machine.
"""

import os
import signal
import time

import pytest
from firmware_sim import FirmwareDaq
from hwtest import (
    ALLOWANCE_S,
    DAQ_WATCHDOG_MS,
    RATE_HZ,
    WATCHDOG_S,
    Emulator,
    start_bridge,
    start_walker,
    unique_ns,
    wait_for,
    walking,
)

from airgait_common.calibration import Calibration
from airgait_common.config_files import config_dir
from airgait_common.safety_config import load_safety_config

# The ctx and rig_factory fixtures (hwtest.py, not a second conftest.py).
pytest_plugins = ['hwtest']

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

MAX = 600000.0
CAL = Calibration.load(os.path.join(config_dir(), 'hw_calibration.yaml'))
MAX_MV = round(CAL.outputs((MAX,) * 6)[0] * 1000.0)


@pytest.fixture(params=['python', 'firmware'])
def emu(request, tmp_path):
    if request.param == 'python':
        emulator = Emulator(tmp_path / 'daq.log')
    else:
        emulator = FirmwareDaq(watchdog_ms=DAQ_WATCHDOG_MS).start()
    yield emulator
    emulator.stop()


@pytest.fixture
def procs():
    started = []
    yield started
    for proc in started:
        proc.stop(signal.SIGKILL)


def spin_until(executor, predicate, timeout_s, what, *procs):
    """Spin ``executor`` until ``predicate()``; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            logs = '\n'.join(f'--- {p.proc.args[0]} ---\n{p.output}' for p in procs)
            raise AssertionError(f'timed out waiting for {what}\n{logs}')
        executor.spin_once(timeout_sec=0.05)


def _daq_vent_report(emu, after, bridge):
    """Why the DAQ's own watchdog vented: how long the host had been silent before it (on
    the DAQ's clock where it has one; past the watchdog means the host stopped writing),
    and the bridge's log (a stall trace of its executor, if it was held)."""
    wall = emu.log
    own = emu.device_log if hasattr(emu, 'device_log') else wall
    lines = []
    for i, (t, src, out) in enumerate(wall[: len(own)]):
        if src != 'W' and t >= after[0][0]:
            last_w = next((own[j][0] for j in range(i - 1, -1, -1) if own[j][1] == 'W'), None)
            silent = (
                'no write before' if last_w is None else f'{1e3 * (own[i][0] - last_w):.1f} ms'
            )
            lines.append(f'{src} vent to {out}, the host silent {silent} before it')
    return f'DAQ watchdog {DAQ_WATCHDOG_MS} ms: ' + '; '.join(lines) + '\n' + bridge.output[-3000:]


@pytest.mark.parametrize(
    ('ramp_pa_per_s', 'stall_s'),
    [(0.0, 0.0), (2.0e6, 0.0), (2.0e6, 0.15)],
    ids=['vent', 'hold-ramp', 'hold-ramp-after-stall'],
)
def test_controller_killed_mid_walk_holds_then_goes_safe_as_designed(
    emu, procs, ramp_pa_per_s, stall_s
):
    """SIGKILL of the controller mid-walk: the set-points hold for the watchdog time, then
    vent at once (ramp 0) or fall down the bounded ramp to safe (shipped).  With a stall:
    the controller falls silent for 150 ms (the bridge trips and ramps down), sends one
    fresh command (taken: the set-points slew back up onto it), and is killed."""
    ns = unique_ns('kill')
    bridge = start_bridge(ns, emu.port, command_loss_ramp_pa_per_s=ramp_pa_per_s)
    walker = start_walker(ns, stall_before_last_s=stall_s)
    procs += [walker, bridge]
    wait_for(lambda: walking(emu), 20.0, 'the walk to reach the DAQ', bridge, walker, emu)
    t_walk = time.monotonic()
    # Muscle 5 asks for up to 700 kPa once per 2 s cycle: within a cycle or two the DAQ
    # gets exactly the 600 kPa clamp, never more.
    wait_for(
        lambda: max(max(out) for _, _, out in emu.log) >= MAX_MV,
        5.0,
        f'the clamped peak ({MAX_MV} mV; seen {max(max(o) for _, _, o in emu.log)})',
        bridge,
        walker,
        emu,
    )
    assert max(max(out) for _, _, out in emu.log) == MAX_MV
    # Walking: fresh set-points every bridge cycle (a smoke check over 0.5 s; the
    # emulator is a Python process sharing 2 cores with the bridge and the test).
    time.sleep(max(0.0, t_walk + 0.5 - time.monotonic()))
    walk = emu.applied_since(t_walk)
    assert sum(1 for _, _, out in walk if any(out)) > 0.25 * RATE_HZ * 0.5

    # The walker stops publishing and says when it last published; then it is killed.
    walker.proc.send_signal(signal.SIGUSR1)
    wait_for(
        lambda: any(line.startswith('LAST ') for line in walker.lines),
        2.0,
        "the walker's last publish",
        walker,
    )
    walker.proc.send_signal(signal.SIGKILL)
    walker.proc.wait(timeout=5)
    last_line = next(line.split() for line in walker.lines if line.startswith('LAST '))
    t_last_pub = float(last_line[1])
    # What the DAQ holds once the last command is taken: its pressures through the clamp
    # and the calibration, in the protocol's mV.
    last_mv = tuple(
        round(v * 1000.0)
        for v in CAL.outputs([min(max(float(p), 0.0), MAX) for p in last_line[2:8]])
    )
    ramp_s = MAX / ramp_pa_per_s if ramp_pa_per_s else 0.0
    wait_for(
        lambda: any(not any(out) for _, _, out in emu.applied_since(t_last_pub)),
        2.0 + ramp_s,
        'the vent',
    )
    time.sleep(0.3)
    after = emu.applied_since(t_last_pub + 0.5 * WATCHDOG_S)
    # The bridge vented, not the DAQ's own watchdog.
    assert all(src == 'W' for _, src, _ in after), _daq_vent_report(emu, after, bridge)
    # The frames around the end, as distances from the last command's outputs.  From the
    # frame where the command is taken (the slew onto it may be long: a stall before that
    # publish tripped the bridge, which ramped down, and the fresh command slews back up,
    # a legitimate rise that the watchdog can cut short) every output only nears them,
    # until the first frame that moves away: the fall.  From there nothing may rise
    # again.  Where the bridge refused the last commands as late, the set-points the
    # walker's last publish found are the ones held.
    trail = emu.applied_since(t_last_pub - 0.5)
    assert not any(trail[-1][2]), 'not vented at the end'
    said = bridge.output
    refused_late = 'before the command loss' in said or 'stale command' in said
    tail = [(t, out) for t, _, out in trail if t >= t_last_pub]
    dist = [tuple(abs(a - b) for a, b in zip(out, last_mv, strict=True)) for _, out in tail]
    # Taken: every output within rounding of the command, or one rising towards it (the
    # fall's ramp also nears a command below it, but only downwards).
    nearer = [
        i
        for i in range(1, len(tail))
        if max(dist[i]) <= 1
        or any(
            now > before and d_now < d_before
            for now, before, d_now, d_before in zip(
                tail[i][1], tail[i - 1][1], dist[i], dist[i - 1], strict=True
            )
        )
    ]
    if not nearer:
        assert refused_late, (last_mv, tail[:40], said[-2000:])
    first = nearer[0] if nearer else 0
    i_fall = next(
        i
        for i in range(first + 1, len(tail))
        if any(b > a + 1 for a, b in zip(dist[i - 1], dist[i], strict=True))
    )
    t_hold, held, t_fall = tail[first][0], tail[i_fall - 1][1], tail[i_fall][0]
    assert any(held), (t_hold, held)
    if stall_s:
        # The stall tripped the bridge (its ramp had lowered the set-points by ~200 kPa a
        # muscle at the last publish, the pattern moves them by 140 kPa at most in 150 ms)
        # and the fresh last command, taken, brought them back up to the hold.
        before = [out for t, _, out in trail if t <= t_last_pub]
        assert sum(before[-1]) < sum(held), (before[-1], held)
    falling = tail[i_fall - 1 :]
    rises = [
        (round((t - t_last_pub) * 1e3, 1), nxt)
        for (_, prev), (t, nxt) in zip(falling, falling[1:], strict=False)
        if any(b > a for a, b in zip(prev, nxt, strict=True))
    ]
    assert not rises, (
        f'pressurized again after the fall at {(t_fall - t_last_pub) * 1e3:+.1f} ms: '
        f'{rises[:5]} (ms after the last publish, mV); frames '
        f'{[(round((t - t_last_pub) * 1e3, 1), out) for t, out in tail[:60]]}'
    )
    t_vent = next(t for t, _, out in trail if t >= t_fall and not any(out))
    print(
        f'\nlast command applied from {(t_hold - t_last_pub) * 1e3:+.1f} ms after its publish, '
        f'set-points fell at {(t_fall - t_last_pub) * 1e3:+.1f} ms, safe at '
        f'{(t_vent - t_last_pub) * 1e3:+.1f} ms (watchdog {WATCHDOG_S * 1e3:.0f} ms, '
        f'ramp {ramp_pa_per_s:g} Pa/s, stall {stall_s * 1e3:.0f} ms)'
    )
    # Held for the watchdog time after the last command taken, falling no later than two
    # cycles and the allowance after it, and safe within the ramp's bound.  The first
    # frame of that command can lie after its arrival (the emulator reading that frame
    # late), so the least hold is measured from the walker's last publish, which its last
    # command, if taken, arrived after; the emulator's times can only be late, never early.
    cycle_s = 1.0 / RATE_HZ
    if not refused_late:
        assert t_fall - t_last_pub >= WATCHDOG_S - 2.0 * cycle_s, t_fall - t_last_pub
    assert t_fall - t_hold <= WATCHDOG_S + 2.0 * cycle_s + ALLOWANCE_S, t_fall - t_hold
    assert t_vent - t_hold <= WATCHDOG_S + ramp_s + 2.0 * cycle_s + ALLOWANCE_S
    # The last command taken is the walker's last, taken no later than the stamp rules
    # allow (docs/safety.md, Late commands: a stall before that publish and a slow
    # delivery may bring it after a vent), or an earlier one where the bridge refused the
    # walker's last ones as late, and then it said so.
    max_age_s = load_safety_config('').max_command_age_s
    assert t_hold <= t_last_pub + max_age_s + 2.0 * cycle_s + ALLOWANCE_S, t_hold - t_last_pub
    if t_hold < t_last_pub - 2.0 * cycle_s - ALLOWANCE_S:
        assert refused_late, said[-2000:]
    if ramp_pa_per_s:
        # A ramp, not a step: intermediate set-points on the way down.
        assert len({out for _, out in falling}) > 10
    else:
        assert t_vent == t_fall
    assert bridge.proc.poll() is None
    assert bridge.stop() == 0
    assert 'Traceback' not in bridge.output


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_signal_vents_before_exit(emu, procs, sig):
    ns = unique_ns('sig')
    bridge = start_bridge(ns, emu.port)
    walker = start_walker(ns)
    procs += [walker, bridge]
    wait_for(lambda: walking(emu), 20.0, 'the walk', bridge, walker, emu)
    time.sleep(0.3)
    t_sig = time.monotonic()
    status = bridge.stop(sig)
    t_exit = time.monotonic()
    assert status == 0, bridge.output
    assert 'Traceback' not in bridge.output
    after = emu.applied_since(t_sig)
    vents = [t for t, src, out in after if src == 'W' and not any(out)]
    assert vents, 'no vent reached the DAQ'
    assert vents[0] < t_exit and vents[0] - t_sig < 0.2
    assert not any(out for t, _, out in after if t >= vents[0] and any(out))
    assert emu.outputs_mv == (0,) * 6
    assert 'vented' in bridge.output


# Attempts at a healthy walk before a fault is injected: a stall of the VM past the DAQ's
# watchdog period (250 ms, seen on CI a few times a day) makes the DAQ vent on its own
# before the fault, and the test would then check the wrong event.
HEALTHY_ATTEMPTS = 3


def walk_healthy_then(emu, procs, ctx, prefix, executor, reports):
    """Start a bridge and a walker on ``emu`` until one walks with the link seen working.

    Returns ``(ns, bridge)`` once the DAQ applies fresh frames, ``/diagnostics`` reports the
    device open and the e-stop clear, and the DAQ's own watchdog has not fired since that
    bridge started.  A stall that fired it ends that attempt (bridge and walker stopped, the
    stall kept for the failure message); after ``HEALTHY_ATTEMPTS`` the test fails.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    stalls = []
    for _ in range(HEALTHY_ATTEMPTS):
        ns = unique_ns(prefix)
        name = f'{ns}/hw_bridge: orthosis'
        t_start = time.monotonic()
        bridge = start_bridge(ns, emu.port)
        walker = start_walker(ns)
        procs += [walker, bridge]
        listener = rclpy.create_node(f'listener_{ns.strip("/")}', context=ctx)
        listener.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda msg, name=name: reports.extend(
                (time.monotonic(), s) for s in msg.status if s.name == name
            ),
            10,
        )
        executor.add_node(listener)
        wait_for(
            lambda t_start=t_start: walking(emu, t_start), 20.0, 'the walk', bridge, walker, emu
        )
        time.sleep(0.3)
        t_healthy = time.monotonic()
        spin_until(
            executor,
            lambda t_healthy=t_healthy: any(t > t_healthy for t, _ in reports),
            5.0,
            'a report on /diagnostics',
            bridge,
        )
        before = {kv.key: kv.value for kv in reports[-1][1].values}
        # The link is seen working: a fresh frame applied, the DAQ's own watchdog never fired.
        wait_for(
            lambda: emu.applied_since(time.monotonic() - 0.01), 5.0, 'a fresh frame', bridge, emu
        )
        fired = [e for e in emu.applied_since(t_start) if e[1] == 'watchdog']
        if not fired:
            assert before['device_state'] == 'open' and before['estop'] == 'clear', before
            return ns, bridge
        stalls.append((fired[0], bridge.output[-400:]))
        walker.stop(signal.SIGKILL)
        bridge.stop()
        executor.remove_node(listener)
        listener.destroy_node()
        reports.clear()
        # The next attempt's log starts after this bridge's silence has run out at the DAQ.
        time.sleep(DAQ_WATCHDOG_MS / 1000.0 + 0.15)
    raise AssertionError(
        f'the DAQ watchdog fired before the fault in {HEALTHY_ATTEMPTS} attempts '
        f'(host stalls past {DAQ_WATCHDOG_MS} ms): {stalls}'
    )


def test_device_unplugged_mid_run_ends_vented_and_reported(emu, procs, ctx):
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    reports = []
    executor = SingleThreadedExecutor(context=ctx)
    try:
        ns, bridge = walk_healthy_then(emu, procs, ctx, 'unplug', executor, reports)
        emu.unplug()
        t_unplug = emu.unplugged_at
        spin_until(
            executor,
            lambda: any(t > t_unplug and s.level == DiagnosticStatus.ERROR for t, s in reports),
            5.0,
            'an ERROR report',
            bridge,
        )
        errors = [s for t, s in reports if t > t_unplug and s.level == DiagnosticStatus.ERROR]
        assert errors, f'no ERROR on /diagnostics\n{bridge.output}'
        values = {kv.key: kv.value for kv in errors[-1].values}
        assert 'EMERGENCY STOP' in errors[-1].message and 'device error' in errors[-1].message
        assert values['device_state'].startswith('failed')
        assert 'disconnected' in values['device_state']
        assert values['estop'] == 'latched' and values['watchdog'] == 'vented'
    finally:
        for node in executor.get_nodes():
            executor.remove_node(node)
            node.destroy_node()
    # The cable is cut: only the DAQ's own watchdog can vent, within its period of the
    # last frame it got (the bridge was writing every 2 ms up to the cut).  The bridge may
    # report the failure before that period has passed, so wait for the vent itself.
    wait_for(
        lambda: any(not any(out) for _, _, out in emu.applied_since(t_unplug)),
        5.0,
        'the DAQ watchdog vent',
        bridge,
        emu,
    )
    vent = [t for t, src, out in emu.applied_since(t_unplug) if not any(out)]
    assert vent and vent[0] - t_unplug <= DAQ_WATCHDOG_MS / 1000.0 + ALLOWANCE_S
    # The DAQ's watchdog vented, and nothing reached it afterwards.  (Frames the bridge
    # sent just before the cut may still be applied after it: the emulated chip reads its
    # UART in its own time.)
    assert all(src == 'watchdog' for _, src, _ in emu.applied_since(vent[0]))
    assert emu.outputs_mv == (0,) * 6
    assert bridge.proc.poll() is None, 'the bridge died instead of reporting'
    assert bridge.stop() == 0
    out = bridge.output
    assert 'Traceback' not in out
    assert 'device failed' in out and 'EMERGENCY STOP latched' in out
