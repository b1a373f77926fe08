"""rosbag2 (MCAP) recording and reading without the ``ros2 bag`` CLI (not in these wheels).

Writing and reading go through the ``rosbags`` library: its rosbag2 ``Writer`` with the
MCAP storage plugin writes what ``ros2 bag record -s mcap`` writes (``metadata.yaml``
version 9 plus one ``.mcap`` file holding, per topic, the message definition and its
RIHS01 type hash), so ``ros2 bag info`` and ``ros2 bag play`` on a ROS install accept
it.  Messages are recorded as the serialized CDR bytes rclpy receives, untouched.

Types come from rosbags' Jazzy type store, plus the ``airgait_msgs`` types parsed from
their ``.msg`` files (the installed share, else ``src/airgait_msgs/msg``), whose RIHS01
hashes equal the ones rosidl generates (``tests/experiments`` checks it).
"""

import glob
import importlib
import os
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Subscription depth of the recorder (rosbag2 records with a deep KEEP_LAST queue too):
#: ten seconds of the 1 kHz joint_states, so a recorder process that other work holds back
#: for a while (a loaded 2-core machine) catches up without losing a sample.
RECORD_DEPTH = 10000


def msg_dir():
    """Folder of the ``airgait_msgs`` ``.msg`` files: the installed share, else the source."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = os.path.join(get_package_share_directory('airgait_msgs'), 'msg')
        if glob.glob(os.path.join(path, '*.msg')):
            return path
    except Exception:  # noqa: BLE001 - not installed: use the source tree
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', 'airgait_msgs', 'msg'))


def typestore(msg_folder=None):
    """The ROS 2 Jazzy type store of rosbags with every ``airgait_msgs`` type registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    folder = msg_folder or msg_dir()
    paths = sorted(glob.glob(os.path.join(folder, '*.msg')))
    if not paths:
        raise FileNotFoundError(f'no airgait_msgs .msg files in {folder}')
    types = {}
    for path in paths:
        with open(path, encoding='utf-8') as handle:
            name = f'airgait_msgs/msg/{os.path.splitext(os.path.basename(path))[0]}'
            types.update(get_types_from_msg(handle.read(), name))
    store.register(types)
    return store


def _message_class(type_name):
    """The rclpy message class of ``pkg/msg/Name``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _rosbags_qos(profile):
    """A rosbags ``Qos`` (bag metadata) from an rclpy QoSProfile."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def when(duration):
        ns = duration.nanoseconds
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        QosHistory[profile.history.name],
        profile.depth,
        QosReliability[profile.reliability.name],
        QosDurability[profile.durability.name],
        when(profile.deadline),
        when(profile.lifespan),
        QosLiveliness[profile.liveliness.name],
        when(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered):
    """The QoS that receives from every offered profile (rosbag2's adaptive rule).

    Reliable only if every publisher is reliable; transient-local only if every one is.
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class BagRecorder(Node):
    """Records every topic of the graph (or ``topics``) to a new rosbag2 MCAP folder.

    Topics are discovered every ``discovery_period_s``; each is subscribed raw with a QoS
    that matches its publishers and written with the DDS receive time (ns), as ``ros2 bag
    record`` does.  Call :meth:`close` (or destroy the node) to finish the bag.

    The subscriptions belong to a second node that no executor spins: every
    ``take_period_s`` this node takes everything waiting in their queues in one loop.
    Dispatched one message at a time by an executor, the recorder's Python callbacks fell
    seconds behind the graph's 2-3 thousand messages per second on a loaded 2-core
    machine and lost 1 kHz joint_states (:mod:`airgait_bringup.bag_check`).
    """

    def __init__(
        self,
        path,
        *,
        topics=None,
        discovery_period_s=0.1,
        take_period_s=0.01,
        node_name='airgait_bag_recorder',
        **kwargs,
    ):
        super().__init__(node_name, **kwargs)
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = os.fspath(path)
        self._store = typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._wanted = None if topics is None else set(topics)
        self._reader = Node(
            f'{node_name}_reader', context=self.context, namespace=kwargs.get('namespace')
        )
        self._subs = {}  # topic -> (subscription, bag connection)
        self._skipped = set()
        self.counts = {}
        self._discover()
        self._timer = self.create_timer(discovery_period_s, self._discover)
        self._take_timer = self.create_timer(take_period_s, self.take)

    def _discover(self):
        if self._writer is None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if self._wanted is not None and topic not in self._wanted:
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            type_name = types[0]
            try:
                cls = _message_class(type_name)
                conn = self._writer.add_connection(
                    topic,
                    type_name,
                    typestore=self._store,
                    offered_qos_profiles=[_rosbags_qos(p) for p in offered],
                )
            except (ImportError, AttributeError, KeyError, ValueError) as exc:
                self.get_logger().warning(f'not recording {topic} ({type_name}): {exc}')
                self._skipped.add(topic)
                continue
            self.counts[topic] = 0
            sub = self._reader.create_subscription(
                cls, topic, _never_called, subscription_qos(offered), raw=True
            )
            self._subs[topic] = (sub, conn)

    def take(self, limit=100000):
        """Write every message waiting in the subscriptions' queues (at most ``limit``)."""
        writer = self._writer
        if writer is None:
            return
        for topic, (sub, conn) in self._subs.items():
            n = 0
            with sub.handle:
                while n < limit and (taken := sub.handle.take_message(sub.msg_type, True)):
                    stamp_ns = taken[1]['received_timestamp'] or time.time_ns()
                    writer.write(conn, stamp_ns, taken[0])
                    n += 1
            self.counts[topic] += n

    def close(self):
        """Take what is still queued, then finish the bag (index and metadata.yaml)."""
        self.take()
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def destroy_node(self):
        """Close the bag, then destroy both nodes."""
        self.close()
        self._reader.destroy_node()
        return super().destroy_node()


def _never_called(_msg):
    """Callback of subscriptions no executor spins (their queues are taken directly)."""


_WHAT_TO_PASS = (
    'pass a rosbag2 folder (the one holding metadata.yaml, as `ros2 bag record` '
    'or `airgait experiment --record` writes it) or a single .mcap file'
)


class BagPathError(FileNotFoundError):
    """The path given is not a rosbag2 recording; the message says what to pass instead."""


def check_bag_path(path):
    """Return ``path`` if it is a bag folder or an ``.mcap`` file, else say what to pass.

    Raises
    ------
    BagPathError
        For a missing path, a folder without ``metadata.yaml`` (naming the bags inside it,
        or its ``.mcap`` file, when there are such) or a file that is not ``.mcap``.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagPathError(f'{path}: no such file or folder; {_WHAT_TO_PASS}')
    if os.path.isfile(path):
        if path.endswith('.mcap'):
            return path
        if path.endswith('.db3'):
            raise BagPathError(
                f'{path}: a sqlite3 bag is read from its folder; pass '
                f'{os.path.dirname(path) or "."}'
            )
        raise BagPathError(f'{path}: not a rosbag2 recording; {_WHAT_TO_PASS}')
    if os.path.isfile(os.path.join(path, 'metadata.yaml')):
        return path
    mcaps = sorted(glob.glob(os.path.join(path, '*.mcap')))
    if mcaps:
        raise BagPathError(
            f'{path}: a folder with .mcap data but no metadata.yaml; pass the '
            f'.mcap file itself: {mcaps[0]}'
        )
    bags = sorted(os.path.dirname(m) for m in glob.glob(os.path.join(path, '*', 'metadata.yaml')))
    if bags:
        shown = ', '.join(bags[:5]) + (f' (and {len(bags) - 5} more)' if len(bags) > 5 else '')
        raise BagPathError(f'{path}: a folder of recordings, not one; pass one of: {shown}')
    raise BagPathError(
        f'{path}: no rosbag2 recording here (no metadata.yaml, no .mcap file); {_WHAT_TO_PASS}'
    )


def find_topic(topics, name):
    """The recorded topic ``name`` in any namespace (the shortest match), or None."""
    hits = sorted((t for t in topics if t.rsplit('/', 1)[-1] == name), key=len)
    return hits[0] if hits else None


def read_topics(path, topics=None):
    """Read a rosbag2 folder (MCAP or sqlite3) into ``{topic: [(t_ns, msg), ...]}``.

    Types are taken from the definitions stored in the bag (a lab's ``ros2 bag record``
    stores them), falling back to :func:`typestore` for bags without them.

    Parameters
    ----------
    path : str
        Bag folder (with ``metadata.yaml``) or a single ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics (default all).

    Returns
    -------
    dict
        Per topic, the receive times (ns) and deserialized messages in bag order.

    Raises
    ------
    BagPathError
        If ``path`` is not a bag (see :func:`check_bag_path`).
    """
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    path = check_bag_path(path)
    out = {}
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in set(topics)]
        for conn, t_ns, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return out


def write_trace_bag(
    path,
    trace,
    *,
    joint_topic='/joint_states',
    command_topic='/pressure_command',
    reference_topic='/gait_reference',
):
    """Write a harness run (:class:`airgait_sim.harness.Trace`) as a rosbag2 MCAP folder.

    One ``joint_states`` (the potentiometer readings the controller saw),
    ``pressure_command`` (stamped with that sample, as ``couple_controller`` stamps it)
    and ``gait_reference`` per control step, so the tools that read lab recordings
    (``airgait report``, ``airgait identify``) can be tested on the harness.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    types = store.types
    header_cls = types['std_msgs/msg/Header']
    time_cls = types['builtin_interfaces/msg/Time']
    joint_cls = types['sensor_msgs/msg/JointState']
    cmd_cls = types['airgait_msgs/msg/MusclePressures']
    ref_cls = types['airgait_msgs/msg/GaitReference']
    import numpy as np

    from airgait_sim.harness import TRACE_COLUMNS

    col = TRACE_COLUMNS.index
    writer = Writer(os.fspath(path), version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        conns = {
            name: writer.add_connection(topic, kind, typestore=store)
            for name, topic, kind in (
                ('joint', joint_topic, 'sensor_msgs/msg/JointState'),
                ('cmd', command_topic, 'airgait_msgs/msg/MusclePressures'),
                ('ref', reference_topic, 'airgait_msgs/msg/GaitReference'),
            )
        }
        period = float(trace.period_s)
        prev = None
        for row in trace.data:
            t_ns = int(round(float(row[col('t_s')]) * 1e9))
            header = header_cls(
                stamp=time_cls(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000),
                frame_id='',
            )
            joint = joint_cls(
                header=header,
                name=['hip', 'knee'],
                position=np.array([row[col('meas_hip_rad')], row[col('meas_knee_rad')]]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            cmd = cmd_cls(
                header=header, pressure_pa=np.array(row[col('p0_pa') : col('p5_pa') + 1])
            )
            q_ref = (row[col('ref_hip_rad')], row[col('ref_knee_rad')])
            ref = ref_cls(
                header=header,
                phase=(t_ns * 1e-9 / period) % 1.0,
                period_s=period,
                hip_position_rad=q_ref[0],
                hip_velocity_rad_s=0.0,
                hip_acceleration_rad_s2=0.0,
                knee_position_rad=q_ref[1],
                knee_velocity_rad_s=0.0,
                knee_acceleration_rad_s2=0.0,
            )
            for name, msg, kind in (
                ('joint', joint, 'sensor_msgs/msg/JointState'),
                ('cmd', cmd, 'airgait_msgs/msg/MusclePressures'),
                ('ref', ref, 'airgait_msgs/msg/GaitReference'),
            ):
                writer.write(conns[name], t_ns, store.serialize_cdr(msg, kind))
            prev = t_ns
    finally:
        writer.close()
    return prev
