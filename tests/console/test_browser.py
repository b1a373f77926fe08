"""The console in a real browser (headless chromium) against the live simulated graph.

gait_reference, couple_controller, sim_plant and console run as separate processes, as
``ros2 launch airgait_bringup sim.launch.py console:=true`` starts them; this test
process watches the graph itself over ROS (``gait_reference``, ``/diagnostics``) and
reads the recorded bag with rosbags, so what the page claims is checked against the
graph, not against the console.  Screenshots go to ``$AIRGAIT_CONSOLE_SCREENSHOTS``
when set (the README's come from there).
"""

import math
import os
import socket
import threading
import time

import numpy as np
import pytest
import rclpy
from browser import Browser, browser_problem
from rclpy.executors import SingleThreadedExecutor

from airgait_bringup.demo import graph_specs
from airgait_bringup.graph import NodeGraph, NodeSpec
from airgait_common.config_files import config_dir

PROBLEM = browser_problem()
pytestmark = [pytest.mark.live, pytest.mark.timeout(240)]
SHOTS = os.environ.get('AIRGAIT_CONSOLE_SCREENSHOTS')


def _free_port():
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


class Watcher:
    """The test's own view of the graph: gait_reference and /diagnostics as they arrive."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray

        from airgait_msgs.msg import GaitReference

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('console_test_watcher', context=self.context)
        self.periods = []
        self.diagnostics = []
        self.node.create_subscription(
            GaitReference,
            'gait_reference',
            lambda m: self.periods.append((time.time(), m.period_s)),
            50,
        )
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg):
        for status in msg.status:
            if '/sim_plant:' in status.name:
                values = {kv.key: kv.value for kv in status.values}
                self.diagnostics.append((time.time(), values))

    def close(self):
        self._stop.set()
        self._thread.join(5.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f'timed out after {timeout_s:g} s waiting for {what}')


# sim_plant's loop rate here (its diagnostics' loop_rate_hz), Hz.
PLANT_RATE_HZ = 500.0


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    if PROBLEM is not None:  # the console is under test: no browser is a failure, not a pass
        pytest.fail(f'no browser: {PROBLEM}')
    tmp = tmp_path_factory.mktemp('console')
    port = _free_port()
    # The page is under test, not the plant: sim_plant at 500 Hz leaves the renderer the
    # CPU the 1 kHz plant would take on two cores.
    specs = graph_specs(config_dir(), {'sim_plant': {'publish_rate_hz': PLANT_RATE_HZ}})
    specs.append(
        NodeSpec(
            'airgait_bringup',
            'console',
            overrides={'port': port, 'trials_dir': str(tmp / 'trials')},
        )
    )
    graph = NodeGraph(specs, str(tmp / 'logs'))
    watcher = None
    graph.start()
    try:
        watcher = Watcher()
        url = f'http://127.0.0.1:{port}/'
        wait_for(lambda: 'console on http' in graph.log_tail('console'), 60, 'the console')
        with Browser() as driver:
            driver.get(url)
            wait_for(
                lambda: driver.execute_script(
                    'return window.consoleStats && window.consoleStats.frames > 5 && '
                    'window.consoleStats.lastFrame.controller && '
                    'window.consoleStats.lastFrame.controller.commanding'
                ),
                60,
                'the page to show a commanding controller',
            )
            yield {'driver': driver, 'graph': graph, 'watcher': watcher, 'tmp': tmp, 'url': url}
    finally:
        if watcher is not None:
            watcher.close()
        graph.stop()
        for name in ('gait_reference', 'couple_controller', 'sim_plant', 'console'):
            assert 'Traceback' not in graph.log_tail(name, lines=200), graph.log_tail(name)


def shot(driver, name):
    if SHOTS:
        os.makedirs(SHOTS, exist_ok=True)
        driver.save_screenshot(os.path.join(SHOTS, name))


def result_text(driver, element_id='result'):
    return driver.find_element('id', element_id).text


# Gaps of the browser's own event loop (a 20 ms interval timer): the renderer starved.
GAP_MONITOR = (
    'if (!window.__gapTimer) { window.__last = performance.now();'
    ' window.__gapTimer = setInterval(() => { const now = performance.now();'
    ' window.__maxGap = Math.max(window.__maxGap || 0, now - window.__last);'
    ' window.__last = now; }, 20); } window.__maxGap = 0;'
)


def _vm_stalled(watcher, t0, t1, browser_gap_ms, nominal_hz=PLANT_RATE_HZ):
    """Why this VM held the graph or the browser back in [t0, t1], or ''.

    The 2-core VM is shared; at load averages past 10 every process here, the browser
    included, gets a fraction of a core for seconds at a time.
    """
    rates = [
        float(v['loop_rate_hz'])
        for t, v in watcher.diagnostics
        if t0 <= t <= t1 + 1.0 and v.get('loop_rate_hz', '').replace('.', '').isdigit()
    ]
    if not rates or min(rates) < 0.5 * nominal_hz:
        return f'sim_plant loop at {min(rates, default=0):.0f} Hz'
    if browser_gap_ms > 150.0:
        return f"the browser's event loop stood still for {browser_gap_ms:.0f} ms"
    return ''


STATS_JS = (
    'const s = window.consoleStats; return [s.frames, s.draws, s.samples, '
    's.lags.slice(), document.getElementById("chart-knee").toDataURL(), '
    'window.__maxGap, s.frameScriptS, s.drawScriptS, s.lastSampleT];'
)


def test_charts_follow_the_live_stream(live):
    # What the page does with the stream, whatever this VM's speed: frames arrive and are
    # drawn, controller_state samples reach the charts, the knee chart scrolls, and the
    # newest sample in the page is the graph's newest (the page calls itself live while
    # it is under 1 s old).  Its refresh rate and lag are figures of `make bench-console`.
    d = live['driver']
    f0, d0, n0, _, img0, _, _, _, _ = d.execute_script(STATS_JS)
    time.sleep(3.0)
    f1, d1, n1, _, img1, _, _, _, last_t = d.execute_script(STATS_JS)
    assert f1 > f0 and d1 > d0 and n1 > n0, (f1 - f0, d1 - d0, n1 - n0)
    assert img0 != img1
    assert time.time() - last_t < 1.0, time.time() - last_t
    assert d.find_element('id', 'link').text == 'live'
    if SHOTS:  # a full chart of walking for the README
        _clear_plant_estop(live)
        time.sleep(11.0)
        shot(d, 'console-walking.png')


@pytest.mark.console_bench
def test_charts_update_live_at_20_hz_and_within_200_ms(live):
    """The refresh figures (`make bench-console`): frames and redraws per second, samples
    per second, sample-to-page lag, the page's script time."""
    d, w = live['driver'], live['watcher']
    window_s = 5.0
    attempt = 0
    while attempt < 4:  # measure again while the VM stalled the graph or the browser
        attempt += 1
        d.execute_script(GAP_MONITOR + 'window.consoleStats.lags = [];')
        f0, d0, n0, _, img0, _, fs0, ds0, _ = d.execute_script(STATS_JS)
        t0 = time.time()
        time.sleep(window_s)
        f1, d1, n1, lags, img1, gap_ms, fs1, ds1, _ = d.execute_script(STATS_JS)
        t1 = time.time()
        wait_for(
            lambda t=t1: any(t_d > t + 1.0 for t_d, _ in w.diagnostics),
            10,
            'diagnostics after the window',
        )
        stalled = _vm_stalled(w, t0, t1, gap_ms)
        if not stalled:
            break
    frame_rate = (f1 - f0) / (t1 - t0)
    draw_rate = (d1 - d0) / (t1 - t0)
    print(
        f'\nconsole refresh: frames {frame_rate:.1f} Hz, redraws {draw_rate:.1f} Hz, samples '
        f'{(n1 - n0) / window_s:.0f}/s, lag median {1e3 * np.median(lags):.0f} ms, '
        f'p95 {1e3 * np.percentile(lags, 95):.0f} ms; script {1e3 * (fs1 - fs0) / (t1 - t0):.0f} '
        f'ms/s on frames, {1e3 * (ds1 - ds0) / (t1 - t0):.0f} ms/s on redraws (attempt '
        f'{attempt}; {stalled or "no stall"}; load average {os.getloadavg()[0]:.1f})'
    )
    assert frame_rate >= 20.0 and draw_rate >= 20.0, (
        f'{frame_rate:.1f} frames/s, {draw_rate:.1f} redraws/s; {stalled or "no stall"}'
    )
    # controller_state at 200 Hz: a page that only got a few would lose the curve.
    assert (n1 - n0) / window_s > 100
    assert img0 != img1  # the knee chart scrolled
    # Sample stamp to arrival in the page (one clock: this machine's).
    assert np.median(lags) <= 0.2, (np.median(lags), stalled or 'no stall')


# A chart fed 200 samples/s for 12 s (a 1 Hz sine with a one-sample spike at t = 7 s and a
# gap from 8 to 8.5 s), its pen's path recorded; the samples as pixels with it.
CHART_PATH_JS = """
const canvas = document.createElement('canvas');
canvas.width = 900; canvas.height = 210;
const chart = new LineChart(canvas, {windowS: 10, yMin: -15, yMax: 35,
  series: [{name: 'a', color: '#000', width: 2}]});
const samples = [];
for (let k = 0; k <= 2400; k++) {
  const t = k / 200;
  let v = 10 * Math.sin(2 * Math.PI * t);
  if (k === 1400) v = 30;
  if (t > 8 && t < 8.5) v = null;
  chart.push(t, [v]);
  samples.push([t, v]);
}
const ops = [];
const ctx = chart.ctx;
const moveTo = ctx.moveTo.bind(ctx), lineTo = ctx.lineTo.bind(ctx);
// Only the series' pen (black); the grid is drawn in grey.
ctx.moveTo = (x, y) => { if (ctx.strokeStyle === '#000000') ops.push(['m', x, y]); moveTo(x, y); };
ctx.lineTo = (x, y) => { if (ctx.strokeStyle === '#000000') ops.push(['l', x, y]); lineTo(x, y); };
chart.draw(12.0);
const left = 48, right = 8, top = 8, bottom = 22;
const [lo, hi] = chart._range(2.0);
const px = samples.filter(([t, v]) => t >= 2.0 && v !== null).map(([t, v]) => [
  left + (t - 2.0) / 10 * (900 - left - right),
  top + (hi - v) / (hi - lo) * (210 - top - bottom)]);
return [ops, px];
"""


def _polyline_distance(points, runs):
    """Each point's distance (px) to the nearest segment of the drawn runs."""
    best = np.full(len(points), np.inf)
    for run in runs:
        a, b = run[:-1], run[1:]
        if len(run) == 1:
            a = b = run
        d = b - a
        length2 = np.maximum((d**2).sum(axis=1), 1e-12)
        rel = points[:, None, :] - a[None, :, :]
        u = np.clip((rel * d[None]).sum(axis=2) / length2[None], 0.0, 1.0)
        near = a[None] + u[..., None] * d[None]
        best = np.minimum(best, np.sqrt(((points[:, None, :] - near) ** 2).sum(axis=2)).min(1))
    return best


def test_chart_draws_fewer_points_within_a_pixel_of_every_sample(live):
    ops, px = live['driver'].execute_script(CHART_PATH_JS)
    px = np.array(px)
    runs, run = [], []
    for op, x, y in ops:
        if op == 'm' and run:
            runs.append(np.array(run))
            run = []
        run.append((x, y))
    runs.append(np.array(run))
    drawn = sum(len(r) for r in runs)
    # Two runs (the gap splits the line), a third fewer points than the 1900 samples shown
    # (at 0.43 px a sample, a point in three at most is a pixel on).
    assert len(runs) == 2
    assert drawn < 0.7 * len(px), (drawn, len(px))
    # Every sample within a pixel of the line as drawn, the spike's peak on it.
    assert _polyline_distance(px, runs).max() < 1.0 + 1e-9
    assert px[:, 1].min() == pytest.approx(min(r[:, 1].min() for r in runs), abs=1e-9)
    # The line ends on the last sample of each run.
    assert runs[-1][-1] == pytest.approx(px[-1], abs=1e-9)


def test_speed_change_reaches_gait_reference(live):
    d, w = live['driver'], live['watcher']
    field = d.find_element('id', 'in-period')
    field.clear()
    field.send_keys('2.5')
    t_click = time.time()
    d.find_element('css selector', '[data-apply="gait/period_s/in-period"]').click()
    wait_for(lambda: 'period_s = 2.5' in result_text(d), 10, 'the accepted change')
    # gait_reference blends the period in over its smoothing time; it must arrive.
    wait_for(
        lambda: any(t > t_click and abs(p - 2.5) < 1e-9 for t, p in w.periods[-50:]),
        15,
        'gait_reference to publish period_s 2.5',
    )


def test_out_of_range_value_shows_the_nodes_refusal(live):
    d, w = live['driver'], live['watcher']
    field = d.find_element('id', 'in-period')
    field.clear()
    field.send_keys('0.1')
    d.find_element('css selector', '[data-apply="gait/period_s/in-period"]').click()
    text = wait_for(lambda: 'refused' in result_text(d) and result_text(d), 10, 'the refusal')
    # The reason is the node's own (its declared range), not the page's.
    assert 'gait_reference refused period_s' in text and '0.5' in text and '20' in text, text
    shot(d, 'console-refusal.png')
    time.sleep(1.0)
    assert all(abs(p - 2.5) < 1e-9 for _, p in w.periods[-100:])


def _bag_rmse_deg(bag):
    """RMSE per joint straight from the bag's commanding controller_state (rosbags)."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    err = []
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith('controller_state')]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if msg.commanding:
                err.append(np.subtract(msg.reference_position_rad, msg.measured_position_rad))
    err = np.degrees(np.array(err))
    return np.sqrt(np.mean(err**2, axis=0)), len(err)


def test_recording_appears_in_the_list_with_its_figures(live):
    d = live['driver']
    d.find_element('id', 'rec-name').send_keys('browser trial')
    d.find_element('id', 'rec-notes').send_keys('recorded by the browser test')
    d.find_element('id', 'rec-start').click()
    wait_for(
        lambda: 'recording browser_trial' in result_text(d, 'rec-result'),
        10,
        'the recording to start',
    )
    time.sleep(4.0)
    d.find_element('id', 'rec-stop').click()
    wait_for(
        lambda: 'stopped browser_trial' in result_text(d, 'rec-result'),
        15,
        'the recording to stop',
    )
    # The list is rebuilt every 2 s: read one row in one go.
    read_row = (
        'for (const r of document.querySelectorAll("#trials tbody tr")) {'
        ' if (r.dataset.trial.endsWith("browser_trial")) {'
        '  const i = r.querySelector("img");'
        '  return {id: r.dataset.trial, text: r.innerText,'
        '   hip: r.querySelector(".fig-hip").innerText,'
        '   knee: r.querySelector(".fig-knee").innerText,'
        '   figure: !!(i && i.complete && i.naturalWidth > 100)}; } } return null;'
    )
    row = wait_for(
        lambda: (lambda r: r if r and 'done' in r['text'] and r['figure'] else None)(
            d.execute_script(read_row)
        ),
        60,
        'the trial with its report and figure',
    )
    assert 'recorded by the browser test' in row['text']
    bag = live['tmp'] / 'trials' / row['id'] / 'bag'
    rmse, n = _bag_rmse_deg(bag)
    assert n > 400  # 4 s at 200 Hz, less what a loaded machine drops
    for j, joint in enumerate(('hip', 'knee')):
        shown = row[joint]
        assert float(shown.split('°')[0]) == pytest.approx(rmse[j], abs=0.006), (shown, rmse)
    d.execute_script('document.getElementById("trials").scrollIntoView()')
    shot(d, 'console-trials.png')
    d.execute_script('window.scrollTo(0, 0)')


def _clear_plant_estop(live):
    """Reset an e-stop the plant latched itself, through the console, and walk again.

    On this VM a stall of the graph can vent the walking leg (stale inputs) and let the
    hip swing past its soft limit, which latches sim_plant's interlock.
    """
    w = live['watcher']
    wait_for(lambda: w.diagnostics, 10, 'diagnostics')
    if w.diagnostics[-1][1]['estop'] == 'clear':
        return
    reason = w.diagnostics[-1][1]['estop_reason']
    print(f'sim_plant had latched its e-stop itself: {reason}')
    _post(live['url'], '/api/walk', {'walking': False})
    wait_for(
        lambda: _post(live['url'], '/api/reset', {'confirm': 'reset'})['ok'],
        20,
        f'a reset of the e-stop the plant latched ({reason})',
    )
    _post(live['url'], '/api/walk', {'walking': True})
    wait_for(lambda: w.diagnostics[-1][1]['estop'] == 'clear', 10, 'a clear e-stop')


def _post(url, path, body):
    import json
    import urllib.error
    import urllib.request

    req = urllib.request.Request(
        url.rstrip('/') + path,
        data=json.dumps(body).encode(),
        method='POST',
        headers={'Content-Type': 'application/json'},
    )
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.load(r)
    except urllib.error.HTTPError as exc:
        return json.load(exc)


def test_estop_vents_the_simulated_plant_within_100_ms(live):
    d, w = live['driver'], live['watcher']
    _clear_plant_estop(live)
    button = d.find_element('id', 'estop')
    t_click = time.time()
    button.click()
    vented = wait_for(
        lambda: [
            v
            for _, v in w.diagnostics
            if v.get('estop_vented_at_s') and float(v['estop_vented_at_s']) > t_click
        ],
        5,
        'sim_plant to report the vent',
    )[0]
    vented_at = float(vented['estop_vented_at_s'])
    pressed_at, received_at, service_ms = wait_for(
        lambda: d.execute_script(
            'const s = window.consoleStats; return s.estopResult && '
            '[s.estopClickedAt, s.estopResult.received_unix_s, s.estopResult.took_ms];'
        ),
        5,
        "the page's e-stop answer",
    )
    delay_s = vented_at - pressed_at
    print(
        f'e-stop: press in the page to the plant step that vented the regulators '
        f'{1e3 * delay_s:.1f} ms (page to console {1e3 * (received_at - pressed_at):.1f} ms, '
        f'console to vent {1e3 * (vented_at - received_at):.1f} ms, service answered in '
        f'{service_ms:.1f} ms; WebDriver took {1e3 * (pressed_at - t_click):.0f} ms to '
        'deliver the click)'
    )
    # One clock (this machine's); the press is the browser's pointerdown event.
    assert t_click <= pressed_at <= received_at < vented_at, (
        t_click,
        pressed_at,
        received_at,
        vented_at,
    )
    # Within 100 ms from the console's receipt of the press to the plant step that vented:
    # the project's part of the path.  The page's part is the browser's renderer, which
    # a loaded machine starves (107 ms of a 109 ms press under `make test-under-stress`,
    # the console's part 1.5 ms; README, Console): printed above, not bounded here.
    assert vented_at - received_at <= 0.1, (vented_at - received_at, delay_s)
    assert 'operator request' in vented['estop_reason']
    assert vented['setpoints_pa'] == ', '.join(['0'] * 6)
    wait_for(
        lambda: 'EMERGENCY STOP LATCHED' in d.find_element('id', 'banner').text,
        5,
        'the page to show the latched e-stop',
    )
    # The muscles empty behind the regulators (0.1 s lag): ~0 within a second.
    time.sleep(1.2)
    latest = w.diagnostics[-1][1]
    assert latest['estop'] == 'latched'
    assert max(float(p) for p in latest['pressures_pa'].split(',')) < 5e3, latest
    shot(d, 'console-estop.png')


def test_reset_is_guarded_and_goes_through_the_plant(live):
    d, w = live['driver'], live['watcher']
    # The e-stop also stopped the walk; the reset is offered once the reference stands.
    wait_for(lambda: d.find_element('id', 'walk-state').text == 'standing', 10, 'the walk to stop')
    opener = wait_for(
        lambda: (lambda b: b if b.is_enabled() else None)(d.find_element('id', 'reset-open')),
        10,
        'the reset to be offered',
    )
    opener.click()
    confirm = d.find_element('id', 'reset-do')
    assert not confirm.is_enabled()  # not before the operator ticks the check
    d.find_element('id', 'reset-check').click()
    assert confirm.is_enabled()
    n0 = len(w.diagnostics)
    confirm.click()
    wait_for(lambda: 'emergency stop cleared' in result_text(d), 10, 'the reset')
    wait_for(
        lambda: any(v['estop'] == 'clear' for _, v in w.diagnostics[n0:]),
        10,
        'sim_plant to clear its e-stop',
    )
    d.find_element('id', 'walk-start').click()
    wait_for(lambda: d.find_element('id', 'walk-state').text == 'walking', 10, 'walking again')
    assert math.isfinite(float(w.diagnostics[-1][1]['loop_rate_hz']))
