/* Deploy profiles (shm: iceoryx zero-copy on one host, net: UDP) and participant creation.
 * The profile name selects the Cyclone XML in deploy/ and the QoS (dds/qos.h): one place. */
#ifndef EPSIL_DDS_PROFILE_H
#define EPSIL_DDS_PROFILE_H

#include <stddef.h>

#include <dds/dds.h>

#include "core/error.h"

/* net-secure: net plus DDS Security on the actuator topics (deploy/cyclonedds-net-secure.xml,
 * deploy/security/); needs $EPSIL_SECURITY_DIR (made by scripts/make-security.sh) and
 * $EPSIL_SECURITY_IDENTITY (controller, shaper, ...). Everything else as net. */
typedef enum epsil_profile { EPSIL_PROFILE_SHM = 0, EPSIL_PROFILE_NET = 1, EPSIL_PROFILE_NET_SECURE = 2 } epsil_profile;

/* "shm" / "net" / "net-secure" -> profile. Returns 0 or -EINVAL (err names the bad value). */
int epsil_profile_parse(const char *name, epsil_profile *ret, epsil_error *err);
const char *epsil_profile_name(epsil_profile p);

/* Directory holding cyclonedds-*.xml and roudi.toml: $EPSIL_DEPLOY_DIR, else the source tree's
 * deploy/, else the installed share/epsil. Returns 0 or -ENOENT. */
int epsil_deploy_dir(char *out, size_t outlen, epsil_error *err);

/* Cyclone config URI of a profile: $EPSIL_DDS_CONFIG (a file) if set, else
 * DEPLOY/cyclonedds-PROFILE.xml, plus DEPLOY/cyclonedds-PROFILE.local.xml layered over it when
 * present. net-secure (without $EPSIL_DDS_CONFIG): -EINVAL naming the variable when
 * EPSIL_SECURITY_DIR or EPSIL_SECURITY_IDENTITY is unset, -ENOENT naming the missing file.
 * Returns 0 or negative errno. */
int epsil_profile_uri(epsil_profile p, char *out, size_t outlen, epsil_error *err);

/* Layered over the profile's file by epsil_profile_apply: Cyclone's write batching. A write then
 * delivers to the readers in its own process at once and leaves the network send to a flush
 * (dds/endpoint.h: epsil_write flushes, epsil_write_later waits for epsil_flush), so a cycle
 * that runs on to a same-process reader no longer waits for the sends before it (dds_write
 * sends, then delivers locally). Not in the XML files: ddsperf and other peers read those, and
 * they never flush. */
#define EPSIL_DDS_BATCH_XML "<CycloneDDS><Domain><Internal><WriteBatch>true</WriteBatch></Internal></Domain></CycloneDDS>"

/* Set CYCLONEDDS_URI for this process (and its children) from the profile, plus
 * EPSIL_DDS_BATCH_XML. */
int epsil_profile_apply(epsil_profile p, epsil_error *err);

/* ROS 2 naming: every epsil topic under "rt/<Topic>" with the type name
 * "epsil::msg::dds_::<Type>_" (the names rmw_cyclonedds gives a ROS 2 message epsil/msg/<Type>),
 * so ROS 2 tools see the bench (docs/interop.md). Off by default: the plain names ("RackState",
 * "epsil::RackState"). On when $EPSIL_DDS_ROS2_NAMES is "1"; the service shell sets it from
 * [dds] ros2_names (epsil_dds_naming_apply) before its participant, and children inherit it. Both
 * ends of a topic must agree: a plain-name endpoint does not match a ROS 2-named one. */
#define EPSIL_DDS_ROS2_NAMES_ENV "EPSIL_DDS_ROS2_NAMES"
int epsil_dds_ros2_names(void);
/* ros2_names 1: set $EPSIL_DDS_ROS2_NAMES=1 for this process and its children; 0: leave the
 * environment as it is (the variable alone may turn the naming on). Returns 0 or negative errno. */
int epsil_dds_naming_apply(int ros2_names, epsil_error *err);
/* The ROS 2 names of a plain topic name ("RackState" -> "rt/RackState") and of an IDL type name
 * ("epsil::RackState" -> "epsil::msg::dds_::RackState_": the module, "msg::dds_::", the last
 * component and '_'). Return 0, or -ENAMETOOLONG when out is too small (out then ""). */
int epsil_ros2_topic_name(const char *name, char *out, size_t outlen);
int epsil_ros2_type_name(const char *type_name, char *out, size_t outlen);

/* 1 if an iceoryx RouDi answers on this host (its socket accepts a connection), else 0. */
int epsil_roudi_running(void);

/* Apply the profile and create a participant on `domain`. shm: fails fast with -EHOSTDOWN and a
 * clear message when RouDi is not running (Cyclone would block about a minute). Returns the
 * participant handle (> 0) or negative errno. */
dds_entity_t epsil_participant_create(epsil_profile p, int domain, epsil_error *err);
/* The same with a Cyclone XML fragment layered last (over the profile and EPSIL_DDS_BATCH_XML);
 * NULL for none. Cyclone reads it when the process's first participant of the domain is made. */
dds_entity_t epsil_participant_create_xml(epsil_profile p, int domain, const char *extra_xml, epsil_error *err);

/* The recorder's receive sockets: 8 MiB asked (the kernel grants up to net.core.rmem_max, then
 * doubles it: 8 MB with this machine's 4 MB). Cyclone's default (1 MiB asked, 2 MB granted)
 * holds about 140 ms of the three-host stream (10 000 datagrams a second of ~1.5 kB kernel
 * memory each); a recorder held up longer overflows it, and the writers keep only
 * EPSIL_NET_WRITER_DEPTH samples to resend: a gap. The socket's memory is only used while the
 * recorder is behind. */
#define EPSIL_DDS_RECORDER_XML                                                                   \
    "<CycloneDDS><Domain><Internal><SocketReceiveBufferSize min=\"default\" max=\"8MiB\"/>"       \
    "</Internal></Domain></CycloneDDS>"

#endif
