<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for the ROS processes hct-rov starts on one machine (the tests,
  the demo, `hct-rov launch`; hct_rov_control/rosenv.py sets FASTRTPS_DEFAULT_PROFILES_FILE to
  this file unless it is set already, and only with localhost discovery).

  Discovery is pairwise. A participant that misses another's first announcements (five, in
  the first 0.5 s) waits for the next periodic one, 3 s by default: a lockstep graph's first
  answer then came about 2 s after its clock started, once 10 s after, and a recorder missed
  the first 3.3 s of a topic. Announcing every 0.5 s bounds such a miss at 0.5 s, for a few
  hundred bytes a second on the loopback. Nothing else differs from the defaults: transports
  and the localhost-only peers are what ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes them.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="hct_rov_localhost" is_default_profile="true">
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
</profiles>
