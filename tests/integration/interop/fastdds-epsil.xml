<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS 2.x participant profile "epsil_net": joins a bench on the net profile
     (deploy/cyclonedds-net.xml) on this host. The bench disables multicast and its participants
     take indices 0..60 (MaxAutoParticipantIndex), so a Fast DDS participant must probe the
     unicast discovery ports of all 61 indices on the peer (maxInitialPeersRange 61; Fast DDS
     probes 4 by default and then only finds a bench started after it). Other host: replace
     127.0.0.1 by the bench's address and the interface white list by the local one.
     Load it with DomainParticipantFactory::load_XML_profiles_file() or
     FASTRTPS_DEFAULT_PROFILES_FILE (docs/interop.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>epsil_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>61</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="epsil_net" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>epsil_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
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
