"""The controller's input checks: what a forged or corrupted sample is refused for."""

import math

import pytest

from airgait_control.model.gaps import ReferencePoint
from airgait_control.model.input_checks import (
    MAX_STAMP_AHEAD_S,
    RejectionCount,
    check_joint_sample,
    check_reference_sample,
)

NOW = 1000.0
LIMITS = (-0.35, 1.05, -0.09, 1.75)  # config/safety.yaml's soft limits, rad


def test_joint_sample_maps_names_in_any_order():
    assert check_joint_sample(['hip', 'knee'], [0.1, 0.2], NOW, None, NOW) == (0.1, 0.2)
    assert check_joint_sample(['knee', 'ankle', 'hip'], [0.2, 9.0, 0.1], NOW, NOW - 1, NOW) == (
        0.1,
        0.2,
    )


@pytest.mark.parametrize(
    'names, positions, stamp, last, why',
    [
        (['hip'], [0.1], NOW, None, 'need hip and knee'),
        (['hip', 'hip', 'knee'], [0.1, 0.1, 0.2], NOW, None, 'need hip and knee'),
        (['HIP', 'knee'], [0.1, 0.2], NOW, None, 'need hip and knee'),
        (['hip', 'knee'], [0.1], NOW, None, '1 positions for 2 names'),
        (['hip', 'knee'], [], NOW, None, '0 positions'),
        (['hip', 'knee'], [math.nan, 0.2], NOW, None, 'non-finite hip'),
        (['hip', 'knee'], [0.1, -math.inf], NOW, None, 'non-finite knee'),
        (['hip', 'knee'], [1e300, 0.2], NOW, None, 'beyond one potentiometer turn'),
        (['hip', 'knee'], [0.1, -3.2], NOW, None, 'beyond one potentiometer turn'),
        (['hip', 'knee'], [0.1, 0.2], NOW - 0.001, NOW, 'out of order'),
        (['hip', 'knee'], [0.1, 0.2], NOW + MAX_STAMP_AHEAD_S + 0.01, None, 'in the future'),
        (['hip', 'knee'], [0.1, 0.2], math.nan, None, 'stamp is not finite'),
    ],
)
def test_joint_sample_refusals(names, positions, stamp, last, why):
    problem = check_joint_sample(names, positions, stamp, last, NOW)
    assert isinstance(problem, str) and why in problem


def test_joint_sample_equal_stamp_and_small_lead_accepted():
    assert check_joint_sample(['hip', 'knee'], [0.1, 0.2], NOW, NOW, NOW) == (0.1, 0.2)
    ahead = NOW + 0.5 * MAX_STAMP_AHEAD_S
    assert check_joint_sample(['hip', 'knee'], [0.1, 0.2], ahead, NOW, NOW) == (0.1, 0.2)


def _point(**changes):
    values = {
        'phase': 0.3,
        'period_s': 2.0,
        'q': (0.2, 0.5),
        'qd': (1.0, -2.0),
        'qdd': (10.0, -40.0),
    }
    values.update(changes)
    return ReferencePoint(**values)


def test_reference_sample_accepted():
    assert check_reference_sample(_point(), NOW, NOW - 0.005, NOW, LIMITS) is None


@pytest.mark.parametrize(
    'point, stamp, why',
    [
        (_point(phase=math.nan), NOW, 'non-finite'),
        (_point(qdd=(math.inf, 0.0)), NOW, 'non-finite'),
        (_point(phase=-0.1), NOW, 'phase'),
        (_point(phase=7.0), NOW, 'phase'),
        (_point(period_s=-2.0), NOW, 'period'),
        (_point(period_s=1e-9), NOW, 'period'),
        (_point(period_s=1e9), NOW, 'period'),
        (_point(q=(-0.36, 0.5)), NOW, 'hip reference'),
        (_point(q=(0.2, 1.76)), NOW, 'knee reference'),
        (_point(q=(0.2, 1e12)), NOW, 'knee reference'),
        (_point(qd=(31.0, 0.0)), NOW, 'hip reference rate'),
        (_point(qdd=(0.0, -3001.0)), NOW, 'knee reference acceleration'),
        (_point(), NOW - 0.1, 'out of order'),
        (_point(), NOW + 3600.0, 'in the future'),
    ],
)
def test_reference_sample_refusals(point, stamp, why):
    problem = check_reference_sample(point, stamp, NOW - 0.05, NOW, LIMITS)
    assert problem is not None and why in problem


def test_rejection_count_per_input_with_the_last_reason():
    count = RejectionCount()
    count.refuse('joint_states', 'a')
    count.refuse('joint_states', 'b')
    count.refuse('gait_reference', 'c')
    assert count.counts == {'joint_states': 2, 'gait_reference': 1}
    assert count.last_reason == 'gait_reference: c'
