<?xml version="1.0" encoding="UTF-8"?>
<!-- epsil "net-secure" profile: the "net" profile (UDP, loopback by default, same
     EPSIL_DDS_INTERFACE / EPSIL_DDS_MULTICAST / EPSIL_DDS_PEER variables) plus DDS Security:
     PKI authentication, signed access control and AES-GCM encryption of the actuator topics
     (ActuatorCommand, TieRodCommand, RunControl; rules in security/governance.xml).
     Needs, per process:
       EPSIL_SECURITY_DIR       directory made by scripts/make-security.sh DIR
       EPSIL_SECURITY_IDENTITY  identity under it: controller, rig-sim, shaper, vehicle-gateway,
                                rack-fusion, recorder, tooling or monitor
     (Cyclone expands ${...} in this file when it reads it; a missing variable is an error).
     No shared memory: Cyclone 0.10 does not combine iceoryx with security. -->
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
    <Internal>
      <HeartbeatInterval>20ms</HeartbeatInterval>
    </Internal>
    <Security>
      <Authentication>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_auth.so"
                 initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
        <IdentityCA>file:${EPSIL_SECURITY_DIR:?set EPSIL_SECURITY_DIR}/ca.pem</IdentityCA>
        <IdentityCertificate>file:${EPSIL_SECURITY_DIR}/${EPSIL_SECURITY_IDENTITY:?set EPSIL_SECURITY_IDENTITY}/identity.pem</IdentityCertificate>
        <PrivateKey>file:${EPSIL_SECURITY_DIR}/${EPSIL_SECURITY_IDENTITY}/identity.key</PrivateKey>
      </Authentication>
      <AccessControl>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_ac.so"
                 initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
        <PermissionsCA>file:${EPSIL_SECURITY_DIR}/ca.pem</PermissionsCA>
        <Governance>file:${EPSIL_SECURITY_DIR}/governance.p7s</Governance>
        <Permissions>file:${EPSIL_SECURITY_DIR}/${EPSIL_SECURITY_IDENTITY}/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic>
        <Library path="/usr/lib/x86_64-linux-gnu/libddsc0debian/libdds_security_crypto.so"
                 initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
      </Cryptographic>
    </Security>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
