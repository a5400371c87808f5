"""QoS profiles, defined once for the whole graph, as REP 2003 asks of drivers and consumers.

Sensor streams are *published* RELIABLE, VOLATILE, KEEP_LAST 10 (the system default:
``SENSOR_PUBLISH``), so any subscriber matches, a default ``create_subscription(..., 10)``
and an RViz / Foxglove display left at Reliable included; the project's own consumers
*subscribe* with the sensor-data profile (``SENSOR`` = ``qos_profile_sensor_data``:
BEST_EFFORT, depth 5: a late reading is worthless, a lost one is replaced by the next).
Commands and events are RELIABLE; state that a late joiner needs (learner matrices,
the arena, its markers) is RELIABLE + TRANSIENT_LOCAL ("latched").
"""
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

SENSOR_PUBLISH = QoSProfile(  # drivers publish sensor streams with the system default
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
SENSOR = qos_profile_sensor_data  # consumers subscribe to them with the sensor-data profile
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
EVENT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# /tf as tf2_ros publishes it (RELIABLE, VOLATILE, keep last 100); its listeners subscribe the same way
TF = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# rclpy's TimeSource subscribes /clock BEST_EFFORT; a RELIABLE publisher serves it
# and RELIABLE monitors alike.
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# socbots replay's /clock: RELIABLE as the simulator's, deeper than its depth 1 so that a fast replay loses none
CLOCK_REPLAY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

__all__ = ["SENSOR_PUBLISH", "SENSOR", "TF", "COMMAND", "EVENT", "LATCHED", "CLOCK", "CLOCK_REPLAY",
           "qos_profile_sensor_data"]
