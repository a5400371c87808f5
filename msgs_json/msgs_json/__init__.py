"""SocBots message contract.

Importing any part of it keeps DDS on loopback first (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the
user set it): rcl reads the variable when a context is initialised, so every module that imports ``msgs_json``
before it calls ``rclpy.init`` is covered.

- ``rosenv``: keeps DDS on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).
- ``codec``: JSON payloads of std_msgs/String, validated against ``schemas/``.
- ``radio``: the 6-byte radio packet layouts.
- ``topics``: topic names; ``qos``: the QoS profiles (imports rclpy).
"""
from msgs_json.rosenv import ensure_local_dds

ensure_local_dds()
