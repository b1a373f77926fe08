"""The shipped SROS2 policy says what docs/safety.md (H4) says: one commander, one consumer.

The DDS security plugins are not in the PyPI Fast DDS, so the policy cannot be enforced
here; what it allows is checked from the file itself.
"""

import os
import xml.etree.ElementTree as ET

import pytest
from conftest import CONFIG_DIR

POLICY = os.path.join(CONFIG_DIR, 'sros2', 'policy.xml')


def _grants():
    """(enclave, node, kind, name) for every allowed topic and service."""
    root = ET.parse(POLICY).getroot()
    assert root.tag == 'policy' and root.get('version') == '0.2.0'
    out = []
    for enclave in root.iter('enclave'):
        for profile in enclave.iter('profile'):
            for group in profile:
                for kind in ('publish', 'subscribe', 'reply', 'request'):
                    if group.get(kind) == 'ALLOW':
                        out += [
                            (enclave.get('path'), profile.get('node'), kind, item.text)
                            for item in group
                        ]
    return out


def test_only_the_controller_publishes_and_only_the_bridge_takes_pressure_command():
    grants = _grants()
    pubs = {
        node for _, node, kind, name in grants if kind == 'publish' and name == 'pressure_command'
    }
    subs = {
        node
        for _, node, kind, name in grants
        if kind == 'subscribe' and name == 'pressure_command'
    }
    assert pubs == {'couple_controller'} and subs == {'hw_bridge'}


@pytest.mark.parametrize('service', ['estop', 'reset_estop', 'change_state'])
def test_the_bridge_services_answer_only_the_console(service):
    grants = _grants()
    servers = {node for _, node, kind, name in grants if kind == 'reply' and name == f'~{service}'}
    callers = {
        enclave
        for enclave, _, kind, name in grants
        if kind == 'request' and name == f'hw_bridge/{service}'
    }
    assert servers == {'hw_bridge'} and callers == {'/airgait/console'}


def test_every_enclave_is_one_of_the_graph_and_the_policy_ships():
    enclaves = {enclave for enclave, *_ in _grants()}
    assert enclaves == {
        '/airgait/gait_reference',
        '/airgait/couple_controller',
        '/airgait/hw_bridge',
        '/airgait/console',
    }
    setup = open(
        os.path.join(CONFIG_DIR, '..', 'src', 'airgait_bringup', 'setup.py'), encoding='utf-8'
    ).read()
    assert "glob('config/sros2/*.xml')" in setup
