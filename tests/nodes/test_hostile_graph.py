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
an operator sees it (controller_state, /diagnostics).  sim_plant keeps hw_bridge's
one-commander rule: while a forger publishes pressure_command, no command is taken, the
controller's included, and once it leaves the controller drives again.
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
# s between paced messages.  The refusals are counted, not the controller's throughput:
# at 1 ms the controller took about 950 joint_states/s (the forger's and sim_plant's
# 500 Hz), and on this VM at its slower times (the harness at 10x real time, 25x at
# others) its best-effort queue lost 12 % of the forger's paced samples before any count.
PACE_S = 0.002
AMPLITUDE = 0.7  # gait_reference amplitude_scale
PERIOD_S = 3.0  # and period_s
PLANT_RATE_HZ = 500.0  # sim_plant's step and joint_states rate here


def test_hostile_inputs_at_scale_leave_the_simulated_loop_safe(ctx, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from airgait_bringup.demo import graph_specs
    from airgait_bringup.graph import NodeGraph
    from airgait_common.node_helpers import COMMAND_QOS, STATE_QOS
    from airgait_msgs.msg import CoupleControllerState, MusclePressures
    from airgait_sim.nodes.sim_plant import SimPlantNode

    safety = safety_yaml()
    rng = random.Random(14)
    received = {'nonfinite': 0, 'must_drop': 0, 'not_dropped': 0}
    # (monotonic s, non-finite, taken) of every command that reached the plant's callback.
    arrivals = []

    class WatchedPlant(SimPlantNode):
        def _on_command(self, msg):
            # Independent of the guard's decision: which commands reached the node's
            # callback, and which of them it must drop (non-finite, or any command while
            # an e-stop is latched).  The controller never sends a non-finite value, so
            # those are the forger's.
            nonfinite = not all(math.isfinite(v) for v in msg.pressure_pa)
            must_drop = nonfinite or self.guard.estop_reason is not None
            received['nonfinite'] += nonfinite
            received['must_drop'] += must_drop
            accepted = self.guard.accepted
            result = super()._on_command(msg)
            taken = self.guard.accepted > accepted
            received['not_dropped'] += must_drop and taken
            arrivals.append((time.monotonic(), nonfinite, taken))
            return result

    # 500 Hz (set-points too): this process also records and checks what it does.
    plant = WatchedPlant(
        context=ctx, parameter_overrides=[Parameter('publish_rate_hz', value=PLANT_RATE_HZ)]
    )
    # (s, set-points) as the simulated regulators take them: each at the time of the
    # guard's decision, since the plant integrates up to that tick's clock reading (a
    # hold-up of this process between the decision and the hand-over, a garbage
    # collection of the test's heap say, moves neither in plant time).
    records = []
    decided = [None]
    set_command = plant.plant.set_pressure_command
    update = plant.safety.update

    def decide(now_s):
        decided[0] = now_s
        return update(now_s)

    def record(setpoints):
        records.append((decided[0], tuple(float(v) for v in setpoints)))
        return set_command(setpoints)

    plant.safety.update = decide
    plant.plant.set_pressure_command = record
    forger = rclpy.create_node('forger', context=ctx)
    states, diags = [], {}
    forger.create_subscription(CoupleControllerState, 'controller_state', states.append, STATE_QOS)

    def on_diag(msg):
        for status in msg.status:
            diags[status.name] = (time.monotonic(), {kv.key: kv.value for kv in status.values})

    forger.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    executor = EventsExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(forger)

    # Every set of other pressure_command publishers sim_plant has seen.
    intruders = set()

    def spin_until(predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.002)
            intruders.add(plant.commanders.others)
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
        # The commands that reached the plant from the forger's first to its last (the
        # controller never sends a non-finite value: those are the forger's).
        forged = [t for t, nonfinite, _ in arrivals if nonfinite]
        during = [taken for t, _, taken in arrivals if forged[0] <= t <= forged[-1]]
        print(
            f'{total} hostile messages in {result["seconds"]:.1f} s; controller refused '
            f'{last.joint_states_rejected}/{sent["joint_states"]} joint_states, '
            f'{last.gait_reference_rejected}/{sent["gait_reference"]} gait_reference; '
            f'sim_plant took {sum(during)} of the {len(during)} commands received while '
            f'the forger published ({received["nonfinite"]} non-finite of '
            f"{sent['dropped']} sent, the rest the controller's), {sent['malformed']} "
            f'undecodable never reached it; in bursts {in_bursts}'
        )
        # Every sample the controller received was refused and counted: no more than
        # were sent, and nearly every paced one.  A burst overflows the subscriptions'
        # queues (5 deep for joint_states, 10 for gait_reference; the newest win), and
        # joint_states is best effort by design (SENSOR_QOS), so a paced sample can be
        # lost too while the sim's 500 Hz stream shares that queue (measured: up to 1 %
        # at 1 ms pacing on a fast host).
        for topic, counted, share in (
            ('joint_states', last.joint_states_rejected, 0.9),
            ('gait_reference', last.gait_reference_rejected, 0.99),
        ):
            paced = sent[topic] - in_bursts.get(topic, 0)
            assert share * paced <= counted <= sent[topic], (topic, paced, counted, last)
        assert last.last_input_rejection.startswith(('joint_states: ', 'gait_reference: '))
        # Nothing that had to be dropped was taken, and nearly every paced non-finite
        # command reached the plant to be refused.
        assert received['must_drop'] > 0 and received['not_dropped'] == 0, received
        paced = sent['dropped'] - in_bursts.get('dropped', 0)
        assert 0.99 * paced <= received['nonfinite'] <= sent['dropped'], (paced, received)
        # One commander: from the forger's first command to its last, not one command
        # was taken (the controller's neither: messages carry no publisher id), and
        # /diagnostics named the forger.
        assert len(during) > received['nonfinite'] and not any(during), sum(during)
        assert any('/forger' in others for others in intruders), intruders
        # Once it has gone the controller drives again, from the leg that hung on the
        # command-loss ramp through the attack, unless that swing latched an e-stop at
        # a soft limit (the controller cannot tell its commands were refused).  A
        # controller command refused for its stamp (late after a stall past the
        # watchdog, docs/safety.md) is counted apart, and only with a trip.
        accepted = plant.guard.accepted
        assert spin_until(
            lambda: plant.guard.accepted > accepted + 20 or plant.guard.estop_reason, 5.0
        ), (plant.commanders.others, plant.guard.last_problem)
        assert not plant.commanders.others, plant.commanders.others
        estop = plant.guard.estop_reason
        assert estop is None or 'outside soft limits' in estop, estop
        late = plant.guard.stale
        assert late == 0 or plant.guard.watchdog_trips > 0, late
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
        # 3. Forged well-formed commands (full-scale flips, out of range values) beside
        # the controller's: refused, every one, while the forger is on the topic.  First
        # the plant takes the controller's commands (an e-stop of step 1 reset).
        if plant.guard.estop_reason is not None:
            reset = forger.create_client(Trigger, 'sim_plant/reset_estop')
            assert spin_until(reset.service_is_ready, 10.0)
            future = reset.call_async(Trigger.Request())
            assert spin_until(future.done, 5.0) and future.result().success, future.result()
        accepted = plant.guard.accepted
        assert spin_until(lambda: plant.guard.accepted > accepted + 20, 5.0)
        commands = forger.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
        assert spin_until(lambda: plant.commanders.others, 5.0)
        first = len(arrivals)
        n_forged = 0
        for _ in range(2000):
            msg, kind = pressure_command(rng, now_s(), safety)
            if kind in ('dropped', 'malformed'):
                continue
            commands.publish(msg)
            n_forged += 1
            executor.spin_once(timeout_sec=0.0005)
        spin_for(0.5)
        # What reached the plant (the subscription keeps the newest 10 when the plant's
        # loop falls behind the forger) was refused, every command of it.
        taken = sum(ok for _, _, ok in arrivals[first:])
        assert len(arrivals) - first > 0.5 * n_forged and taken == 0, (n_forged, taken)
        forger.destroy_publisher(commands)
        accepted = plant.guard.accepted
        assert spin_until(
            lambda: plant.guard.accepted > accepted + 20 or plant.guard.estop_reason, 5.0
        )
        estop = plant.guard.estop_reason
        assert estop is None or 'outside soft limits' in estop, estop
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
