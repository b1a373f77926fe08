"""A graph the tools start claims its ROS domain: a second graph on it is refused."""

import os
import pathlib
import subprocess
import sys
import tempfile

import pytest
from conftest import REPO_ROOT

from airgait_bringup import domain as dom
from airgait_bringup.graph import NodeGraph
from airgait_common.errors import ConfigError

ENV = dict(
    os.environ,
    PYTHONPATH=os.pathsep.join(
        [str(pathlib.Path(REPO_ROOT, 'src', p)) for p in ('airgait_bringup', 'airgait_common')]
        + [os.environ.get('PYTHONPATH', '')]
    ),
)


class _Spec:
    """A node that would only print: the graph must not get as far as starting it."""

    name = 'echo'

    def command(self):
        return [sys.executable, '-c', 'print("started")']


def _python(code, **kwargs):
    return subprocess.Popen(
        [sys.executable, '-c', code], env=ENV, text=True, stdout=subprocess.PIPE, **kwargs
    )


def test_the_shells_domain_is_claimed_and_zero_without_one(tmp_path):
    lock_dir = str(tmp_path)
    claim = dom.claim_graph_domain({}, lock_dir)
    # ROS's default domain, where `ros2 topic echo` in another shell looks.
    assert claim.domain_id == 0 and claim.handle is not None
    assert dom.holder(0, lock_dir) == str(os.getpid())
    assert dom.claim_graph_domain({'ROS_DOMAIN_ID': '42'}, lock_dir).domain_id == 42
    with pytest.raises(ConfigError, match='not an integer'):
        dom.claim_graph_domain({'ROS_DOMAIN_ID': 'lab'}, lock_dir)


def test_a_second_graph_is_refused_and_a_tool_started_by_the_holder_shares(tmp_path, monkeypatch):
    lock_dir = str(tmp_path)
    # Another graph (another terminal's demo) holds domain 9 for as long as it runs.
    holder = _python(
        'import sys; from airgait_bringup.domain import claim_graph_domain as c; '
        f'c({{"ROS_DOMAIN_ID": "9"}}, {lock_dir!r}); print("held", flush=True); '
        'sys.stdin.read()',
        stdin=subprocess.PIPE,
    )
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(dom.DomainBusyError, match=f'pid {holder.pid}'):
            dom.claim_graph_domain({'ROS_DOMAIN_ID': '9'}, lock_dir)
        # Nothing starts: the refusal comes before the first node.
        monkeypatch.setattr(tempfile, 'tempdir', lock_dir)  # where the graph's lock lies
        graph = NodeGraph([_Spec()], str(tmp_path / 'logs'), env={'ROS_DOMAIN_ID': '9'})
        with pytest.raises(dom.DomainBusyError, match='another AIRGAIT graph'):
            graph.start()
        assert graph.procs == {} and not (tmp_path / 'logs').exists()
    finally:
        holder.communicate('', timeout=30)
    # A tool this process starts (a demo under a test run that holds the domain) shares
    # it, while one this process did not start is refused.
    mine = dom.claim_graph_domain({'ROS_DOMAIN_ID': '11'}, lock_dir)
    assert mine.handle is not None
    child = _python(
        'from airgait_bringup.domain import claim_graph_domain as c; '
        f'print(c({{"ROS_DOMAIN_ID": "11"}}, {lock_dir!r}).handle is None)'
    )
    assert child.communicate(timeout=30)[0].strip() == 'True'
    assert child.returncode == 0
