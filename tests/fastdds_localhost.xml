<?xml version="1.0" encoding="UTF-8"?>
<!--
  Test-harness fallback when no private network namespace can be made
  (tests/netns_run.sh): like fastdds_large_images.xml, but the UDPv4 transport
  is restricted to the loopback interface, so Fast DDS sends nothing on any
  other address. Used together with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  (and FTS_DDS_LOCALHOST_ONLY=1 for our RustDDS nodes).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>fts_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1" netmask_filter="OFF"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="fts_localhost" is_default_profile="true">
      <rtps>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
        <userTransports>
          <transport_id>fts_udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
