"""The project's QoS profiles (DESIGN.md): sensor data for raw frames, images
and clouds; reliable for skeletons; recorders subscribe best effort."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

SENSOR_QOS: QoSProfile = qos_profile_sensor_data  # best effort, keep last 5, volatile

RELIABLE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
)

# A best-effort subscriber matches both reliable and best-effort publishers.
RECORDER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
)
