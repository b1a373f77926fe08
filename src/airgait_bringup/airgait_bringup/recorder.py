"""Record what couple_controller reports, step by step, for metrics and plots."""

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from airgait_msgs.msg import CoupleControllerState

# Reliable and deep: the recorder spins between other work, and a 10-deep queue lost
# controller_state samples under load (what a recording must never do silently).
RECORD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

COLUMNS = (
    't_s',
    'ref_hip_rad',
    'ref_knee_rad',
    'meas_hip_rad',
    'meas_knee_rad',
    'tau_hip_nm',
    'tau_knee_nm',
    'p0_pa',
    'p1_pa',
    'p2_pa',
    'p3_pa',
    'p4_pa',
    'p5_pa',
    'n_clamped',
)


class StateRecorder(Node):
    """Keeps every commanding controller_state sample as one row of :data:`COLUMNS`."""

    def __init__(self, *, node_name='airgait_recorder', namespace=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        self.rows = []
        self.last_status = None
        self.samples = 0
        self.create_subscription(
            CoupleControllerState, 'controller_state', self._on_state, RECORD_QOS
        )

    def _on_state(self, msg):
        self.samples += 1
        self.last_status = msg.status
        if not msg.commanding:
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.rows.append(
            (
                t,
                *msg.reference_position_rad,
                *msg.measured_position_rad,
                *msg.joint_torque_nm,
                *msg.pressure_pa,
                float(sum(msg.clamped)),
            )
        )

    def array(self):
        """The recording as an (N, len(COLUMNS)) array."""
        if not self.rows:
            return np.zeros((0, len(COLUMNS)))
        return np.asarray(self.rows, dtype=float)
