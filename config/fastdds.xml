<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings of every process the project starts (ros2_ws/cbf exports
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already). QoS stay as each
  publisher and subscription asks (cbf_transport_common.ros.qos); this sets only what QoS
  cannot.

  heartbeatPeriod: a reliable writer announces the samples its readers have not acknowledged
  every 100 ms instead of Fast DDS's 3 s. A reader acknowledges only on a heartbeat, so with 3 s
  a lost sample was repaired up to 3 s late (600 control periods at 200 Hz), and a node that
  stops, which waits until its readers have acknowledged what it published last
  (cbf_transport_common.ros.spin_node), waited 0.8-2.5 s of that period: a launch's shutdown took
  3.4 s, 1.3 s with 100 ms. The heartbeats cost a few small packets a second per reliable pair.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="cbf_transport_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
