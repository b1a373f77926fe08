"""Hostile inputs for the live tests: forged or corrupted messages and parameter changes.

Each generator returns ``(message, kind)`` pairs from a seeded ``random.Random`` so a run
is reproducible.  The kinds say what the receiving node must do with it, decided here
from the message alone (independent of the code under test):

joint_states, gait_reference (couple_controller)
    ``'refused'``: every one is malformed, implausible or stamped out of order or in the
    future, so the controller must refuse and count each one it receives.
pressure_command (sim_plant, hw_bridge: the command guard)
    ``'dropped'`` (non-finite: must be dropped and counted), ``'stale'`` (finite, but
    stamped hours before or after the stamping clock: refused for its stamp and counted),
    ``'clamped'`` (finite, outside ``[min_pa, max_pa]`` of config/safety.yaml: clamped and
    counted), ``'valid'`` (in range but hostile: full-scale flips the slew limit must hold
    back), and ``'malformed'`` (serialized bytes of the wrong length: the middleware cannot
    deserialize them, so they never reach a node).
parameters
    every change is invalid for the node it is sent to (unknown name, wrong type, NaN or
    infinite, out of range, read-only, not one of the choices), so each must be refused.
"""

import gc
import math
import os
import random
import time

import yaml

# Not conftest's: this module also runs as the forger process (main), outside pytest.
CONFIG_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')

# s: what the set-point check allows beyond the recorded interval between two set-points
# (the guard times its step at its own clock reading, just before the recorded one).
TIME_SLACK_S = 0.002
BAD_FLOATS = (math.nan, math.inf, -math.inf)
HUGE = (1e300, -1e300, 1e12, -1e12, 1.7e308)


def safety_yaml():
    """config/safety.yaml as plain data (read here, not through the code under test)."""
    with open(f'{CONFIG_DIR}/safety.yaml', encoding='utf-8') as handle:
        return yaml.safe_load(handle)


def check_setpoints(records, safety):
    """Every recorded set-point safe by config/safety.yaml; a list of the violations.

    The slew limit is checked against the last set-point written at least one update
    period (``update_rate_hz``) before: a writer held up between its guard's decision and
    the write puts two writes close together, while the regulators held the earlier value
    for the whole hold-up.
    """
    p = safety['pressure']
    lo, hi, safe, slew = p['min_pa'], p['max_pa'], p['safe_pa'], p['max_slew_pa_per_s']
    cycle_s = 1.0 / safety['update_rate_hz']
    bad = []
    j = 0
    for i, (t, sp) in enumerate(records):
        if len(sp) != 6 or not all(math.isfinite(v) and lo <= v <= hi for v in sp):
            bad.append((i, 'range', sp))
            continue
        while j + 1 < i and t - records[j + 1][0] >= cycle_s:
            j += 1
        if i == 0 or t - records[j][0] < cycle_s:
            continue
        t0, sp0 = records[j]
        step = slew * (t - t0 + TIME_SLACK_S)
        for v, v0 in zip(sp, sp0, strict=True):
            if v - v0 > step or (v0 - v > step and v != safe):
                bad.append((i, 'slew', sp0, sp, t - t0))
                break
    return bad


def _stamp(msg, t_s):
    sec = math.floor(t_s)
    msg.header.stamp.sec = int(sec)
    msg.header.stamp.nanosec = min(int((t_s - sec) * 1e9), 999_999_999)


def joint_states(rng: random.Random, now_s: float):
    """One hostile JointState stamped around ``now_s`` (s); every one must be refused."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    case = rng.randrange(9)
    names, positions, t = ['hip', 'knee'], [0.1, 0.3], now_s
    if case == 0:
        positions = [rng.choice(BAD_FLOATS), 0.2]
    elif case == 1:
        positions = [0.1, rng.choice(HUGE)]
    elif case == 2:
        positions = [-rng.uniform(3.2, 1e6), 0.2]  # negative, beyond a turn
    elif case == 3:
        positions = [0.1] * rng.randrange(2)  # too few
    elif case == 4:
        names = rng.choice(
            [
                ['HIP', 'KNEE'],
                ['hip'],
                ['knee'],
                ['ankle', 'toe'],
                [],
                ['hip', 'hip', 'knee'],
                ['hip ', 'knee'],
            ]
        )
        positions = [0.1] * len(names)
    elif case == 5:
        # Names in another order, positions mislabelled, stamped out of order.
        names, positions, t = ['knee', 'hip'], [0.3, 0.1], now_s - rng.uniform(0.5, 100.0)
    elif case == 6:
        t = now_s - rng.uniform(0.5, 1e5)  # old: out of order
    elif case == 7:
        t = now_s + rng.uniform(1.0, 1e6)  # from the future
    else:
        names, positions = ['hip', 'knee', 'hip'], [0.1, 0.3, 0.2]  # hip twice
    msg.name = names
    msg.position = [float(p) for p in positions]
    _stamp(msg, max(t, 0.0))
    return msg, 'refused'


def gait_reference(rng: random.Random, now_s: float, soft_limits: dict):
    """One hostile GaitReference stamped around ``now_s`` (s); every one must be refused."""
    from airgait_msgs.msg import GaitReference

    msg = GaitReference()
    msg.phase, msg.period_s = 0.25, 2.0
    msg.hip_position_rad, msg.knee_position_rad = 0.1, 0.3
    t = now_s
    case = rng.randrange(8)
    field = rng.choice(
        (
            'phase',
            'period_s',
            'hip_position_rad',
            'hip_velocity_rad_s',
            'hip_acceleration_rad_s2',
            'knee_position_rad',
            'knee_velocity_rad_s',
            'knee_acceleration_rad_s2',
        )
    )
    if case == 0:
        setattr(msg, field, rng.choice(BAD_FLOATS))
    elif case == 1:
        setattr(msg, field, rng.choice(HUGE))
    elif case == 2:
        msg.period_s = rng.choice((-2.0, 0.0, 1e-9, 1e9))
    elif case == 3:
        msg.phase = rng.choice((-0.5, 1.5, 1e6))
    elif case == 4:
        joint = rng.choice(('hip', 'knee'))
        beyond = soft_limits[f'{joint}_max'] + rng.uniform(0.01, 2.0)
        setattr(
            msg,
            f'{joint}_position_rad',
            beyond if rng.random() < 0.5 else soft_limits[f'{joint}_min'] - rng.uniform(0.01, 2.0),
        )
    elif case == 5:
        t = now_s - rng.uniform(0.5, 1e5)
    elif case == 6:
        t = now_s + rng.uniform(1.0, 1e6)
    else:
        msg.knee_velocity_rad_s = -rng.uniform(100.0, 1e6)
    _stamp(msg, max(t, 0.0))
    return msg, 'refused'


def pressure_command(rng: random.Random, now_s: float, safety: dict):
    """One hostile pressure command; its kind (see the module notes)."""
    from rclpy.serialization import serialize_message

    from airgait_msgs.msg import MusclePressures

    lo, hi = safety['pressure']['min_pa'], safety['pressure']['max_pa']
    msg = MusclePressures()
    offset_s = rng.choice((0.0, -1e4, 1e4))
    _stamp(msg, now_s + offset_s)
    values = [rng.uniform(lo, hi) for _ in range(6)]
    case = rng.randrange(6)
    if case == 0:
        values[rng.randrange(6)] = rng.choice(BAD_FLOATS)
        kind = 'dropped'
    elif case == 1:
        values[rng.randrange(6)] = rng.choice((hi * 1.5, 1e300, 1e12, 1.7e308))
        kind = 'clamped'
    elif case == 2:
        values[rng.randrange(6)] = -rng.uniform(1.0, 1e9)  # vacuum: below min
        kind = 'clamped'
    elif case == 3:
        values = [hi if rng.random() < 0.5 else lo] * 6  # full-scale flip
        kind = 'valid'
    elif case == 4:
        msg.pressure_pa = values
        raw = serialize_message(msg)
        cut = rng.choice((4, 12, len(raw) - 8, len(raw) - 40))
        return raw[:cut], 'malformed'
    else:
        kind = 'valid'
    if offset_s and kind != 'dropped':  # values are checked first, then the stamp
        kind = 'stale'
    msg.pressure_pa = [float(v) for v in values]
    return msg, kind


def parameter_sets(rng: random.Random, descriptors, count: int):
    """``count`` invalid parameter changes (rcl_interfaces Parameter msgs) for one node.

    ``descriptors`` maps each declared name to its ParameterDescriptor (from the node's
    describe_parameters service).
    """
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

    kinds = {
        ParameterType.PARAMETER_DOUBLE: 'double_value',
        ParameterType.PARAMETER_INTEGER: 'integer_value',
        ParameterType.PARAMETER_BOOL: 'bool_value',
        ParameterType.PARAMETER_STRING: 'string_value',
    }
    samples = {
        'double_value': 0.5,
        'integer_value': 3,
        'bool_value': True,
        'string_value': 'x',
        'double_array_value': [1.0, 2.0],
    }
    types = {
        'double_value': ParameterType.PARAMETER_DOUBLE,
        'integer_value': ParameterType.PARAMETER_INTEGER,
        'bool_value': ParameterType.PARAMETER_BOOL,
        'string_value': ParameterType.PARAMETER_STRING,
        'double_array_value': ParameterType.PARAMETER_DOUBLE_ARRAY,
    }

    def param(name, field, value):
        v = ParameterValue(type=types[field])
        setattr(v, field, value)
        return Parameter(name=name, value=v)

    def invalid(name, desc):
        own = kinds.get(desc.type)
        if desc.read_only:
            # Any value, even a well-typed one in range, is refused.
            return (
                param(name, own, samples[own])
                if rng.random() < 0.5
                else param(name, *_other_type(rng, own, samples))
            )
        choice = rng.randrange(4)
        if (
            choice == 0
            or own == 'bool_value'
            or (own == 'string_value' and not desc.additional_constraints)
        ):
            return param(name, *_other_type(rng, own, samples))
        if own == 'string_value':
            return param(name, own, rng.choice(('bogus', '', 'COUPLE', 'couple ', '\u00e9')))
        if own == 'double_value':
            r = desc.floating_point_range[0]
            bad = (
                r.to_value + 1.0 + abs(r.to_value),
                r.from_value - 1.0 - abs(r.from_value),
                *BAD_FLOATS,
                *HUGE,
            )
            return param(name, own, rng.choice(bad))
        r = desc.integer_range[0]
        return param(name, own, rng.choice((r.to_value + 1, r.from_value - 1, 2**62, -(2**62))))

    names = sorted(descriptors)
    out = []
    for i in range(count):
        if rng.random() < 0.2:
            name = rng.choice(
                (
                    f'no_such_parameter_{i}',
                    'Mode',
                    'rate hz',
                    '__ns',
                    'qos_overrides.x',
                    f'{rng.choice(names)}_typo',
                )
            )
            out.append(param(name, *_other_type(rng, None, samples)))
        else:
            name = rng.choice(names)
            out.append(invalid(name, descriptors[name]))
    return out


def _other_type(rng, own, samples):
    # An integer is a valid spelling of a double parameter (the nodes take -p R:=150).
    wrong = [
        f for f in samples if f != own and not (own == 'double_value' and f == 'integer_value')
    ]
    field = rng.choice(wrong)
    return field, samples[field]


class ParameterAttack:
    """Sends invalid parameter changes to one node through its set_parameters service."""

    def __init__(self, probe, spin_until, remote):
        from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters

        self._spin_until = spin_until
        self.remote = remote
        self._list = probe.create_client(ListParameters, f'{remote}/list_parameters')
        self._describe = probe.create_client(DescribeParameters, f'{remote}/describe_parameters')
        self._set = probe.create_client(SetParameters, f'{remote}/set_parameters')
        self._types = (ListParameters, DescribeParameters, SetParameters)

    def _call(self, client, request, timeout_s=10.0):
        assert self._spin_until(client.service_is_ready, timeout_s), client.srv_name
        future = client.call_async(request)
        assert self._spin_until(future.done, timeout_s), f'no answer from {client.srv_name}'
        return future.result()

    def descriptors(self):
        """Name -> ParameterDescriptor of every parameter the node declares."""
        list_t, describe_t, _ = self._types
        names = list(self._call(self._list, list_t.Request()).result.names)
        described = self._call(self._describe, describe_t.Request(names=names)).descriptors
        return {d.name: d for d in described}

    def send(self, rng, count, chunk=50):
        """Send ``count`` invalid changes; the results of each (SetParametersResult)."""
        _, _, set_t = self._types
        changes = parameter_sets(rng, self.descriptors(), count)
        results = []
        for i in range(0, len(changes), chunk):
            request = set_t.Request(parameters=changes[i : i + chunk])
            results.extend(
                zip(changes[i : i + chunk], self._call(self._set, request).results, strict=True)
            )
        return results


def forge(plan, seed, pace_s, burst, burst_every, safety, now_s, publish, spin):
    """Publish one hostile message per topic in ``plan`` (paced, with bursts); the counts.

    ``publish(topic, msg)`` sends, ``spin(seconds)`` waits (spinning a node), ``now_s()``
    is the stamping clock (s).  pressure_command gets only what cannot move a leg
    (non-finite values, undecodable bytes).  Returns ``{'sent': {kind: n}, 'in_bursts':
    {kind: n}}`` with the pressure kinds and the two controller inputs as kinds.
    """
    rng = random.Random(seed)
    limits = safety['soft_limits_rad']
    sent, in_bursts = {}, {}
    due = time.monotonic()
    for i, topic in enumerate(plan):
        if topic == 'joint_states':
            msg, key = joint_states(rng, now_s())[0], topic
        elif topic == 'gait_reference':
            msg, key = gait_reference(rng, now_s(), limits)[0], topic
        else:
            msg, key = pressure_command(rng, now_s(), safety)
            while key not in ('dropped', 'malformed'):
                msg, key = pressure_command(rng, now_s(), safety)
        publish(topic, msg)
        sent[key] = sent.get(key, 0) + 1
        if (i // burst) % (burst_every // burst) == 0 and i >= burst_every:
            in_bursts[key] = in_bursts.get(key, 0) + 1
        else:
            due += pace_s
            spin(max(due - time.monotonic(), 0.0))
    return {'sent': sent, 'in_bursts': in_bursts}


def main(argv=None):
    """``python hostile.py SEED PACE_S BURST BURST_EVERY N_JOINT N_REF N_PRESSURE``.

    Runs a forger node on the environment's domain, waits for the controller's
    subscriptions, forges, and prints ``RESULT {json}``.
    """
    import json
    import sys

    import rclpy
    from sensor_msgs.msg import JointState

    from airgait_common.node_helpers import COMMAND_QOS, SENSOR_QOS
    from airgait_msgs.msg import GaitReference, MusclePressures

    args = (argv or sys.argv)[1:]
    seed, pace_s, burst, every = int(args[0]), float(args[1]), int(args[2]), int(args[3])
    counts = [int(a) for a in args[4:7]]
    rclpy.init()
    node = rclpy.create_node('forger')
    pubs = {
        'joint_states': node.create_publisher(JointState, 'joint_states', SENSOR_QOS),
        'gait_reference': node.create_publisher(GaitReference, 'gait_reference', COMMAND_QOS),
        'pressure_command': node.create_publisher(
            MusclePressures, 'pressure_command', COMMAND_QOS
        ),
    }
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not all(
        p.get_subscription_count() > 0 for p in pubs.values()
    ):
        rclpy.spin_once(node, timeout_sec=0.05)
    plan = (
        ['joint_states'] * counts[0]
        + ['gait_reference'] * counts[1]
        + ['pressure_command'] * counts[2]
    )
    random.Random(seed).shuffle(plan)

    def spin(seconds):
        end = time.monotonic() + seconds
        while True:
            rclpy.spin_once(node, timeout_sec=max(end - time.monotonic(), 0.0))
            if time.monotonic() >= end:
                return

    t0 = time.monotonic()
    result = forge(
        plan,
        seed,
        pace_s,
        burst,
        every,
        safety_yaml(),
        lambda: node.get_clock().now().nanoseconds * 1e-9,
        lambda topic, msg: pubs[topic].publish(msg),
        spin,
    )
    result['seconds'] = time.monotonic() - t0
    # Let the last reliable messages go out before the participant goes.
    spin(0.5)
    print('RESULT ' + json.dumps(result), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())


class ScheduledLike:
    """Run this process like a node for a while: its heap frozen, at its priority.

    A node run inside the test process (to record what it does) gets what the node does
    for itself at start (``airgait_common.realtime.apply_realtime``): the heap made so
    far frozen out of the garbage collector, and the node's SCHED_FIFO priority
    (``realtime_priority`` in its YAML), so neither a collection of the test run's far
    larger heap (measured: 66-81 ms, long enough to overflow a subscription's queue and
    to hold a set-point back) nor a loaded machine holds it back more than it would the
    node.  Normal scheduling and collection come back after.
    """

    def __init__(self, priority):
        self.priority = int(priority)

    @staticmethod
    def _set(policy, priority):
        for tid in os.listdir('/proc/self/task'):
            try:
                os.sched_setscheduler(int(tid), policy, os.sched_param(priority))
            except OSError:
                pass

    def __enter__(self):
        gc.collect()
        gc.freeze()
        self._set(os.SCHED_FIFO, self.priority)
        return self

    def __exit__(self, *exc):
        self._set(os.SCHED_OTHER, 0)
        gc.unfreeze()
        return False
