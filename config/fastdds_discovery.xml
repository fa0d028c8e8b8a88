<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults for radarpose node processes (radarpose run / demo, the launch files).
  A participant announces itself 20 times at 50 ms after it starts (Fast DDS: 5 at 100 ms), then every
  second (Fast DDS: 3 s): a restarted node is found within about a second even when its first
  announcements are missed, instead of waiting for the next 3 s announcement (docs/reliability.md).
  Used only when the environment names no Fast DDS profile file of its own.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="radarpose_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
