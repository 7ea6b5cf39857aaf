<?xml version="1.0" encoding="utf-8"?>
<!-- epsil net-secure permissions template for identity "tooling": epsil up / operator tools: arm, disarm, stop; observe the actuator topics. Replaying actuator topics needs a dedicated identity.
     scripts/make-security.sh fills @SUBJECT@ (the certificate subject it issues), @NOT_BEFORE@
     and @NOT_AFTER@, then signs the result with the permissions CA (permissions.p7s).
     Only the access-controlled topics (governance.xml: ActuatorCommand, TieRodCommand,
     RunControl) need grants; every other topic is open and needs none. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="epsil_tooling">
      <subject_name>@SUBJECT@</subject_name>
      <validity>
        <not_before>@NOT_BEFORE@</not_before>
        <not_after>@NOT_AFTER@</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>230</max></id_range>
        </domains>
        <publish>
          <topics>
            <topic>RunControl</topic>
          </topics>
        </publish>
        <subscribe>
          <topics>
            <topic>ActuatorCommand</topic>
            <topic>TieRodCommand</topic>
            <topic>RunControl</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
