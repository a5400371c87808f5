<?xml version="1.0" encoding="UTF-8" ?>
<!-- SocBots' Fast DDS profile (msgs_json/rosenv.py points FASTRTPS_DEFAULT_PROFILES_FILE here unless you set it).

A robot publishes a gripper command or a radio packet and waits (wait_for_all_acked) until the simulator has it
before it answers the tick with cmd_vel, since DDS orders no messages across topics. A reader acknowledges a
reliable sample when its writer's HEARTBEAT asks, and Fast DDS's defaults make that slow: a writer heartbeats
every 3 s, and a reader waits 5 ms before it answers one. With a 1 ms heartbeat and an immediate answer the wait
is about 2 ms of wall time (measured on loopback), for at most one radio packet a simulated second per robot. A
writer heartbeats only while a sample is unacknowledged, so an idle writer costs nothing. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="socbots_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>1000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="socbots_reader" is_default_profile="true">
      <times>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
