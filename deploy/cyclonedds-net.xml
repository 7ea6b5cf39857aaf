<?xml version="1.0" encoding="UTF-8"?>
<!-- epsil "net" profile: UDP, loopback by default. The control topics carry a 1 ms DDS deadline
     (set in common/dds/qos.c, not here). Multi-host: export EPSIL_DDS_INTERFACE=eth0,
     EPSIL_DDS_MULTICAST=true (or EPSIL_DDS_PEER=<other host>), or drop a sibling file
     cyclonedds-net.local.xml next to this one: it is layered over this file. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${EPSIL_DDS_INTERFACE:-lo}"/>
      </Interfaces>
      <AllowMulticast>${EPSIL_DDS_MULTICAST:-false}</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="${EPSIL_DDS_PEER:-127.0.0.1}"/>
      </Peers>
    </Discovery>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
