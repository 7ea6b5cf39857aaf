<?xml version="1.0" encoding="utf-8"?>
<!-- epsil "net-secure" governance (OMG DDS Security 1.1). Signed by the permissions CA into
     governance.p7s by scripts/make-security.sh; Cyclone reads only the signed copy.

     Decision: allow_unauthenticated_participants = true. Participants without security
     (epsil monitor, cyclonedds ps, rosbag-like tools, a service started with profile "net") may
     join and read/write the OPEN topics (status, sensors, vehicle state). They never discover
     nor receive the three actuator topics below: those are access controlled (a participant
     needs a valid identity from the epsil CA AND a grant in its signed permissions), their
     discovery and liveliness go over the secure builtin endpoints, and their data and metadata
     are encrypted (AES-GCM, keys exchanged only with authenticated, permitted peers).
     rtps_protection_kind is NONE on purpose: with ENCRYPT, Cyclone 0.10 stops serving the open
     topics to unauthenticated participants (measured with tests/integration/test_security.c:
     the non-secure reader got 0 ServiceStatus samples with ENCRYPT, 79 with NONE, the actuator
     topics protected either way), and whole-message protection would only duplicate the
     per-topic protection of the actuator topics. Set allow_unauthenticated_participants to false (and optionally
     rtps_protection_kind to ENCRYPT) for a closed bench where every participant has an identity. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>230</max></id_range>
      </domains>
      <allow_unauthenticated_participants>true</allow_unauthenticated_participants>
      <!-- authenticated participants must also hold a signed permissions grant for the domain -->
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <!-- The topics that move the actuators. First matching rule wins. -->
        <topic_rule>
          <topic_expression>ActuatorCommand</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
        <topic_rule>
          <topic_expression>TieRodCommand</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
        <topic_rule>
          <topic_expression>RunControl</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
        <!-- Everything else (RigSensors, ActuatorFeedback, RackState, TieRodTarget,
             DriverCommand, VehicleState, ServiceStatus): open, readable by anyone on the domain. -->
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>false</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>false</enable_read_access_control>
          <enable_write_access_control>false</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
