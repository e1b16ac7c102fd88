<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile the playback node uses unless you configure Fast DDS yourself
  (FASTRTPS_DEFAULT_PROFILES_FILE, FASTDDS_DEFAULT_PROFILES_FILE or
  FASTDDS_BUILTIN_TRANSPORTS set, or MPI08_ROS_FASTDDS_PROFILE=0).

  The default shared-memory segment (512 KB) cannot carry a 1 MB MPI08 mask, so
  Fast DDS would send every image over UDP loopback in 64 KB fragments: slow,
  bursty, and lossy for a Python subscriber. A 32 MB segment carries several
  frames of 8 views. Only the publishing participant needs it; subscribers keep
  their defaults. UDPv4 stays available for other hosts.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>mpi08_shm</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>mpi08_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="mpi08_playback_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>mpi08_shm</transport_id>
        <transport_id>mpi08_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
