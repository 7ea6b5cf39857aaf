/* QoS of every endpoint, built here and only here from the profile name.
 *  control writers : reliable offered (so the recorder's reliable readers match), never blocking
 *                    (max_blocking_time 0), volatile; KEEP_LAST 1 under shm, net: KEEP_LAST
 *                    EPSIL_NET_WRITER_DEPTH (resends to the recorder) and deadline 2 ms offered
 *                    (EPSIL_DDS_WRITER_DEADLINE_NS)
 *  control readers : best effort, volatile, KEEP_LAST EPSIL_CONTROL_READER_DEPTH (the ring of
 *                    dds/endpoint.h; under shm also the reader's iceoryx queue capacity), net:
 *                    deadline 2 ms (requested, see EPSIL_DDS_READER_DEADLINE_NS)
 *  recorder readers: reliable, KEEP_ALL, volatile, no deadline (loss shows up as seq gaps);
 *                    shm: KEEP_LAST 256 instead, which iceoryx carries zero-copy (KEEP_ALL would
 *                    put every 1 kHz sample of every topic through serialisation and loopback
 *                    UDP); the reader must take at least every ~250 ms, loss is still seq gaps
 *  status          : ServiceStatus, reliable, KEEP_LAST 1 per (service, instance), volatile
 *  run control     : RunControl, reliable, transient local, KEEP_LAST 1 (late joiners see the
 *                    last command, e.g. a restarted service)
 * Status and run control always travel over UDP, also under shm (a 5 s deadline on status,
 * ignore-local on run control make them iceoryx-incompatible): over iceoryx, the key-only sample
 * of an unregistered ServiceStatus instance (bounded string key) crashes Cyclone 0.10.2 in
 * dds_stream_read_key.
 * shm: any finite deadline disables iceoryx for the endpoint in Cyclone 0.10.2, so shm has none;
 * the app monitor (dds/monitor.h) enforces the 1 ms there and counts under both profiles. */
#ifndef EPSIL_DDS_QOS_H
#define EPSIL_DDS_QOS_H

#include <dds/dds.h>

#include "dds/profile.h"

#define EPSIL_DDS_DEADLINE_NS 1000000LL /* net profile, control topics: the period */
/* What the control readers request: the period plus the app monitor's tolerance
 * (EPSIL_MON_TOLERANCE_NS, one period), so both count a sample more than 1 ms late. Requesting
 * exactly 1 ms counted every arrival a few us later than the previous one + 1 ms: 125 000
 * "misses" in a 30 s three-host run (46 % of the samples) against 3 500 arrivals more than
 * 0.5 ms late. DDS's count stays apart from the monitor's (which also counts each lost cycle,
 * by seq). */
#define EPSIL_DDS_READER_DEADLINE_NS 2000000LL
/* What the control writers offer: the same 2 ms (offered <= requested, so they match). Nobody
 * reads a writer's offered-deadline status; what an offer costs is Cyclone's timed-event thread
 * waking once per offered deadline per writer to find that nothing was missed. Offering 1 ms
 * (until 2026-12-14) took 13.2 % of the two CPUs in that thread in a three-host run, 2 ms 8.3 %
 * (perf, 4 s each), and rig-sim's CPU per cycle went from 420 to 231 us. */
#define EPSIL_DDS_WRITER_DEADLINE_NS EPSIL_DDS_READER_DEADLINE_NS
#define EPSIL_STATUS_DEADLINE_NS 5000000000LL
#define EPSIL_RECORDER_SHM_DEPTH 256
/* The recorder's readers carry this user data (EPSIL_QOS_RECORDER_READER): a service finds its
 * writers' recorder matches by it (dds/service.h, the recorder wait). */
#define EPSIL_RECORDER_USERDATA "epsil-recorder"
/* net: control writers keep this many samples per instance so the recorder's reliable reader
 * can have a lost datagram resent (with 1 the next cycle overwrote it: a gap); the best-effort
 * control readers only ever see the newest, so their latency is unchanged */
#define EPSIL_NET_WRITER_DEPTH 32
/* control readers: samples kept per instance (the ring of epsil_input, dds/endpoint.h). Under
 * shm Cyclone 0.10 sizes the reader's iceoryx queue to this depth, and the queue drops the oldest
 * when full: with 8, one 8 ms stall of a service's process (its listener thread too) on this
 * 2-core VM lost 7 cycles of RigSensors at rack-fusion that the recorder got (1 run in 3 of the
 * 5 s stack test); 32 rides out the stalls seen here (6/6 runs, 0 input gaps) for 8 KiB per input */
#define EPSIL_CONTROL_READER_DEPTH 32

typedef enum epsil_qos_role {
    EPSIL_QOS_CONTROL_WRITER,
    EPSIL_QOS_CONTROL_READER,
    EPSIL_QOS_CONTROL_READER_KEYED,
    EPSIL_QOS_RECORDER_READER,
    EPSIL_QOS_STATUS,
    EPSIL_QOS_RUN_CONTROL,
} epsil_qos_role;

/* A new QoS object (free with dds_delete_qos), never NULL. */
dds_qos_t *epsil_qos_new(epsil_profile p, epsil_qos_role role);

#endif
