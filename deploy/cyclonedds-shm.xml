<?xml version="1.0" encoding="UTF-8"?>
<!-- epsil "shm" profile: iceoryx zero-copy between processes on one host; iox-roudi must run
     first (tools/epsil up starts it with deploy/roudi.toml). Discovery and the topics iceoryx
     cannot carry (ServiceStatus, RunControl: strings; the recorder's KEEP_ALL readers) use
     loopback UDP. Control topics have an infinite DDS deadline here (any finite deadline
     disables shm in Cyclone 0.10.2): the 1 ms deadline is enforced by common/dds/monitor.c.
     Overrides: EPSIL_DDS_INTERFACE, EPSIL_DDS_PEER, EPSIL_DDS_MULTICAST, or a sibling file
     cyclonedds-shm.local.xml layered over this one. -->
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
    <SharedMemory>
      <Enable>true</Enable>
      <LogLevel>warn</LogLevel>
    </SharedMemory>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
