<?xml version="1.0" encoding="UTF-8"?>
<!-- amb_plant's Fast DDS 2.14 profile (amb_plant/nodes/dds_profile.py loads it): shared memory and UDPv4 on
     127.0.0.1 only; discovery by unicast to 127.0.0.1 (no multicast). Every socket is on loopback.
     AMB_DDS_INTERFACE=eth0 opens UDP to that interface too (the lines between the "loopback only"
     markers are then left out, so discovery is by multicast there). Usable on its own:
     FASTRTPS_DEFAULT_PROFILES_FILE=this file ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>amb_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>amb_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
          <!-- opened -->
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="amb_plant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>amb_shm</transport_id>
          <transport_id>amb_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <!-- loopback only -->
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <!-- loopback only -->
      </rtps>
    </participant>
  </profiles>
</dds>
