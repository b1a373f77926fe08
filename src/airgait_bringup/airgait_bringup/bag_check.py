"""What a recording of the live graph lost, against the publishers' own counters.

Three streams, each checked without trusting the recorder:

- ``joint_states``: sim_plant counts what it publishes and puts the count on
  ``/diagnostics`` (``joint_states_published``).  Between two recorded diagnostics
  messages the count grew by exactly the number of samples published whose stamps lie
  between the two diagnostics stamps (one node, one thread: a sample is stamped before it
  is counted, and a count is stamped after it is read).  The two are the first and the
  last within the recorded samples' stamps: the recorder subscribes to each topic as it
  discovers its publisher, so ``/diagnostics`` may be recorded from before joint_states is.
- ``controller_state``: couple_controller publishes one per step and numbers it
  (``step``): between the first and the last recorded step every number must be there.
- ``pressure_command``: every commanding controller_state follows the command of its
  step, stamped with the same joint_states sample; from the first recorded command on,
  each one must be there.

The first and last recorded messages bound the window: what a recorder misses before
its subscriptions match, or after the last message it kept, is outside it, so
:func:`recording_losses` also says how much of the recording the window spans.
"""

import collections

from airgait_bringup.bag import find_topic, read_topics

COUNTER_KEY = 'joint_states_published'
TOPICS = ('joint_states', 'pressure_command', 'controller_state')


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _counter_marks(diagnostics):
    """``(stamp ns, count)`` of every diagnostics status that carries the counter."""
    marks = []
    for _, msg in diagnostics:
        for status in msg.status:
            for kv in status.values:
                if kv.key == COUNTER_KEY:
                    marks.append((_ns(msg.header.stamp), int(kv.value)))
    return marks


def _entry(published, recorded, span_s):
    return {
        'published': int(published),
        'recorded': int(recorded),
        'lost': int(published - recorded),
        'window_s': float(span_s),
    }


def recording_losses(topics):
    """Per topic: messages published and recorded within the checked window, and lost.

    Parameters
    ----------
    topics : dict
        ``{topic: [(receive ns, message), ...]}`` as :func:`~airgait_bringup.bag.read_topics`
        returns it.

    Returns
    -------
    dict
        ``{'joint_states' | 'pressure_command' | 'controller_state': {'published',
        'recorded', 'lost', 'window_s'}}`` plus ``'recording_s'`` (first to last receipt
        on the three topics); a topic that cannot be checked maps to the reason (a str).
    """
    names = {name: find_topic(topics, name) for name in (*TOPICS, 'diagnostics')}
    out = {}
    received = [t for name in TOPICS if names[name] for t, _ in topics[names[name]]]
    out['recording_s'] = (max(received) - min(received)) * 1e-9 if received else 0.0
    marks = _counter_marks(topics[names['diagnostics']]) if names['diagnostics'] else []
    if len(marks) < 2 or not names['joint_states']:
        out['joint_states'] = (
            f'needs joint_states and two /diagnostics messages with {COUNTER_KEY} (sim_plant)'
        )
    else:
        joint_stamps = [_ns(m.header.stamp) for _, m in topics[names['joint_states']]]
        lo, hi = min(joint_stamps), max(joint_stamps)
        inside = sorted(mark for mark in marks if lo <= mark[0] <= hi)
        if len(inside) < 2:
            out['joint_states'] = (
                f'needs two /diagnostics messages with {COUNTER_KEY} (sim_plant) within '
                'the recorded joint_states'
            )
        else:
            (t0, n0), (t1, n1) = inside[0], inside[-1]
            recorded = sum(1 for t in joint_stamps if t0 < t < t1)
            out['joint_states'] = _entry(n1 - n0, recorded, (t1 - t0) * 1e-9)
    states = [m for _, m in topics[names['controller_state']]] if names['controller_state'] else []
    if not states:
        out['controller_state'] = out['pressure_command'] = 'no controller_state recorded'
        return out
    steps = [m.step for m in states]
    first, last = min(steps), max(steps)
    stamps = [_ns(m.header.stamp) for m in states]
    span_s = (max(stamps) - min(stamps)) * 1e-9
    out['controller_state'] = _entry(last - first + 1, len(set(steps)), span_s)
    got = (
        collections.Counter(_ns(m.header.stamp) for _, m in topics[names['pressure_command']])
        if names['pressure_command']
        else collections.Counter()
    )
    # The window starts at the first recorded command (its subscription may match after
    # controller_state's).
    start = min(got) if got else 0
    wanted = collections.Counter(
        _ns(m.joint_state_stamp)
        for m in states
        if m.commanding and _ns(m.joint_state_stamp) >= start
    )
    found = sum(min(n, got[stamp]) for stamp, n in wanted.items())
    out['pressure_command'] = _entry(sum(wanted.values()), found, span_s)
    return out


def bag_losses(path):
    """:func:`recording_losses` of the rosbag2 at ``path``."""
    names = ('joint_states', 'pressure_command', 'controller_state', 'diagnostics')
    topics = read_topics(path)
    return recording_losses({t: m for t, m in topics.items() if t.rsplit('/', 1)[-1] in names})


def format_losses(losses):
    """One line per topic: published, recorded, lost over the window."""
    lines = [f"recording {losses['recording_s']:.1f} s; checked against the publishers' counters:"]
    for name in TOPICS:
        e = losses[name]
        if isinstance(e, str):
            lines.append(f'  {name}: not checked ({e})')
        else:
            lines.append(
                f'  {name}: {e["published"]} published, {e["recorded"]} recorded, '
                f'{e["lost"]} lost over {e["window_s"]:.1f} s'
            )
    return '\n'.join(lines)
