<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS 2.14 profile for isolated, single-host runs of the quadrotor graph.

  Loaded through FASTRTPS_DEFAULT_PROFILES_FILE by quad_bringup.dds.graph_environment(), which also
  sets ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that rmw_fastrtps leaves these settings alone
  (with LOCALHOST, rmw_fastrtps appends its own UDPv4 transport without an interface whitelist, and
  that transport binds send sockets on every interface: measured, see dds.py).

  What this restricts (measured with ss -uapn on a two-interface machine):
    * transports: only shared memory and one UDPv4 transport whitelisted to 127.0.0.1; the builtin
      transports (UDPv4 on every interface) are disabled, so every UDP socket binds 127.0.0.1;
    * discovery: unicast only, to 127.0.0.1 (participant ports 0..31 of the domain); no multicast
      socket is opened, so announcements from other hosts can never arrive.
    * writer timing: a 100 ms heartbeat period instead of 3 s (see the data_writer profile).
  What it does not do: authenticate or encrypt anything (these wheels are built without
  DDS-Security), and it does not separate runs on the same host (ROS_DOMAIN_ID does that).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>quad_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- How many participant ports per domain the unicast discovery probes on 127.0.0.1:
             one participant per process, so this bounds the processes of one run. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>quad_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="quad_localhost" is_default_profile="true">
      <rtps>
        <builtin>
          <!-- A participant announces itself 5 times in its first 0.5 s, then every leaseAnnouncement
               (Fast DDS default 3 s). The processes of a run start within a second or two of each other,
               and a pair that missed each other's first announcements met only at the next periodic one:
               the plant started ticking about 2 s later in 4 of 7 runs (measured from quad run to the
               first tick: 7.1-7.5 s against 5.1-5.6 s). Every 1 s bounds that wait (4 of 4 runs 5.0-5.4 s);
               the liveliness lease stays at its 20 s default. -->
          <discovery_config>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
          <!-- An explicit unicast metatraffic locator and no multicast one: Fast DDS then opens no
               multicast discovery socket. The port is left to the RTPS port formula. -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>quad_shm</transport_id>
          <transport_id>quad_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <!-- The participant's asynchronous sender (thread dds.asyn.0.0: resends of reliable data, late
             joiners) at SCHED_OTHER, whatever the process's policy. Under quad run priority (SCHED_FIFO,
             every thread inherits it) this thread once spun at 100 % in two processes of one run (a
             known Fast DDS busy loop, eProsima/Fast-DDS#5272, ros2/rmw_fastrtps#666) and, at real-time
             priority, starved every other thread of the machine for 22 min: the readers it waited on
             never ran again. At SCHED_OTHER a spin costs one core's share, never the graph. -->
        <builtin_controllers_sender_thread>
          <scheduling_policy>0</scheduling_policy>
          <priority>0</priority>
        </builtin_controllers_sender_thread>
      </rtps>
    </participant>
    <!-- Default for every writer: rmw_fastrtps applies the ROS QoS on top and keeps these timings.
         Fast DDS's default heartbeat period is 3 s: a reliable writer learns that a reader has its
         data, or is missing some, only that often, so publisher.wait_for_all_acked() and the repair
         of a lost sample took up to 3 s (measured: 1.5-3.0 s per call). 100 ms bounds both; the
         heartbeat is only sent while some sample is unacknowledged. -->
    <data_writer profile_name="quad_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
