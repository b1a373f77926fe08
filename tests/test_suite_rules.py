"""The suite's own rules: every test that runs in real time is marked and bounded in time."""

import ast
import os
import pathlib
import re

import pytest
from conftest import DOMAIN, REPO_ROOT

from airgait_bringup import domain as dom

TESTS = pathlib.Path(REPO_ROOT, 'tests')
# What starts ROS nodes, an rclpy context or a real-time device emulator.
REAL_TIME = re.compile(
    r'import rclpy|from rclpy|rclpy\.|start_bridge|start_walker|run_live|'
    r'\bEmulator\(|DaqEmulator|rig_factory|LiveBench|_run_then_sigterm|'
    r"cli', 'demo"
)
MARKED = re.compile(r'pytest\.mark\.(live|timing)\b')


def _modules():
    return sorted(p for p in TESTS.rglob('test_*.py') if p.name != 'test_suite_rules.py')


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(TESTS)))
def test_real_time_modules_are_marked(path):
    text = path.read_text(encoding='utf-8')
    if REAL_TIME.search(text):
        assert MARKED.search(text), f'{path.name} runs in real time: mark it live or timing'


def _while_true_loops(path):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.While) and isinstance(node.test, ast.Constant) and node.test.value:
            yield node.lineno


@pytest.mark.parametrize(
    'path', [*_modules(), *TESTS.rglob('hwtest.py')], ids=lambda p: str(p.relative_to(TESTS))
)
def test_no_endless_loop_in_tests(path):
    assert not list(_while_true_loops(path)), f'{path.name}: `while True` in a test'


def test_the_run_holds_its_domain_id_within_the_documented_range():
    assert 0 <= DOMAIN.domain_id <= 101
    assert os.environ['ROS_DOMAIN_ID'] == str(DOMAIN.domain_id)
    assert dom.holder(DOMAIN.domain_id) == str(os.getpid())


def test_concurrent_claims_get_different_ids_and_explicit_ids_are_honoured(tmp_path):
    import subprocess
    import sys

    lock_dir = str(tmp_path)
    first = dom.claim_domain_id({}, lock_dir)
    # Another process (another `make test`) cannot take the same id while this one lives.
    code = (
        'import sys; from airgait_bringup.domain import claim_domain_id as c; '
        f'print(c({{}}, {lock_dir!r}).domain_id)'
    )
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(
            [
                str(pathlib.Path(REPO_ROOT, 'src', 'airgait_bringup')),
                os.environ.get('PYTHONPATH', ''),
            ]
        ),
    )
    other = subprocess.run(
        [sys.executable, '-c', code],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=True,
    )
    second = int(other.stdout)
    assert second != first.domain_id and 1 <= second <= 101
    # An explicit id already held by another process is refused with the holder named.
    code = (
        'from airgait_bringup.domain import claim_domain_id as c\n'
        'try:\n'
        f'    c({{"ROS_DOMAIN_ID": "{first.domain_id}"}}, {lock_dir!r})\n'
        'except Exception as e:\n'
        '    print(type(e).__name__, e)\n'
    )
    refused = subprocess.run(
        [sys.executable, '-c', code],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=True,
    ).stdout
    assert refused.startswith('DomainBusyError') and str(os.getpid()) in refused
    # A free explicit id is taken as given; a bad one is an error.
    assert dom.claim_domain_id({'ROS_DOMAIN_ID': '7'}, lock_dir).domain_id == 7
    with pytest.raises(ValueError, match='not an integer'):
        dom.claim_domain_id({'ROS_DOMAIN_ID': 'seven'}, lock_dir)
    # When the holder ends, however it ends, its id is free again.
    first.handle.close()
    assert (
        dom.claim_domain_id({'ROS_DOMAIN_ID': str(first.domain_id)}, lock_dir).domain_id
        == first.domain_id
    )
