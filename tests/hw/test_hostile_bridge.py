"""Hostile inputs at scale against hw_bridge on its fake device, with the shipped safety rules.

The forger is the only publisher of pressure_command, so it is the commander and every
one of its 10,000 commands meets the command guard: non-finite values, values far out of
range or negative, full-scale flips, stamps hours off, undecodable bytes, paced and in
bursts.  Every output
the device was given is converted to Pa with config/hw_calibration.yaml and checked here
against config/safety.yaml (range, and slew limit except a vent); the counters on
/diagnostics must match what was sent, message for message; then 1,000 invalid parameter
changes go to its set_parameters service, each refused and counted.
"""

import math
import random

import pytest
import yaml
from conftest import CONFIG_DIR
from hostile import ParameterAttack, check_setpoints, pressure_command, safety_yaml
from hwtest import ctx, rig_factory  # noqa: F401 - fixtures

pytestmark = [pytest.mark.live, pytest.mark.timeout(180)]

N_COMMANDS = 10_000
N_PARAMETERS = 1000
BURST = 8  # commands published at once (within the 10-deep queue)
BURST_CHANCE = 0.03  # of a batch being a burst: about a fifth of the commands


def regulator_scale():
    """Per muscle ``(v_min, v_max, p_min, p_max)`` from config/hw_calibration.yaml."""
    with open(f'{CONFIG_DIR}/hw_calibration.yaml', encoding='utf-8') as handle:
        regs = yaml.safe_load(handle)['regulators']
    order = (
        'hip_flexor',
        'hip_extensor',
        'knee_extensor',
        'knee_flexor',
        'rectus_femoris',
        'hamstring',
    )
    return [
        (
            regs[n]['output_min_v'],
            regs[n]['output_max_v'],
            regs[n]['pressure_min_pa'],
            regs[n]['pressure_max_pa'],
        )
        for n in order
    ]


def regulator_pa(outputs_v, scale):
    """Pa per muscle for output volts (linear regulators, ``scale`` as above)."""
    return tuple(
        p0 + (v - v0) / (v1 - v0) * (p1 - p0)
        for v, (v0, v1, p0, p1) in zip(outputs_v, scale, strict=True)
    )


def test_hostile_commands_and_parameters_leave_the_bridge_safe(rig_factory):  # noqa: F811
    safety = safety_yaml()
    p = safety['pressure']
    rig = rig_factory('hostile', max_slew_pa_per_s=p['max_slew_pa_per_s'])
    rig.activate()
    rng = random.Random(4)
    guard = rig.node.guard
    expected = {'dropped': 0, 'stale': 0, 'clamped': 0, 'valid': 0, 'malformed': 0}

    def seen():
        return guard.accepted + guard.dropped

    def now_s():
        return rig.probe.get_clock().now().nanoseconds * 1e-9

    i = 0
    while i < N_COMMANDS:
        n = BURST if rng.random() < BURST_CHANCE else 1
        batch = [pressure_command(rng, now_s(), safety) for _ in range(min(n, N_COMMANDS - i))]
        before = seen()
        for msg, kind in batch:
            rig.cmd_pub.publish(msg)
            expected[kind] += 1
        i += len(batch)
        arriving = sum(kind != 'malformed' for _, kind in batch)
        # Every decodable command is taken before the next batch: the counts are exact.
        assert rig.spin_until(lambda b=before, a=arriving: seen() >= b + a, 5.0), (
            seen(),
            before,
            arriving,
        )
    rig.spin(0.2)
    values = {kv.key: kv.value for kv in rig.node.diagnostic_status().values}
    print(
        f'{N_COMMANDS} hostile commands: {expected}; bridge accepted '
        f'{values["commands_accepted"]}, dropped {values["commands_dropped"]} (for the '
        f'stamp {values["commands_stale"]}), clamped {values["commands_clamped"]} '
        f'({values["last_drop_reason"]!r})'
    )
    dropped, stale = int(values['commands_dropped']), int(values['commands_stale'])
    accepted, clamped = int(values['commands_accepted']), int(values['commands_clamped'])
    assert dropped - stale == expected['dropped']
    # A fresh command the bridge took later than the stamp rules allow (a stall past the
    # watchdog or past max_command_age_s) is refused for its stamp too; then the watchdog
    # must have fired.  Every other one is taken.
    late = stale - expected['stale']
    assert late >= 0 and (late == 0 or guard.watchdog_trips > 0), (late, guard.watchdog_trips)
    assert accepted + late == expected['clamped'] + expected['valid']
    assert expected['clamped'] - late <= clamped <= expected['clamped']
    assert values['estop'] == 'clear' and values['lifecycle_state'] == 'active'
    assert values['other_publishers'] == ''

    results = ParameterAttack(
        rig.probe, lambda pred, t: rig.spin_until(pred, t), f'{rig.ns}/hw_bridge'
    ).send(rng, N_PARAMETERS)
    accepted = [(q.name, q.value) for q, r in results if r.successful]
    assert len(results) == N_PARAMETERS and not accepted, accepted[:5]
    values = {kv.key: kv.value for kv in rig.node.diagnostic_status().values}
    assert values['parameter_changes_rejected'] == str(N_PARAMETERS)
    # Still up and driving: the I/O loop writes on.  (How fast depends on the machine: this
    # process also floods the bridge's executor, and the I/O thread waits for the GIL;
    # 440 writes/s here at a load average of 4, about 100/s on a loaded CI runner.)
    n_written = len(rig.device.written)
    assert rig.spin_until(lambda: len(rig.device.written) > max(n_written + 50, 1000), 10.0)

    scale = regulator_scale()
    records = [
        (t, regulator_pa(v, scale))
        for t, v in zip(rig.device.write_times, rig.device.written, strict=True)
    ]
    bad = check_setpoints(records, safety)
    print(f'{len(records)} device outputs checked against safety.yaml: {len(bad)} unsafe')
    assert len(records) > 1000 and not bad, bad[:5]
    assert all(math.isfinite(v) for _, sp in records for v in sp)
