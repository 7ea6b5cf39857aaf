/* The live dashboard's reader thread: its own best-effort readers of the chain's topics, every
 * sample into the display decimator (dashboard/frame.h), ServiceStatus and RunControl into the
 * verdict, the end of the run, the run directory's links and plots (dashboard/dashboard.h). */
#include "dashboard/dashboard_priv.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "analysis/analyze.h"
#include "core/clock.h"
#include "core/log.h"
#include "dds/endpoint.h"
#include "epsil_control.h"
#include "epsil_rig.h"
#include "epsil_vehicle.h"
#include "io/recording.h"

#define TAG "dashboard"
#define DASH_TAKE 32
#define DASH_POLL_NS 4000000LL          /* take every 4 ms: the readers keep 32 samples */
#define DASH_TICK_NS 50000000LL         /* frames at 20 Hz */
#define DASH_STALL_NS 150000000LL       /* no sample this long: close the open bins */
#define DASH_END_SILENCE_NS 2000000000LL /* the run is over when the stream is silent this long */

#ifndef EPSIL_DASHBOARD_INSTALL_DIR
#define EPSIL_DASHBOARD_INSTALL_DIR "/usr/local/share/epsil/dashboard"
#endif

void epsil_dashboard_defaults(epsil_dashboard_opts *o)
{
    memset(o, 0, sizeof *o);
    o->profile_name = "shm";
    o->bind = "127.0.0.1";
    o->port = 8160;
    o->bin_s = 0.02;
    o->history_s = 30.0;
}

static int is_file(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

static int find_page_dir(epsil_dashboard *d, epsil_error *err)
{
    const char *env = getenv("EPSIL_DASHBOARD_DIR");
    const char *cands[4] = { d->o.page_dir, env, EPSIL_SOURCE_ROOT "/share/dashboard", EPSIL_DASHBOARD_INSTALL_DIR };
    for (int i = 0; i < 4; i++) {
        char probe[PATH_MAX + 16];
        if (!cands[i] || !cands[i][0])
            continue;
        snprintf(probe, sizeof probe, "%s/index.html", cands[i]);
        if (is_file(probe)) {
            snprintf(d->page_dir, sizeof d->page_dir, "%s", cands[i]);
            return 0;
        }
    }
    return epsil_fail(err, -ENOENT, "no dashboard page (index.html) in %s$EPSIL_DASHBOARD_DIR=%s, %s/share/dashboard, %s",
                      d->o.page_dir ? d->o.page_dir : "", env ? env : "", EPSIL_SOURCE_ROOT,
                      EPSIL_DASHBOARD_INSTALL_DIR);
}

static void feed(epsil_dashboard *d, int ch, uint64_t seq, double v)
{
    if (epsil_dash_decim_add(&d->decim, ch, seq, v) < 0)
        return;
    if (!d->latest.have[ch] || seq >= d->latest.seq[ch]) {
        d->latest.have[ch] = 1;
        d->latest.seq[ch] = seq;
        d->latest.v[ch] = v;
    }
}

static void feed_eq19(epsil_dashboard *d, int side, int which, uint64_t seq, double v)
{
    double e;
    if (epsil_dash_eq19_add(&d->eq19[side], which, seq, v, &e))
        feed(d, side ? EPSIL_DASH_ERR_R : EPSIL_DASH_ERR_L, seq, e);
}

/* One control sample of reader r into the channels (under the lock). */
static void on_sample(epsil_dashboard *d, int r, const void *s)
{
    switch (r) {
    case DASH_RD_RIG: {
        const epsil_RigSensors *x = s;
        feed(d, EPSIL_DASH_SW_ANGLE, x->seq, x->sw_angle_rad);
        feed(d, EPSIL_DASH_SW_TORQUE, x->seq, x->sw_torque_Nm);
        break;
    }
    case DASH_RD_RACK: {
        const epsil_RackState *x = s;
        feed(d, EPSIL_DASH_RACK_POS, x->seq, x->rack_pos_m);
        break;
    }
    case DASH_RD_VEHICLE: {
        const epsil_VehicleState *x = s;
        feed(d, EPSIL_DASH_SPEED, x->seq, x->speed_mps);
        feed(d, EPSIL_DASH_LAT_ACC, x->seq, x->lat_acc_mps2);
        break;
    }
    case DASH_RD_CMD: {
        const epsil_ActuatorCommand *x = s;
        int side = x->side ? 1 : 0;
        feed(d, side ? EPSIL_DASH_TARGET_R : EPSIL_DASH_TARGET_L, x->seq, x->force_target_N);
        feed(d, side ? EPSIL_DASH_FSM_R : EPSIL_DASH_FSM_L, x->seq, (double)x->fsm_state);
        feed_eq19(d, side, 0, x->seq, x->force_target_N);
        epsil_dash_verdict_fsm(&d->verdict, side, x->fsm_state);
        break;
    }
    default: {
        const epsil_ActuatorFeedback *x = s;
        int side = x->side ? 1 : 0;
        feed(d, side ? EPSIL_DASH_LOAD_R : EPSIL_DASH_LOAD_L, x->seq, x->loadcell_force_N);
        feed_eq19(d, side, 1, x->seq, x->loadcell_force_N);
        break;
    }
    }
}

static const epsil_topic_id reader_topic[DASH_RD_N] = { EPSIL_T_RIG_SENSORS,      EPSIL_T_RACK_STATE,
                                                        EPSIL_T_VEHICLE_STATE,    EPSIL_T_ACTUATOR_COMMAND,
                                                        EPSIL_T_ACTUATOR_FEEDBACK, EPSIL_T_ACTUATOR_FEEDBACK };

/* Take everything pending from the control readers. Returns the samples taken. */
static int take_control(epsil_dashboard *d)
{
    static _Thread_local unsigned char buf[DASH_TAKE][EPSIL_SAMPLE_MAX];
    void *ptrs[DASH_TAKE];
    dds_sample_info_t info[DASH_TAKE];
    int total = 0;
    for (int r = 0; r < DASH_RD_N; r++) {
        for (;;) {
            for (int i = 0; i < DASH_TAKE; i++)
                ptrs[i] = buf[i];
            int n = dds_take_mask(d->rd[r], ptrs, info, DASH_TAKE, DASH_TAKE, EPSIL_TAKE_MASK);
            if (n <= 0)
                break;
            pthread_mutex_lock(&d->lock);
            for (int i = 0; i < n; i++)
                if (info[i].valid_data && epsil_sample_valid(reader_topic[r], buf[i]))
                    on_sample(d, r, buf[i]);
            pthread_mutex_unlock(&d->lock);
            total += n;
            if (n < DASH_TAKE)
                break;
        }
    }
    return total;
}

static void take_status(epsil_dashboard *d, int64_t now)
{
    epsil_ServiceStatus st;
    void *p = &st;
    dds_sample_info_t info;
    memset(&st, 0, sizeof st);
    while (dds_take_mask(d->rd_status, &p, &info, 1, 1, EPSIL_TAKE_MASK) == 1) {
        if (!info.valid_data)
            continue;
        pthread_mutex_lock(&d->lock);
        epsil_dash_verdict_status(&d->verdict, &st);
        /* the set's own bookkeeping: one sample at a time through its poll is not possible, so
         * keep the newest per (service, instance) here the way epsil_status_set_poll does */
        int k = epsil_status_set_index(d->status, st.service, st.instance);
        if (k < 0 && d->status->n < EPSIL_STATUS_SET_MAX)
            k = d->status->n++;
        if (k >= 0) {
            d->status->st[k] = st;
            d->status->rx_ns[k] = now;
            d->status->received[k]++;
            d->status_new = 1;
        }
        pthread_mutex_unlock(&d->lock);
    }
    epsil_RunControl rc;
    p = &rc;
    while (dds_take_mask(d->rd_rc, &p, &info, 1, 1, EPSIL_TAKE_MASK) == 1) {
        if (!info.valid_data)
            continue;
        pthread_mutex_lock(&d->lock);
        epsil_dash_verdict_command(&d->verdict, rc.command);
        if (rc.command == 1 && d->run_state && strcmp(d->run_state, "ended") == 0)
            d->run_state = "running"; /* a new arm */
        pthread_mutex_unlock(&d->lock);
    }
}

static void add_link(epsil_dashboard *d, const char *rel)
{
    if (d->nlinks >= DASH_MAX_LINKS)
        return;
    size_t k = d->nlinks++;
    snprintf(d->link_name[k], sizeof d->link_name[k], "%s", rel);
    snprintf(d->link_href[k], sizeof d->link_href[k], "/run/%s", rel);
    snprintf(d->link_path[k], sizeof d->link_path[k], "%s/%s", d->run_dir, rel);
}

static int wanted_file(const char *name)
{
    const char *dot = strrchr(name, '.');
    return dot && (strcmp(dot, ".h5") == 0 || strcmp(dot, ".png") == 0 || strcmp(dot, ".json") == 0 ||
                   strcmp(dot, ".csv") == 0 || strcmp(dot, ".txt") == 0);
}

/* The run directory's recording, plots and summaries (and those of RUN_DIR/plots). */
static void list_links(epsil_dashboard *d)
{
    static const char *const sub[2] = { "", "plots" };
    d->nlinks = 0;
    char rec[PATH_MAX + 16];
    snprintf(rec, sizeof rec, "%s/recording.h5", d->run_dir);
    if (is_file(rec))
        add_link(d, "recording.h5");
    for (int s = 0; s < 2; s++) {
        char dir[PATH_MAX + 8];
        snprintf(dir, sizeof dir, "%s%s%s", d->run_dir, s ? "/" : "", sub[s]);
        DIR *dd = opendir(dir);
        if (!dd)
            continue;
        struct dirent *e;
        char names[DASH_MAX_LINKS][96];
        int n = 0;
        while ((e = readdir(dd)) && n < DASH_MAX_LINKS)
            if (e->d_name[0] != '.' && wanted_file(e->d_name) && strcmp(e->d_name, "recording.h5") != 0 &&
                strlen(e->d_name) < sizeof names[0])
                snprintf(names[n++], sizeof names[0], "%s", e->d_name);
        closedir(dd);
        qsort(names, (size_t)n, sizeof names[0], (int (*)(const void *, const void *))strcmp);
        for (int i = 0; i < n; i++) {
            char rel[128];
            snprintf(rel, sizeof rel, "%s%s%s", sub[s], s ? "/" : "", names[i]);
            add_link(d, rel);
        }
    }
}

/* epsil analyze's force-tracking plots of the recording into RUN_DIR/plots. */
static void make_plots(epsil_dashboard *d)
{
    char rec[PATH_MAX + 16], dir[PATH_MAX + 8];
    snprintf(rec, sizeof rec, "%s/recording.h5", d->run_dir);
    snprintf(dir, sizeof dir, "%s/plots", d->run_dir);
    epsil_error err = { 0 };
    epsil_run_table *t = NULL;
    epsil_analyze_options ao;
    epsil_analyze_result res;
    epsil_analyze_defaults(&ao);
    if (epsil_recording_to_table(rec, &t, &err) < 0 || epsil_analyze_table_opts(t, &ao, &res, &err) < 0 ||
        epsil_analyze_plots(t, &ao, &res, dir, &err) < 0)
        epsil_warn(TAG, "no analysis plots for %s: %s", rec, err.msg);
    epsil_run_table_free(t);
}

/* The run is over: wait for the recorder's file (its status gone, the file there), then the
 * plots and the links. Returns 1 when done. */
static int finish_run(epsil_dashboard *d, int64_t now, int64_t ended_ns)
{
    if (!d->run_dir[0])
        return 1;
    char rec[PATH_MAX + 16];
    snprintf(rec, sizeof rec, "%s/recording.h5", d->run_dir);
    pthread_mutex_lock(&d->lock);
    int k = epsil_status_set_index(d->status, "recorder", -1);
    int recorder_alive = k >= 0 && now - d->status->rx_ns[k] < 1500000000LL;
    pthread_mutex_unlock(&d->lock);
    int waited_out = now - ended_ns > 15000000000LL;
    if (!waited_out && (recorder_alive || !epsil_recording_is_recorder_file(rec)))
        return 0;
    if (d->o.analyze && is_file(rec))
        make_plots(d);
    pthread_mutex_lock(&d->lock);
    list_links(d);
    d->links_ready = 1;
    pthread_mutex_unlock(&d->lock);
    return 1;
}

/* A snapshot of the per-topic rows about once a second, while statuses come. */
static void snapshot_status(epsil_dashboard *d, int64_t now)
{
    pthread_mutex_lock(&d->lock);
    if (d->status_new && now - d->snap_ns >= 900000000LL && d->latest.have[EPSIL_DASH_SW_ANGLE]) {
        epsil_dash_status_snap *sn = &d->snaps[d->snap_count % DASH_SNAPS];
        sn->t_s = (double)d->latest.seq[EPSIL_DASH_SW_ANGLE] * 0.001;
        sn->n = epsil_dash_topics(d->status->st, (size_t)d->status->n, sn->rows, EPSIL_DASH_MAX_TOPICS);
        d->snap_count++;
        d->snap_ns = now;
        d->status_new = 0;
    }
    pthread_mutex_unlock(&d->lock);
}

/* Run state: waiting -> running (samples) -> ended (a stop, a silent stream, or asked). */
static void run_state_step(epsil_dashboard *d, int64_t now, int64_t last_sample, int64_t *ended_ns)
{
    pthread_mutex_lock(&d->lock);
    const char *s = d->run_state;
    int stop_given = d->verdict.arm_given == 3;
    if (strcmp(s, "ended") != 0 && last_sample > 0 && now - last_sample < DASH_END_SILENCE_NS && !stop_given)
        s = "running";
    if (strcmp(s, "running") == 0 &&
        (atomic_load(&d->end_asked) || stop_given || now - last_sample >= DASH_END_SILENCE_NS)) {
        s = "ended";
        epsil_dash_decim_close_all(&d->decim);
        *ended_ns = now;
        d->links_ready = 0;
    }
    d->run_state = s;
    pthread_mutex_unlock(&d->lock);
}

static void *reader_thread(void *arg)
{
    epsil_dashboard *d = arg;
    int64_t last_sample = 0, next_tick = epsil_now_ns(), ended_ns = 0;
    int stalled = 0, finished = 0;
    while (!atomic_load(&d->stop)) {
        int64_t now = epsil_now_ns();
        if (take_control(d) > 0) {
            last_sample = now;
            stalled = 0;
        } else if (!stalled && last_sample && now - last_sample > DASH_STALL_NS) {
            pthread_mutex_lock(&d->lock);
            epsil_dash_decim_close_all(&d->decim);
            pthread_mutex_unlock(&d->lock);
            stalled = 1;
        }
        if (now >= next_tick) {
            take_status(d, now);
            snapshot_status(d, now);
            const char *before = d->run_state;
            run_state_step(d, now, last_sample, &ended_ns);
            if (d->run_state != before)
                finished = 0;
            if (strcmp(d->run_state, "ended") == 0 && !finished)
                finished = finish_run(d, now, ended_ns);
            pthread_mutex_lock(&d->lock);
            d->ticks++;
            pthread_cond_broadcast(&d->tick);
            pthread_mutex_unlock(&d->lock);
            next_tick = now + DASH_TICK_NS;
        }
        epsil_nap(DASH_POLL_NS);
    }
    return NULL;
}

char *epsil_dash_make_frame(epsil_dashboard *d, uint64_t after, uint64_t *closed, uint64_t snaps_after,
                            uint64_t *snaps)
{
    static const size_t max_bins = 4096;
    const epsil_dash_bin **bins = malloc(max_bins * sizeof *bins);
    if (!bins)
        return NULL;
    epsil_dash_topic_row rows[DASH_MAX_TOPICS];
    epsil_dash_link links[DASH_MAX_LINKS];
    pthread_mutex_lock(&d->lock);
    size_t i0 = epsil_dash_decim_hist_after(&d->decim, after), nb = 0;
    if (d->decim.hist_n - i0 > max_bins)
        i0 = d->decim.hist_n - max_bins;
    for (size_t i = i0; i < d->decim.hist_n; i++)
        bins[nb++] = epsil_dash_decim_hist(&d->decim, i);
    uint64_t misses = 0;
    for (int s = 0; s < d->status->n; s++)
        for (uint32_t j = 0; j < d->status->st[s].n_inputs && j < epsil_STATUS_MAX_INPUTS; j++)
            misses += d->status->st[s].inputs[j].deadline_misses;
    const epsil_dash_status_snap *sp[DASH_SNAPS];
    size_t ns = 0;
    uint64_t s0 = d->snap_count > DASH_SNAPS ? d->snap_count - DASH_SNAPS : 0;
    for (uint64_t k = snaps_after > s0 ? snaps_after : s0; k < d->snap_count; k++)
        sp[ns++] = &d->snaps[k % DASH_SNAPS];
    size_t nl = d->links_ready ? d->nlinks : 0;
    for (size_t i = 0; i < nl; i++)
        links[i] = (epsil_dash_link){ d->link_name[i], d->link_href[i] };
    epsil_dash_frame f = {
        .frame = d->ticks, .period_s = 0.001, .cycles_per_bin = d->decim.cycles_per_bin, .bins = bins,
        .nbins = nb, .closed = d->decim.closed, .latest = &d->latest, .verdict = &d->verdict,
        .misses_total = misses, .late_samples = d->decim.late,
        .topics = rows, .ntopics = epsil_dash_topics(d->status->st, (size_t)d->status->n, rows, DASH_MAX_TOPICS),
        .snaps = sp, .nsnaps = ns, .snap_count = d->snap_count,
        .run_state = d->run_state, .links = links, .nlinks = nl,
    };
    char *s = epsil_dash_frame_json(&f);
    *closed = d->decim.closed;
    *snaps = d->snap_count;
    pthread_mutex_unlock(&d->lock);
    free(bins);
    return s;
}

static int open_readers(epsil_dashboard *d, epsil_error *err)
{
    epsil_profile pp_prof = d->o.net_participant ? EPSIL_PROFILE_NET : d->prof;
    d->pp = epsil_participant_create(pp_prof, d->o.domain, err);
    if (d->pp < 0)
        return (int)d->pp;
    for (int r = 0; r < DASH_RD_N; r++) {
        dds_entity_t rd = r == DASH_RD_FB_L || r == DASH_RD_FB_R
                              ? epsil_side_reader_create(d->pp, d->prof, reader_topic[r], r == DASH_RD_FB_R, 0, err)
                              : epsil_reader_create(d->pp, d->prof, reader_topic[r], err);
        if (rd < 0)
            return (int)rd;
        d->rd[r] = rd;
    }
    d->rd_status = epsil_reader_create(d->pp, d->prof, EPSIL_T_SERVICE_STATUS, err);
    if (d->rd_status < 0)
        return (int)d->rd_status;
    d->rd_rc = epsil_reader_create(d->pp, d->prof, EPSIL_T_RUN_CONTROL, err);
    return d->rd_rc < 0 ? (int)d->rd_rc : 0;
}

int epsil_dashboard_start(const epsil_dashboard_opts *o, epsil_dashboard **out, epsil_error *err)
{
    *out = NULL;
    epsil_dashboard *d = calloc(1, sizeof *d);
    if (!d)
        return epsil_fail(err, -ENOMEM, "dashboard: out of memory");
    d->o = *o;
    snprintf(d->bind, sizeof d->bind, "%s", o->bind ? o->bind : "127.0.0.1");
    snprintf(d->run_dir, sizeof d->run_dir, "%s", o->run_dir ? o->run_dir : "");
    snprintf(d->js_dir, sizeof d->js_dir, "%s", o->js_dir ? o->js_dir : "/usr/share/javascript");
    snprintf(d->url, sizeof d->url, "http://%s:%d/", d->bind, o->port);
    pthread_mutex_init(&d->lock, NULL);
    pthread_cond_init(&d->tick, NULL);
    d->run_state = "waiting";
    epsil_dash_verdict_init(&d->verdict);
    epsil_dash_eq19_init(&d->eq19[0]);
    epsil_dash_eq19_init(&d->eq19[1]);
    d->status = malloc(sizeof *d->status);
    int rc = d->status ? 0 : epsil_fail(err, -ENOMEM, "dashboard: out of memory");
    if (rc == 0) {
        epsil_status_set_init(d->status);
        rc = epsil_profile_parse(o->profile_name ? o->profile_name : "shm", &d->prof, err);
    }
    double bin_s = o->bin_s > 0 ? o->bin_s : 0.02, hist_s = o->history_s > 0 ? o->history_s : 30.0;
    uint32_t cpb = (uint32_t)(bin_s / 0.001 + 0.5);
    if (rc == 0 && epsil_dash_decim_init(&d->decim, cpb ? cpb : 1, 3, (size_t)(hist_s / bin_s) + 1) < 0)
        rc = epsil_fail(err, -EINVAL, "dashboard: display bin %g s, history %g s: out of range", bin_s, hist_s);
    if (rc == 0)
        rc = find_page_dir(d, err);
    if (rc == 0)
        rc = open_readers(d, err);
    if (rc == 0)
        rc = epsil_dash_http_start(d, err);
    if (rc == 0) {
        rc = -pthread_create(&d->thread, NULL, reader_thread, d);
        if (rc < 0)
            epsil_fail(err, rc, "dashboard: pthread_create: %s", strerror(-rc));
        d->thread_started = rc == 0;
    }
    if (rc < 0) {
        epsil_dashboard_stop(d);
        return rc;
    }
    *out = d;
    return 0;
}

const char *epsil_dashboard_url(const epsil_dashboard *d)
{
    return d->url;
}

void epsil_dashboard_run_ended(epsil_dashboard *d)
{
    if (d)
        atomic_store(&d->end_asked, 1);
}

int epsil_dashboard_links_ready(epsil_dashboard *d)
{
    pthread_mutex_lock(&d->lock);
    int r = d->links_ready;
    pthread_mutex_unlock(&d->lock);
    return r;
}

void epsil_dashboard_stop(epsil_dashboard *d)
{
    if (!d)
        return;
    atomic_store(&d->stop, 1);
    pthread_mutex_lock(&d->lock);
    pthread_cond_broadcast(&d->tick); /* the event streams see the stop */
    pthread_mutex_unlock(&d->lock);
    if (d->thread_started)
        pthread_join(d->thread, NULL);
    epsil_dash_http_stop(d);
    if (d->pp > 0)
        dds_delete(d->pp);
    epsil_dash_decim_free(&d->decim);
    free(d->status);
    free(d->drawn);
    pthread_cond_destroy(&d->tick);
    pthread_mutex_destroy(&d->lock);
    free(d);
}
