#include "dds/qos.h"

#include "dds/monitor.h"

_Static_assert(EPSIL_DDS_READER_DEADLINE_NS == EPSIL_DDS_DEADLINE_NS + EPSIL_MON_TOLERANCE_NS,
               "the DDS readers request the app monitor's deadline");

dds_qos_t *epsil_qos_new(epsil_profile p, epsil_qos_role role)
{
    dds_qos_t *q = dds_create_qos();
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    /* the shm checks want these present explicitly: automatic liveliness, infinite deadline */
    dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
    dds_qset_deadline(q, DDS_INFINITY);
    switch (role) {
    case EPSIL_QOS_CONTROL_WRITER:
        dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, 0);
        dds_qset_history(q, DDS_HISTORY_KEEP_LAST, p == EPSIL_PROFILE_SHM ? 1 : EPSIL_NET_WRITER_DEPTH);
        if (p != EPSIL_PROFILE_SHM) /* net, net-secure */
            dds_qset_deadline(q, EPSIL_DDS_WRITER_DEADLINE_NS);
        break;
    case EPSIL_QOS_CONTROL_READER:
    case EPSIL_QOS_CONTROL_READER_KEYED:
        dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
        /* the ring of dds/endpoint.h: a service that falls behind still gets every cycle */
        dds_qset_history(q, DDS_HISTORY_KEEP_LAST, EPSIL_CONTROL_READER_DEPTH);
        if (p != EPSIL_PROFILE_SHM) /* net, net-secure */
            dds_qset_deadline(q, EPSIL_DDS_READER_DEADLINE_NS);
        break;
    case EPSIL_QOS_RECORDER_READER:
        dds_qset_userdata(q, EPSIL_RECORDER_USERDATA, sizeof EPSIL_RECORDER_USERDATA - 1);
        dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
        if (p == EPSIL_PROFILE_SHM) /* deep KEEP_LAST stays on iceoryx: no copy, no UDP per sample */
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, EPSIL_RECORDER_SHM_DEPTH);
        else
            dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
        break;
    case EPSIL_QOS_STATUS:
        dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(10));
        dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
        /* 1 Hz topic: a 5 s deadline, which also keeps it off iceoryx (see qos.h) */
        dds_qset_deadline(q, EPSIL_STATUS_DEADLINE_NS);
        break;
    case EPSIL_QOS_RUN_CONTROL:
        dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
        dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
        dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
        /* no process reads its own run control; this keeps it off iceoryx (see qos.h) */
        dds_qset_ignorelocal(q, DDS_IGNORELOCAL_PARTICIPANT);
        break;
    }
    return q;
}
