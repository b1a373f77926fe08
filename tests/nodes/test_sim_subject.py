"""sim_plant with a person in the orthosis: the subject of the offline harness, live."""

import math

import pytest
import rclpy
from conftest import CONFIG_DIR
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

NAME = 's70_bws50'


def _node(ctx, ns, **params):
    from airgait_sim.nodes.sim_plant import SimPlantNode

    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return SimPlantNode(namespace=ns, context=ctx, parameter_overrides=overrides)


def test_subject_is_the_harness_subject_and_follows_the_reference(ctx):
    import os

    from airgait_msgs.msg import GaitReference
    from airgait_sim.harness import build
    from airgait_sim.subject import load_subjects

    subject = load_subjects(os.path.join(CONFIG_DIR, 'subjects.yaml'))[NAME]
    node = _node(ctx, '/subj', subject=NAME)
    empty = _node(ctx, '/nosubj')
    peer = rclpy.create_node('peer', namespace='/subj', context=ctx)
    pub = peer.create_publisher(GaitReference, 'gait_reference', 10)
    executor = SingleThreadedExecutor(context=ctx)
    for n in (node, empty, peer):
        executor.add_node(n)
    try:
        # The body of the harness's plant with this subject (no mismatch: the subject is
        # the truth), and not the empty orthosis's.
        _, plant, _ = build(CONFIG_DIR, seed=1, subject=subject)
        live, offline = node.plant.dynamics.params, plant.dynamics.params
        for seg in ('thigh', 'shank'):
            a, b = getattr(live, seg), getattr(offline, seg)
            assert (a.mass_kg, a.length_m, a.com_m, a.inertia_com_kgm2) == (
                b.mass_kg,
                b.length_m,
                b.com_m,
                b.inertia_com_kgm2,
            )
        # The empty orthosis's model lumps in a 70 kg leg without its foot; the subject's
        # shank has the foot ("leg and foot", Winter), its COM 5-8 cm further down.
        assert live.shank.com_m > empty.plant.dynamics.params.shank.com_m + 0.05
        assert empty.plant.subject is None and node.plant.subject is not None
        treadmill = node.plant.subject.treadmill
        assert treadmill.belt_speed_m_s == 0.0
        # The treadmill runs at the reference's gait speed; a corrupt sample changes nothing.
        for phase, period in ((0.2, 1.25), (math.nan, 2.0), (0.3, -1.0)):
            msg = GaitReference()
            msg.phase, msg.period_s = phase, period
            pub.publish(msg)
        want = -treadmill.params.stride_length_m / 1.25
        assert spin_until(executor, lambda: treadmill.belt_speed_m_s != 0.0, 10.0)
        spin_until(executor, lambda: False, 0.3)
        assert treadmill.belt_speed_m_s == pytest.approx(want, rel=1e-12)
        assert -1.0 < want < -0.2  # backward, at a walking speed (m/s)
    finally:
        for n in (node, empty, peer):
            executor.remove_node(n)
            n.destroy_node()


def test_unknown_subject_stops_the_start_with_the_names_it_knows(ctx):
    from airgait_common.node_helpers import StartupError

    with pytest.raises(StartupError, match=r"subject 'nobody' is not in .*s70_bws50"):
        _node(ctx, '/nobody', subject='nobody')
