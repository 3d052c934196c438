<?xml version="1.0" encoding="UTF-8"?>
<!--
  hybridnet's default Fast DDS profile: every DDS socket on 127.0.0.1, plus shared memory.
  hybridnet_nodes.dds points FASTRTPS_DEFAULT_PROFILES_FILE here unless the user chose a
  profile, and sets ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: under LOCALHOST,
  rmw_fastrtps (Jazzy) appends its own SHM and unrestricted UDPv4 transports to these, and
  the latter binds output sockets to 0.0.0.0 and to every interface's address.
  docs/ros_interface.md, "DDS stays on this host".
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hybridnet_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- Input and output sockets are bound to the whitelisted addresses only. -->
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- What rmw_fastrtps uses for LOCALHOST: about the number of ROS 2 processes of
             this host that the initial peer below can reach. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>hybridnet_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hybridnet_loopback_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>hybridnet_udp_loopback</transport_id>
          <transport_id>hybridnet_shm</transport_id>
        </userTransports>
        <!-- The builtin UDPv4 transport listens on 0.0.0.0. -->
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- A unicast discovery locator and no multicast one: no multicast socket, which
               would be bound to 239.255.0.1. -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <!-- Without multicast, participants find each other by announcing to the
               discovery ports of 127.0.0.1 (what LOCALHOST does). -->
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
