<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for plant and controller on two hosts (docs/ros.md, "Plant and controller on two hosts"):
    export FASTDDS_DEFAULT_PROFILES_FILE=<prefix>/share/ifoadrc_ros/config/fastdds_multihost.xml
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_STATIC_PEERS=<address of the other host>

  * UDPv4 only: the shared-memory transport could otherwise carry the loop between two
    participants Fast DDS takes for one host (e.g. network namespaces sharing /dev/shm), so a
    link failure would not be the link failure it looks like.
  * heartbeat_period 0.1 s (Fast DDS default 3 s): the loop topics are reliable and delivered in
    order, so after a lost link every sample sent meanwhile (the plant's lockstep retransmissions
    included) waits behind the lost ones until a heartbeat makes the reader ask for them again.
    With the default period the loop resumed up to 3 s after the link returned (one lockstep
    timeout more); with 0.1 s it resumes within about 0.2 s (test/ros/test_multihost.py).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ifoadrc_udpv4</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="ifoadrc_multihost_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>ifoadrc_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="ifoadrc_multihost_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
