"""Hostile inputs at scale against the live simulated graph.

gait_reference and couple_controller run as their installed executables with the shipped
YAML; sim_plant runs in this process so that every set-point its command guard hands to
the simulated regulators is recorded (the plant's ``set_pressure_command``: the device
of the simulated loop).  While the leg walks, a forger on the same domain publishes more
than 10,000 malformed, implausible or badly stamped messages on joint_states,
gait_reference and pressure_command (paced, and in bursts), then 1,000 invalid parameter
changes to each node's set_parameters service, and last a stream of well-formed forged
pressure commands (full-scale flips).  Every set-point must be finite, within
config/safety.yaml's range and (except a vent) within its slew limit, checked here from
the YAML; every node must stay up and keep its loop; every refusal must be counted where
an operator sees it (controller_state, /diagnostics).
"""

import json
import math
import os
import random
import subprocess
import sys
import threading
import time

import pytest
import yaml
from conftest import CONFIG_DIR, REPO_ROOT
from hostile import (
    ParameterAttack,
    ScheduledLike,
    check_setpoints,
    pressure_command,
    safety_yaml,
)

pytestmark = [pytest.mark.live, pytest.mark.timeout(240)]

N_JOINT = 4000
N_REFERENCE = 3000
N_PRESSURE = 3000
N_PARAMETERS = 1000
BURST = 100  # messages in one burst, at the start of every BURST_EVERY
BURST_EVERY = 1000
PACE_S = 0.001  # s between paced messages
AMPLITUDE = 0.7  # gait_reference amplitude_scale
PERIOD_S = 3.0  # and period_s
PLANT_RATE_HZ = 500.0  # sim_plant's step and joint_states rate here


def test_hostile_inputs_at_scale_leave_the_simulated_loop_safe(ctx, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from airgait_bringup.demo import graph_specs
    from airgait_bringup.graph import NodeGraph
    from airgait_common.node_helpers import COMMAND_QOS, STATE_QOS
    from airgait_msgs.msg import CoupleControllerState, MusclePressures
    from airgait_sim.nodes.sim_plant import SimPlantNode

    safety = safety_yaml()
    rng = random.Random(14)
    received = {'nonfinite': 0, 'must_drop': 0}

    class WatchedPlant(SimPlantNode):
        def _on_command(self, msg):
            # Independent of the guard's decision: which commands reached the node's
            # callback, and which of them it must drop (non-finite, or any command while
            # an e-stop is latched).
            nonfinite = not all(math.isfinite(v) for v in msg.pressure_pa)
            received['nonfinite'] += nonfinite
            received['must_drop'] += nonfinite or self.guard.estop_reason is not None
            return super()._on_command(msg)

    # 500 Hz (set-points too): this process also records and checks what it does.
    plant = WatchedPlant(
        context=ctx, parameter_overrides=[Parameter('publish_rate_hz', value=PLANT_RATE_HZ)]
    )
    records = []
    set_command = plant.plant.set_pressure_command

    def record(setpoints):
        records.append((time.monotonic(), tuple(float(v) for v in setpoints)))
        return set_command(setpoints)

    plant.plant.set_pressure_command = record
    forger = rclpy.create_node('forger', context=ctx)
    commands = forger.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
    states, diags = [], {}
    forger.create_subscription(CoupleControllerState, 'controller_state', states.append, STATE_QOS)

    def on_diag(msg):
        for status in msg.status:
            diags[status.name] = (time.monotonic(), {kv.key: kv.value for kv in status.values})

    forger.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    executor = EventsExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(forger)

    def spin_until(predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.002)
            if predicate():
                return True
        return False

    def spin_for(seconds):
        spin_until(lambda: False, seconds)

    def now_s():
        return forger.get_clock().now().nanoseconds * 1e-9

    # A smaller gait keeps the leg clear of the -20 deg hip soft limit, which the couple
    # law at the 2 s cycle reaches now and then on the live graph without any forger
    # (README, harness against live graph): an e-stop here would say nothing of them.
    specs = graph_specs(
        CONFIG_DIR, {'gait_reference': {'amplitude_scale': AMPLITUDE, 'period_s': PERIOD_S}}
    )[:2]
    graph = NodeGraph(specs, str(tmp_path / 'logs'))
    with open(os.path.join(CONFIG_DIR, 'sim_plant.yaml'), encoding='utf-8') as handle:
        params = next(iter(yaml.safe_load(handle).values()))['ros__parameters']
    priority = params['realtime_priority']
    scheduled = ScheduledLike(priority)
    try:
        graph.start()
        scheduled.__enter__()
        assert spin_until(lambda: states and states[-1].commanding, 60.0), (
            graph.dead(),
            states[-1].status if states else None,
            graph.log_tail('couple_controller'),
        )
        spin_for(1.0)
        # 1. Malformed messages on the three topics, paced, with bursts, from a forger
        # process of its own (as an intruder on the network would be).
        env = dict(
            os.environ,
            PYTHONPATH=os.pathsep.join(
                [
                    os.path.join(REPO_ROOT, 'src', p)
                    for p in os.listdir(os.path.join(REPO_ROOT, 'src'))
                ]
                + [os.environ.get('PYTHONPATH', '')]
            ),
        )
        forger_proc = subprocess.Popen(
            [
                sys.executable,
                os.path.join(REPO_ROOT, 'tests', 'hostile.py'),
                '14',
                str(PACE_S),
                str(BURST),
                str(BURST_EVERY),
                str(N_JOINT),
                str(N_REFERENCE),
                str(N_PRESSURE),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        out = []
        threading.Thread(target=lambda: out.extend(forger_proc.stdout), daemon=True).start()
        assert spin_until(lambda: forger_proc.poll() is not None, 60.0), 'forger hung'
        spin_for(0.2)
        line = next((ln for ln in out if ln.startswith('RESULT ')), None)
        assert line, ''.join(out)
        result = json.loads(line[len('RESULT ') :])
        sent, in_bursts = result['sent'], result['in_bursts']
        total = sum(sent.values())
        assert total >= 10_000
        # Counts settle once the controller has stepped on the last of them.
        spin_for(1.0)
        assert not graph.dead(), {n: graph.log_tail(n) for n in graph.dead()}
        last = states[-1]
        print(
            f'{total} hostile messages in {result["seconds"]:.1f} s; controller refused '
            f'{last.joint_states_rejected}/{sent["joint_states"]} joint_states, '
            f'{last.gait_reference_rejected}/{sent["gait_reference"]} gait_reference; '
            f'sim_plant dropped {plant.guard.dropped} of {received["nonfinite"]} '
            f'non-finite commands received ({sent["dropped"]} sent), '
            f'{sent["malformed"]} undecodable never reached it; in bursts {in_bursts}'
        )
        # Every sample the controller received was refused and counted: no more than
        # were sent, and nearly every paced one.  A burst overflows the subscriptions'
        # queues (5 deep for joint_states, 10 for gait_reference; the newest win), and
        # joint_states is best effort by design (SENSOR_QOS), so a paced sample can be
        # lost too while the sim's 500 Hz stream shares that queue (measured: up to 1 %).
        for topic, counted, share in (
            ('joint_states', last.joint_states_rejected, 0.9),
            ('gait_reference', last.gait_reference_rejected, 0.99),
        ):
            paced = sent[topic] - in_bursts.get(topic, 0)
            assert share * paced <= counted <= sent[topic], (topic, paced, counted, last)
        assert last.last_input_rejection.startswith(('joint_states: ', 'gait_reference: '))
        # The guard dropped exactly what it had to of what reached it (all paced
        # non-finite commands at least).  The forgeries may load the machine enough to
        # cost tracking, but the controller refused them and kept commanding.
        # A controller command refused for its stamp (late after a stall past the
        # watchdog, docs/safety.md) is not a forgery: counted apart, and only with a trip.
        late = plant.guard.stale
        assert late == 0 or plant.guard.watchdog_trips > 0, late
        assert plant.guard.dropped - late == received['must_drop'], (
            plant.guard.estop_reason,
            plant.guard.last_problem,
        )
        paced = sent['dropped'] - in_bursts.get('dropped', 0)
        assert 0.99 * paced <= received['nonfinite'] <= sent['dropped'], (paced, received)
        assert last.commanding, last.status
        estop_during_attack = plant.guard.estop_reason
        # 2. Invalid parameter changes, 1,000 per node, each one refused and counted.
        for remote in ('/gait_reference', '/couple_controller', '/sim_plant'):
            attack = ParameterAttack(forger, spin_until, remote)
            results = attack.send(rng, N_PARAMETERS)
            accepted = [(p.name, p.value) for p, r in results if r.successful]
            assert len(results) == N_PARAMETERS and not accepted, (remote, accepted[:5])
            assert all(r.reason for _, r in results)
        assert spin_until(lambda: states[-1].parameter_changes_rejected == N_PARAMETERS, 5.0), (
            states[-1].parameter_changes_rejected
        )
        assert plant.parameter_changes.refused == N_PARAMETERS
        values = {kv.key: kv.value for kv in plant.diagnostic_status().values}
        assert values['parameter_changes_rejected'] == str(N_PARAMETERS)
        t_asked = time.monotonic()
        name = '/gait_reference: gait reference'
        assert spin_until(
            lambda: (
                name in diags
                and diags[name][0] > t_asked
                and diags[name][1]['parameter_changes_rejected'] == str(N_PARAMETERS)
            ),
            5.0,
        ), diags.get(name)
        # 3. Forged well-formed commands (full-scale flips, out of range values) mixed
        # with the controller's: the guard clamps and slews them; an e-stop is allowed.
        for _ in range(2000):
            msg, kind = pressure_command(rng, now_s(), safety)
            if kind in ('dropped', 'malformed'):
                continue
            commands.publish(msg)
            executor.spin_once(timeout_sec=0.0005)
        spin_for(0.5)
        assert not graph.dead(), {n: graph.log_tail(n) for n in graph.dead()}
        # Every node still runs its loop: fresh controller_state and diagnostics.
        n_states, t_check = len(states), time.monotonic()
        assert spin_until(lambda: len(states) > n_states + 20, 5.0)
        assert spin_until(lambda: diags.get(name, (0,))[0] > t_check, 5.0)
        n_records = len(records)
        spin_for(0.2)
        assert len(records) > n_records + 20  # the plant keeps stepping
    finally:
        scheduled.__exit__()
        codes = graph.stop()
        for node in (forger, plant):
            executor.remove_node(node)
            node.destroy_node()
    assert all(code == 0 for code in codes.values()), codes
    bad = check_setpoints(records, safety)
    print(
        f'{len(records)} set-points checked against {os.path.basename(CONFIG_DIR)}/'
        f'safety.yaml: {len(bad)} unsafe; e-stop during the malformed messages: '
        f'{estop_during_attack or "none"}'
    )
    assert len(records) > 10 * PLANT_RATE_HZ and not bad, bad[:5]
