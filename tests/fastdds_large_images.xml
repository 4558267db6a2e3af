<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for receiving fts_sensing's large images (sensor_msgs/Image,
  PointCloud2) in rclpy / rclcpp / ros2 topic with rmw_fastrtps_cpp.

  RustDDS fragments large samples into many small datagrams; a 256x256 32FC1
  image is ~256 of them per message, which overflows Fast DDS's default socket
  receive buffer (measured: 13 of 30 Hz delivered best effort). With 4 MiB
  socket buffers 256x256 and 512x512 images at 30 Hz arrive 150/150.

  Use:  export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/fastdds_large_images.xml
        export FASTRTPS_DEFAULT_PROFILES_FILE=$FASTDDS_DEFAULT_PROFILES_FILE   (older distros)
  The kernel caps socket buffers at net.core.rmem_max / wmem_max: check that
  they are at least 4194304 (sysctl net.core.rmem_max), or raise them with
  sysctl -w net.core.rmem_max=4194304 net.core.wmem_max=4194304.
  Equivalent without XML: FASTDDS_BUILTIN_TRANSPORTS="DEFAULT?sockets_size=4MB".
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>fts_udpv4_large</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>fts_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="fts_large_images" is_default_profile="true">
      <rtps>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
        <userTransports>
          <transport_id>fts_udpv4_large</transport_id>
          <transport_id>fts_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
