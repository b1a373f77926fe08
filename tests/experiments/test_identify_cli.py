"""`airgait subject` and `airgait identify` on harness recordings: outputs and bad input."""

import os

import pytest
from conftest import CONFIG_DIR

from airgait_bringup.bag import write_trace_bag
from airgait_bringup.cli import main
from airgait_control.model.params import load_model
from airgait_sim.harness import build, run_closed_loop
from airgait_sim.subject import load_subjects


@pytest.fixture(scope='module')
def walk(tmp_path_factory):
    """A 62 s recorded walk of the 70 kg subject under the table model."""
    tmp = tmp_path_factory.mktemp('walk')
    table = tmp / 'table.yaml'
    assert (
        main(
            [
                'subject',
                '--mass-kg',
                '70',
                '--height-m',
                '1.75',
                '--bws',
                '0.5',
                '--stance-feedback-only',
                '--out',
                str(table),
            ]
        )
        == 0
    )
    config = load_subjects(os.path.join(CONFIG_DIR, 'subjects.yaml'))['s70_bws50']
    law, plant, params = build(CONFIG_DIR, seed=2, subject=config, model_path=str(table))
    trace = run_closed_loop(law, plant, 62.0, period_s=2.0, control_rate_hz=params['rate_hz'])
    write_trace_bag(tmp / 'bag', trace)
    return tmp, table, trace


def test_subject_writes_a_model_the_controller_loads(tmp_path):
    out = tmp_path / 'subject.yaml'
    assert (
        main(
            ['subject', '--mass-kg', '82', '--height-m', '1.83', '--bws', '0.4', '--out', str(out)]
        )
        == 0
    )
    model = load_model(str(out))
    # Winter: thigh 0.245 H, 0.100 M (+ the orthosis's 1.5 kg link).
    assert model.leg.thigh.length_m == pytest.approx(0.245 * 1.83, abs=1e-3)
    assert model.leg.thigh.mass_kg == pytest.approx(8.2 + 1.5, abs=1e-3)
    stance = model.dynamics.stance
    assert stance.unsupported_load_n == pytest.approx(0.6 * 82 * 9.81, rel=1e-3)
    assert stance.friction_coefficient == 0.0  # friction is left to the feedback


@pytest.mark.parametrize(
    'argv',
    [
        ['--mass-kg', '182', '--height-m', '1.83'],
        ['--mass-kg', '70', '--height-m', '2.40'],
        ['--mass-kg', '70', '--height-m', '1.75', '--bws', '1.5'],
    ],
)
def test_subject_refuses_out_of_range(tmp_path, capsys, argv):
    out = tmp_path / 'bad.yaml'
    assert main(['subject', *argv, '--out', str(out)]) == 2
    assert not out.exists()
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('airgait subject: ')


def test_identify_writes_a_loadable_model(walk, capsys):
    tmp, table, _ = walk
    out = tmp / 'identified.yaml'
    assert main(['identify', str(tmp / 'bag'), '--model', str(table), '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'identified in' in text
    model = load_model(str(out))
    assert model.dynamics.passive is not None
    assert model.raw['identification']['samples'] > 10000
    law, plant, _ = build(CONFIG_DIR, seed=1, model_path=str(out))  # the harness runs it
    assert law.dynamics is model.dynamics or law.dynamics.params == model.leg


def test_identify_bad_input(walk, tmp_path, capsys):
    tmp, table, trace = walk
    cases = []
    other = tmp_path / 'other'
    write_trace_bag(other, trace, joint_topic='/elsewhere', command_topic='/not_commands')
    cases.append((other, 'no joint_states or pressure_command'))
    short = tmp_path / 'short'
    from airgait_sim.harness import Trace

    write_trace_bag(short, Trace(trace.data[:1000], trace.period_s, trace.ramp_s, 200.0))
    cases.append((short, 'too short'))
    cases.append((tmp_path / 'missing', 'no such bag'))
    for bag, reason in cases:
        out = tmp_path / 'model.yaml'
        assert main(['identify', str(bag), '--model', str(table), '--out', str(out)]) == 2
        assert not out.exists()
        lines = capsys.readouterr().out.strip().splitlines()
        assert len(lines) == 1 and reason in lines[0], lines
    saturated = tmp_path / 'saturated'
    data = trace.data.copy()
    data[:, 9] = 6.0e5
    write_trace_bag(saturated, Trace(data, trace.period_s, trace.ramp_s, 200.0))
    assert (
        main(
            ['identify', str(saturated), '--model', str(table), '--out', str(tmp_path / 'm.yaml')]
        )
        == 2
    )
    assert 'saturated' in capsys.readouterr().out
    assert not (tmp_path / 'm.yaml').exists()
