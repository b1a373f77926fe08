"""Test set-up: import the packages from src/ so tests always exercise the sources.

Tests under tests/nodes also need the built workspace (`make test` sources ./activate).
The run holds a ROS domain id of its own (``airgait_bringup.domain``: 1-101, locked for
the life of the run, an explicit ``ROS_DOMAIN_ID`` honoured) so another graph or another
test run on this machine cannot leak into its nodes.

Markers (pytest.ini): ``live`` starts ROS nodes or an rclpy context, ``timing`` runs
against the wall clock (real-time processes, timeouts of a device link).  Each such test
carries a ``timeout`` marker: a hang ends as a failure naming the test, never as a stuck
run.  ``make test-fast`` runs neither, ``make test-live`` runs both.
"""

import os
import re
import sys

import pytest
from hypothesis import settings

# realpath: each package's test/ reaches these tests through a symlink (colcon test).
_ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
for _pkg in (
    'airgait_common',
    'airgait_control',
    'airgait_sim',
    'airgait_hw',
    'airgait_bringup',
):
    _path = os.path.join(_ROOT, 'src', _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)

REPO_ROOT = _ROOT
CONFIG_DIR = os.path.join(_ROOT, 'config')

from airgait_bringup.domain import DomainBusyError, claim_domain_id  # noqa: E402

try:
    # Held (the open lock file) until this process exits.
    DOMAIN = claim_domain_id()
except (DomainBusyError, ValueError) as _exc:
    raise pytest.UsageError(f'no ROS domain for this test run: {_exc}') from None
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN.domain_id)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
REAL_TIME_MARKS = ('live', 'timing')

try:
    import airgait_msgs.msg  # noqa: F401

    _WORKSPACE_PROBLEM = None
except ImportError as exc:  # only outside `make test`
    _WORKSPACE_PROBLEM = str(exc)


@pytest.fixture(autouse=True)
def _require_workspace(request):
    """Fail (never skip) a ROS test when the workspace is not built and sourced."""
    if _WORKSPACE_PROBLEM and 'tests/nodes' in os.path.realpath(str(request.node.fspath)):
        pytest.fail(
            f'airgait_msgs not importable ({_WORKSPACE_PROBLEM}): run `make test` '
            'or `make build && source ./activate`'
        )


# Node-parameter style names of the safety rules -> their place in config/safety.yaml.
SAFETY_KEYS = {
    'min_pressure_pa': ('pressure', 'min_pa'),
    'max_pressure_pa': ('pressure', 'max_pa'),
    'safe_pressure_pa': ('pressure', 'safe_pa'),
    'max_slew_pa_per_s': ('pressure', 'max_slew_pa_per_s'),
    'watchdog_timeout_s': ('watchdog_timeout_s',),
    'update_rate_hz': ('update_rate_hz',),
    'command_loss_ramp_pa_per_s': ('command_loss_ramp_pa_per_s',),
    'max_command_age_s': ('max_command_age_s',),
    'hip_min_rad': ('soft_limits_rad', 'hip_min'),
    'hip_max_rad': ('soft_limits_rad', 'hip_max'),
    'knee_min_rad': ('soft_limits_rad', 'knee_min'),
    'knee_max_rad': ('soft_limits_rad', 'knee_max'),
}


def write_safety_config(folder, **changes):
    """A copy of the shipped safety.yaml in ``folder`` with ``changes``; its path."""
    import tempfile

    import yaml

    with open(os.path.join(CONFIG_DIR, 'safety.yaml'), encoding='utf-8') as fh:
        doc = yaml.safe_load(fh)
    for name, value in changes.items():
        *parents, leaf = SAFETY_KEYS[name]
        node = doc
        for key in parents:
            node = node[key]
        node[leaf] = value
    folder = folder or tempfile.mkdtemp(prefix='airgait-safety-')
    path = os.path.join(str(folder), 'safety.yaml')
    with open(path, 'w', encoding='utf-8') as fh:
        yaml.safe_dump(doc, fh)
    return path


class SlowHost:
    """A clock for mode mpc on which every step takes ``solve_s`` (s): a host too slow for
    the QP.  Each ``PredictiveCoupleLaw.command`` reads it twice (start and end)."""

    def __init__(self, solve_s):
        self.solve_s = solve_s
        self.now = 0.0
        self.reads = 0

    def __call__(self):
        self.reads += 1
        if self.reads % 2 == 0:
            self.now += self.solve_s
        return self.now


# Hypothesis draws the same examples on every run (a seed from each test), so the suite is
# deterministic; a failure it finds once is found on every run until it is fixed.
settings.register_profile('airgait', derandomize=True, database=None)
settings.load_profile('airgait')


def pytest_configure(config):
    """The markers of every lane, here so that `make test` and `colcon test` share them."""
    config.addinivalue_line(
        'markers',
        'live: starts ROS nodes or an rclpy context (needs the built workspace; `make test-live`)',
    )
    config.addinivalue_line(
        'markers', 'timing: runs against the wall clock: real-time processes, device-link timeouts'
    )
    for name, what in OPT_IN_MARKS.items():
        config.addinivalue_line('markers', f'{name}: opt-in, {what}')


#: Tests that need what a machine may lack; collected only when ``-m`` names their marker
#: (their own make target), and then they fail, not skip, where it is missing.
OPT_IN_MARKS = {
    'two_hosts': 'root and network namespaces, make test-two-hosts',
    'ni_driver': "NI's NI-DAQmx driver and its simulated devices, make test-ni-driver",
    'console_bench': "the console page's refresh rate and lag in a browser, make bench-console",
}


def _marks_asked(config):
    """The names in ``-m``'s expression: an opt-in test is collected when its mark is one."""
    return set(re.findall(r'\w+', config.option.markexpr or ''))


def pytest_report_header(config):
    how = 'from the environment' if DOMAIN.explicit else 'claimed'
    asked = _marks_asked(config)
    left_out = [f'{name} ({what})' for name, what in OPT_IN_MARKS.items() if name not in asked]
    return [
        f'ROS_DOMAIN_ID={DOMAIN.domain_id} ({how}, LOCALHOST discovery)',
        'opt-in tests not collected: ' + '; '.join(left_out) if left_out else 'opt-in: all',
    ]


def pytest_collection_modifyitems(config, items):
    """Opt-in tests are deselected unless asked for; a live or timing test without its own
    timeout is a collection error."""
    asked = _marks_asked(config)
    kept, dropped = [], []
    for item in items:
        opt_in = [m for m in OPT_IN_MARKS if item.get_closest_marker(m)]
        (dropped if opt_in and not asked.intersection(opt_in) else kept).append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept
    missing = [
        item.nodeid
        for item in items
        if any(item.get_closest_marker(m) for m in REAL_TIME_MARKS)
        and item.get_closest_marker('timeout') is None
    ]
    if missing:
        raise pytest.UsageError(
            'live/timing tests without a timeout marker: ' + ', '.join(missing)
        )


@pytest.fixture
def ctx():
    """A fresh rclpy context for an in-process node test, shut down after it."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def flat(*values):
    """``(Reference, Measured)`` of one control step from its floats, in the message order.

    q_hip_ref, q_knee_ref, qd_hip_ref, qd_knee_ref, qdd_hip_ref, qdd_knee_ref, then q_hip,
    q_knee and optionally qd_hip, qd_knee: what the model tests write inline.
    """
    from airgait_control.model.inputs import Measured, Reference

    return Reference(*values[:6]), Measured(*values[6:])
