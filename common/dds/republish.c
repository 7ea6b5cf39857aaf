/* epsil replay --publish (dds/republish.h). */
#include "dds/republish.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core/clock.h"
#include "dds/endpoint.h"
#include "dds/profile.h"
#include "dds/service.h"

int epsil_republish(epsil_recording *r, const epsil_republish_opts *o, epsil_error *err)
{
    const char *profile = o->profile ? o->profile : "net";
    const int domain = o->domain, keep_time = o->keep_time, with_run_control = o->with_run_control;
    const double speed = o->speed, loops = o->loops;
    epsil_profile prof;
    int rc = epsil_profile_parse(profile, &prof, err);
    if (rc < 0)
        return rc;
    dds_entity_t pp = epsil_participant_create(prof, domain, err);
    if (pp < 0)
        return (int)pp;
    epsil_writers wr[EPSIL_REC_NTOPICS]; /* (a side-routed topic: one per side) */
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
        const epsil_topic_info *di = epsil_topic_find(epsil_rec_topic_get((epsil_rec_topic)t)->name);
        if (!di) {
            dds_delete(pp);
            return epsil_fail(err, -EINVAL, "topic %s unknown to dds/endpoint.h", epsil_rec_topic_get((epsil_rec_topic)t)->name);
        }
        if ((rc = epsil_writers_create(&wr[t], pp, prof, di->id, err)) < 0) {
            dds_delete(pp);
            return rc;
        }
    }
    uint64_t k0 = 0, k1 = 0;
    if (epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, -1, &k0, &k1) < 0) {
        dds_delete(pp);
        return epsil_fail(err, -ENODATA, "%s: no RigSensors recorded: nothing to pace the replay by", r->path);
    }
    /* give discovery a moment so the first cycles reach the tools */
    epsil_period per;
    const int64_t period_ns = (int64_t)llround(r->period_s * 1e9 / (speed > 0 ? speed : 1.0));
    uint64_t published = 0;
    for (double loop = 0; loop < loops && rc == 0; loop++) {
        size_t cur[EPSIL_REC_NTOPICS] = { 0 };
        epsil_period_init(&per, period_ns, epsil_now_ns() + 500000000LL);
        epsil_period_wait(&per);
        for (uint64_t k = k0; k <= k1; k++) {
            const epsil_RigSensors *rs = epsil_recording_find(r, EPSIL_REC_RIG_SENSORS, 0, k);
            const int64_t now = epsil_now_ns();
            for (int t = 0; t < EPSIL_REC_NTOPICS; t++) {
                const epsil_rec_topic_info *ti = epsil_rec_topic_get((epsil_rec_topic)t);
                const int by_time = t == EPSIL_REC_SERVICE_STATUS || t == EPSIL_REC_RUN_CONTROL;
                if (t == EPSIL_REC_RUN_CONTROL && !with_run_control)
                    continue;   /* a recorded stop would end the services on that domain */
                while (cur[t] < r->n[t]) {
                    const void *row = epsil_recording_row(r, (epsil_rec_topic)t, cur[t]);
                    if (by_time) {
                        int64_t ts;
                        memcpy(&ts, (const char *)row + ti->t_source_offset, sizeof ts);
                        if (!rs || ts > rs->t_source_ns)
                            break;
                    } else if (epsil_rec_seq(ti, row) > k) {
                        break;
                    }
                    unsigned char buf[sizeof(epsil_ServiceStatus)];
                    memcpy(buf, row, ti->size);
                    if (!keep_time)
                        memcpy(buf + ti->t_source_offset, &now, sizeof now);
                    epsil_writers_write(&wr[t], buf, ti->size);
                    published++;
                    cur[t]++;
                }
            }
            epsil_period_wait(&per);
        }
    }
    fprintf(stderr, "epsil replay: published %llu samples (cycles %llu..%llu), %llu late wake-ups\n",
            (unsigned long long)published, (unsigned long long)k0, (unsigned long long)k1,
            (unsigned long long)per.late);
    dds_delete(pp);
    return rc;
}

