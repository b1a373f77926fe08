"""Recording completeness: a recording checked against the publishers' own counters.

The synthetic streams below are built as the graph publishes them (sim_plant counting
joint_states onto /diagnostics, couple_controller numbering controller_state and stamping
each command with its sample), so what is left out of them is known exactly.
"""

from types import SimpleNamespace as NS

import pytest

from airgait_bringup.bag_check import COUNTER_KEY, format_losses, recording_losses


def _stamp(ns):
    return NS(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _graph_streams(seconds=3):
    """1 kHz joint_states, 200 Hz commands and states, 2 Hz diagnostics with the counter."""
    joint, cmd, state, diag = [], [], [], []
    published = 0
    for tick in range(seconds * 1000):
        t = 1_000_000_000 + tick * 1_000_000
        joint.append((t, NS(header=NS(stamp=_stamp(t)))))
        published += 1
        if tick % 5 == 0:
            step = tick // 5 + 1
            cmd.append((t + 300_000, NS(header=NS(stamp=_stamp(t)))))
            state.append(
                (
                    t + 310_000,
                    NS(
                        header=NS(stamp=_stamp(t + 300_000)),
                        step=step,
                        commanding=True,
                        joint_state_stamp=_stamp(t),
                    ),
                )
            )
        if tick % 500 == 250:
            values = [
                NS(key='loop_rate_hz', value='1000.0'),
                NS(key=COUNTER_KEY, value=str(published)),
            ]
            diag.append(
                (t + 400_000, NS(header=NS(stamp=_stamp(t + 400_000)), status=[NS(values=values)]))
            )
    return {
        '/joint_states': joint,
        '/pressure_command': cmd,
        '/controller_state': state,
        '/diagnostics': diag,
    }


def test_a_complete_recording_loses_nothing():
    losses = recording_losses(_graph_streams())
    # Diagnostics at ticks 250, 750, ..., 2750: 2500 samples published between the first
    # and the last; every step from 1 to 600 numbered.
    assert losses['joint_states'] == {
        'published': 2500,
        'recorded': 2500,
        'lost': 0,
        'window_s': pytest.approx(2.5),
    }
    assert losses['controller_state']['published'] == 600
    assert losses['controller_state']['lost'] == 0
    assert losses['pressure_command'] == {
        'published': 600,
        'recorded': 600,
        'lost': 0,
        'window_s': pytest.approx(2.995),
    }
    assert losses['recording_s'] == pytest.approx(2.999)  # first to last sample
    assert '0 lost' in format_losses(losses)


def test_every_kind_of_loss_is_counted():
    topics = _graph_streams()
    # Drop 7 samples inside the counted window, 2 states and 3 commands mid-stream, and
    # 9 samples before the first diagnostics message (outside the window: not counted).
    topics['/joint_states'] = [
        m for i, m in enumerate(topics['/joint_states']) if not (1000 <= i < 1007 or i < 9)
    ]
    topics['/controller_state'] = [
        m for m in topics['/controller_state'] if m[1].step not in (100, 101)
    ]
    commands = topics['/pressure_command']
    topics['/pressure_command'] = commands[:300] + commands[303:]
    losses = recording_losses(topics)
    assert losses['joint_states']['lost'] == 7
    assert losses['controller_state'] == {
        'published': 600,
        'recorded': 598,
        'lost': 2,
        'window_s': pytest.approx(2.995),
    }
    # The commands of the two missing states cannot be asked for; the three are.
    assert losses['pressure_command']['published'] == 598
    assert losses['pressure_command']['lost'] == 3


def test_joint_states_subscribed_after_diagnostics_is_checked_from_its_first_sample():
    # The recorder matched /diagnostics 0.4 s before joint_states (it subscribes to each
    # topic as it discovers it): the samples published before that are not losses.  The
    # window is then ticks 750 to 2750 (the first diagnostics within the recorded samples).
    topics = _graph_streams()
    topics['/joint_states'] = topics['/joint_states'][650:]
    losses = recording_losses(topics)
    assert losses['joint_states'] == {
        'published': 2000,
        'recorded': 2000,
        'lost': 0,
        'window_s': pytest.approx(2.0),
    }
    # A loss inside that window still counts.
    topics['/joint_states'] = topics['/joint_states'][:500] + topics['/joint_states'][505:]
    assert recording_losses(topics)['joint_states']['lost'] == 5
    # Fewer than two counters within the samples: not checked, and it says why.
    topics['/joint_states'] = topics['/joint_states'][:300]
    assert 'within the recorded joint_states' in recording_losses(topics)['joint_states']


def test_what_cannot_be_checked_says_why():
    topics = _graph_streams()
    del topics['/diagnostics']
    losses = recording_losses(topics)
    assert 'diagnostics' in losses['joint_states']
    assert 'not checked' in format_losses(losses)
    assert isinstance(recording_losses({})['controller_state'], str)
