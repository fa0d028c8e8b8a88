<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings for the radarpose graph (ROS 2 Jazzy: Fast DDS 2.14).

  Every node of the package points Fast DDS at this file when it starts, unless
  FASTRTPS_DEFAULT_PROFILES_FILE is already set, RMW_IMPLEMENTATION is not Fast DDS, or
  RADARPOSE_FASTDDS_PROFILE is "none" (radarpose_ros/ros/dds.py). Why each setting is here,
  with the measurements: docs/reliability.md, "Restarts".
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <!-- Participants announce themselves every 0.5 s instead of every 3 s. A participant that
       starts (a node restarted after a crash) loses the answer of the first participant it
       announces itself to, and matches that participant only at its next announcement. -->
  <participant profile_name="radarpose_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>

  <!-- Readers of these topics receive over UDP instead of shared memory: a reader that replaced
       a killed one received nothing from the shared-memory transport for up to 30 s. Address
       0.0.0.0: Fast DDS announces every interface's address (from another machine too, the
       readers are reachable). /radar/adc (252 kB per frame) stays on shared memory: frames of
       that size over UDP need receive buffers larger than the kernel's default. -->
  <data_reader profile_name="/radar/detections">
    <unicastLocatorList>
      <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
    </unicastLocatorList>
  </data_reader>
  <data_reader profile_name="/radar/points">
    <unicastLocatorList>
      <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
    </unicastLocatorList>
  </data_reader>
  <data_reader profile_name="/radar/skeleton">
    <unicastLocatorList>
      <locator><udpv4><address>0.0.0.0</address></udpv4></locator>
    </unicastLocatorList>
  </data_reader>
</profiles>
