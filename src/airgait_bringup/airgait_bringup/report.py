"""`airgait report BAG`: tracking metrics and the Fig. 6 plot from a rosbag2 recording.

Works on our own recordings (``airgait experiment --live ... --record``) and on a bag a
lab records on the hardware with ``ros2 bag record``, MCAP or sqlite3.  The data come from

1. ``controller_state`` (airgait_msgs/CoupleControllerState), if the bag has commanding
   samples: reference, measured angles, pressures and clamp flags of every control step,
   exactly what ``airgait demo`` evaluates; else
2. ``joint_states`` + ``gait_reference``: the measured angles at each joint_states stamp
   and the reference interpolated (linearly) to those stamps, with the pressures of
   ``pressure_command`` (held, as the regulators hold them) when that was recorded.  The
   clamp share is then unknown (None).

Time is the messages' header stamp.  The gait period is the one ``gait_reference``
carried (median), else ``--period``.  The first ``--ramp`` s and ``--settle-cycles``
cycles are left out as in ``airgait demo``, so the numbers of one run agree.
"""

import math
import os

import numpy as np

from airgait_bringup.recorder import COLUMNS

#: Topic names looked for (any namespace).
STATE_TOPIC = 'controller_state'
JOINT_TOPIC = 'joint_states'
REFERENCE_TOPIC = 'gait_reference'
COMMAND_TOPIC = 'pressure_command'


class ReportError(RuntimeError):
    """The bag does not hold what a report needs; the message says what is missing."""


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _from_state(messages):
    rows = []
    modes = []
    for _, msg in messages:
        if not msg.commanding:
            continue
        modes.append(msg.mode)
        rows.append(
            (
                _stamp(msg),
                *msg.reference_position_rad,
                *msg.measured_position_rad,
                *msg.joint_torque_nm,
                *msg.pressure_pa,
                float(sum(msg.clamped)),
            )
        )
    if not rows:
        return None, None
    data = np.asarray(rows, dtype=float)
    mode = max(set(modes), key=modes.count)
    return data, mode


def _from_joint_states(joints, refs, commands):
    t_ref = np.array([_stamp(m) for _, m in refs])
    ref = np.array([(m.hip_position_rad, m.knee_position_rad) for _, m in refs])
    order = np.argsort(t_ref, kind='stable')
    t_ref, ref = t_ref[order], ref[order]
    rows = []
    for _, msg in joints:
        try:
            q = (
                msg.position[list(msg.name).index('hip')],
                msg.position[list(msg.name).index('knee')],
            )
        except (ValueError, IndexError):
            continue
        rows.append((_stamp(msg), *q))
    if not rows:
        raise ReportError('joint_states has no samples with hip and knee positions')
    meas = np.asarray(rows, dtype=float)
    meas = meas[np.argsort(meas[:, 0], kind='stable')]
    inside = (meas[:, 0] >= t_ref[0]) & (meas[:, 0] <= t_ref[-1])
    meas = meas[inside]
    # Repeated stamps (a sample published twice) would make t non-increasing.
    meas = meas[np.concatenate(([True], np.diff(meas[:, 0]) > 0.0))]
    if meas.shape[0] < 8:
        raise ReportError('joint_states and gait_reference do not overlap in time')
    t = meas[:, 0]
    data = np.full((t.shape[0], len(COLUMNS)), math.nan)
    data[:, 0] = t
    data[:, 1] = np.interp(t, t_ref, ref[:, 0])
    data[:, 2] = np.interp(t, t_ref, ref[:, 1])
    data[:, 3:5] = meas[:, 1:3]
    if commands:
        t_cmd = np.array([_stamp(m) for _, m in commands])
        p = np.array([tuple(m.pressure_pa) for _, m in commands])
        order = np.argsort(t_cmd, kind='stable')
        t_cmd, p = t_cmd[order], p[order]
        # The regulators hold the last command: the one stamped at or before each sample.
        idx = np.searchsorted(t_cmd, t, side='right') - 1
        ok = idx >= 0
        data[ok, 7:13] = p[idx[ok]]
    return data


def load(path, period_s=None):
    """Read a bag into the recorder's array layout.

    Parameters
    ----------
    path : str
        rosbag2 folder or ``.mcap`` file.
    period_s : float, optional
        Gait period, s, when the bag has no ``gait_reference``.

    Returns
    -------
    (ndarray, float, dict)
        Rows of :data:`airgait_bringup.recorder.COLUMNS` (NaN where the bag has no such
        data), the gait period (s) and a description (``source``, ``mode``, topics).

    Raises
    ------
    ReportError
        If neither controller_state nor joint_states + gait_reference are usable, or the
        period is unknown.
    """
    from airgait_bringup.bag import find_topic, read_topics

    topics = read_topics(path)
    names = {
        key: find_topic(topics, key)
        for key in (STATE_TOPIC, JOINT_TOPIC, REFERENCE_TOPIC, COMMAND_TOPIC)
    }
    info = {'bag': os.fspath(path), 'topics': {t: len(m) for t, m in sorted(topics.items())}}
    refs = topics.get(names[REFERENCE_TOPIC]) or []
    if period_s is None and refs:
        period_s = float(np.median([m.period_s for _, m in refs]))
    if period_s is None or not (math.isfinite(period_s) and period_s > 0.0):
        raise ReportError('the bag has no gait_reference: give the gait period with --period')
    data = None
    if names[STATE_TOPIC]:
        data, mode = _from_state(topics[names[STATE_TOPIC]])
        if data is not None:
            info.update(source=names[STATE_TOPIC], mode=mode)
    if data is None:
        if not (names[JOINT_TOPIC] and refs):
            raise ReportError(
                'the bag needs controller_state (commanding), or joint_states '
                f'and gait_reference; it has {sorted(topics)}'
            )
        data = _from_joint_states(
            topics[names[JOINT_TOPIC]], refs, topics.get(names[COMMAND_TOPIC]) or []
        )
        info.update(source=f'{names[JOINT_TOPIC]} + {names[REFERENCE_TOPIC]}', mode=None)
    return data, period_s, info


def summarize_recording(data, period_s, ramp_s, settle_cycles=1):
    """:func:`airgait_bringup.demo.summarize`, with None for what the recording lacks."""
    from airgait_bringup.demo import summarize

    with np.errstate(invalid='ignore'):
        metrics = summarize(np.nan_to_num(data, nan=0.0), period_s, ramp_s, settle_cycles)
    t = data[:, 0] - data[0, 0]
    keep = t >= ramp_s + settle_cycles * period_s
    if np.isnan(data[keep][:, 7:13]).any():
        metrics['peak_pressure_pa'] = metrics['rms_pressure_pa'] = None
    if np.isnan(data[keep][:, 13]).any():
        metrics['clamped_step_share'] = None
    return metrics


def write_report(out_dir, data, period, info, metrics, bag):
    """``metrics.json`` and ``excursion.png`` of a recording of ``bag`` into ``out_dir``.

    ``metrics`` (from :func:`summarize_recording`) gets ``info`` and the folder added.
    """
    from airgait_bringup.demo import write_results

    os.makedirs(out_dir, exist_ok=True)
    metrics.update(info)
    metrics['results'] = out_dir
    mode = info.get('mode') or 'recorded'
    write_results(
        out_dir,
        data,
        metrics,
        f'{mode} control, {os.path.basename(bag)}, {period:g} s gait cycle',
    )


def main(args):
    """Entry point of ``airgait report``."""
    from airgait_bringup.demo import format_metrics, results_folder
    from airgait_common.config_files import config_dir

    try:
        data, period, info = load(args.bag, args.period)
    except (ReportError, FileNotFoundError, OSError) as exc:
        print(f'airgait report: {exc}')
        return 1
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own errors for bad bags
        print(f'airgait report: cannot read {args.bag}: {type(exc).__name__}: {exc}')
        return 1
    ramp = args.ramp
    if ramp is None:
        from airgait_common.param_spec import node_parameters

        ramp = node_parameters(config_dir(), 'gait_reference')['ramp_time_s']
    try:
        metrics = summarize_recording(data, period, ramp, args.settle_cycles)
    except (ValueError, IndexError) as exc:
        print(
            f'airgait report: the recording is too short for a {ramp:g} s ramp and '
            f'{args.settle_cycles} settling cycle(s) of {period:g} s: {exc}'
        )
        return 1
    out_dir = args.out_dir or results_folder(args.results, 'report')
    write_report(out_dir, data, period, info, metrics, os.path.normpath(args.bag))
    print(
        f'airgait report: {args.bag} ({info["source"]}), {period:g} s gait cycle, '
        f'{metrics["cycles_evaluated"]:.1f} cycles evaluated:'
    )
    print(format_metrics(metrics))
    if metrics['peak_pressure_pa'] is not None:
        clamped = metrics['clamped_step_share']
        print(
            f'  peak pressure {metrics["peak_pressure_pa"] / 1e3:.0f} kPa, RMS '
            f'{metrics["rms_pressure_pa"] / 1e3:.0f} kPa, clamped steps '
            + ('n/a' if clamped is None else f'{100 * clamped:.1f} %')
        )
    print(f'wrote {os.path.join(out_dir, "metrics.json")} and excursion.png')
    return 0
