#include "supervise/report.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "supervise/netns.h"
#include "supervise/stack.h"
#include "core/params.h"
#include "io/recording.h"

static int is_recorder(const epsil_ServiceStatus *st)
{
    return strcmp(st->service, "recorder") == 0;
}

/* the inputs of a status that the monitor reports */
static uint32_t n_inputs(const epsil_ServiceStatus *st)
{
    return st->n_inputs < epsil_STATUS_MAX_INPUTS ? st->n_inputs : epsil_STATUS_MAX_INPUTS;
}

static uint64_t status_misses(const epsil_ServiceStatus *st)
{
    uint64_t m = 0;
    for (uint32_t i = 0; i < n_inputs(st); i++)
        m += st->inputs[i].deadline_misses;
    return m;
}

void epsil_up_totals_sum(const epsil_status_set *set, epsil_up_totals *t)
{
    memset(t, 0, sizeof *t);
    const epsil_ServiceStatus *rig = epsil_status_set_find(set, "rig-sim", 0);
    if (rig) {
        t->cycles = rig->cycles;
        t->late = rig->late_cycles;
        t->timer_late = rig->timer_late;
    }
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        t->overruns += st->overruns;
        for (uint32_t j = 0; j < n_inputs(st); j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            if (is_recorder(st)) {
                t->rec_samples += in->samples;
                t->rec_gaps += in->seq_gaps;
                continue;
            }
            t->misses += in->deadline_misses;
            t->dds_misses += in->dds_deadline_misses;
            t->gaps += in->seq_gaps;
        }
    }
}

void epsil_status_label(const epsil_ServiceStatus *st, char *out, size_t n)
{
    if (strcmp(st->service, "actuator-controller") == 0)
        snprintf(out, n, "%s/%c", st->service, st->instance ? 'R' : 'L');
    else if (st->instance)
        snprintf(out, n, "%s#%u", st->service, (unsigned)st->instance);
    else
        snprintf(out, n, "%s", st->service);
}

const epsil_analyze_result *epsil_up_force_tracking(const char *recording, epsil_analyze_result *ar, char *note,
                                                    size_t n)
{
    snprintf(note, n, "no recording");
    if (!recording)
        return NULL;
    epsil_run_table *tab = NULL;
    epsil_error e = { 0 };
    const epsil_analyze_result *r = NULL;
    if (epsil_recording_to_table(recording, &tab, &e) == 0 && epsil_analyze_table(tab, ar, &e) == 0)
        r = ar;
    else
        snprintf(note, n, "%s", e.msg);
    if (tab)
        epsil_run_table_free(tab);
    return r;
}

const epsil_analyze_result *epsil_up_force_settled(const char *recording, int settle_cycles, epsil_analyze_result *ar,
                                                   epsil_up_window *w, char *note, size_t n)
{
    memset(w, 0, sizeof *w);
    w->from_s = NAN;
    snprintf(note, n, "no recording");
    if (!recording)
        return NULL;
    epsil_recording *r = NULL;
    epsil_run_table *tab = NULL;
    epsil_error e = { 0 };
    const epsil_analyze_result *res = NULL;
    if (epsil_recording_load(recording, &r, &e) < 0) {
        snprintf(note, n, "%s", e.msg);
        return NULL;
    }
    int armed = 0;
    for (size_t k = 0; k < r->n[EPSIL_REC_ACTUATOR_COMMAND]; k++) {
        const epsil_ActuatorCommand *c = epsil_recording_row(r, EPSIL_REC_ACTUATOR_COMMAND, k);
        if (c->fsm_state != 0 && (!armed || c->seq < w->arm_seq)) {
            w->arm_seq = c->seq;
            armed = 1;
        }
    }
    epsil_params p;
    epsil_params_defaults(&p);
    epsil_recording_params(r, &p, NULL);
    double per = r->period_s > 0 ? r->period_s : 1e-3;
    w->walk_cycles = 4 * p.controller.fsm_step_cycles;
    w->fade_cycles = (int)ceil(p.controller.ramp_time_s / per - 1e-9);
    w->settle_cycles = settle_cycles;
    epsil_analyze_options o;
    epsil_analyze_defaults(&o);
    if (!armed) {
        snprintf(note, n, "no controller left state 0 in the recording");
    } else {
        w->from_s = (double)(w->arm_seq + (uint64_t)w->walk_cycles + (uint64_t)w->fade_cycles + (uint64_t)settle_cycles) * per;
        o.from_s = w->from_s;
        if (epsil_recording_join(r, &tab, &e) == 0 && epsil_analyze_table_opts(tab, &o, ar, &e) == 0)
            res = ar;
        else
            snprintf(note, n, "%s", e.msg);
    }
    epsil_run_table_free(tab);
    epsil_recording_free(r);
    return res;
}

/* the control inputs' misses per topic, over every service that reads it, in first-seen order */
static void print_topic_misses(FILE *f, const epsil_status_set *set)
{
    char seen[32][32];
    int ns = 0;
    fprintf(f, "  misses per topic:");
    for (int i = 0; i < set->n; i++) {
        if (is_recorder(&set->st[i]))
            continue;
        for (uint32_t j = 0; j < n_inputs(&set->st[i]); j++) {
            const char *tp = set->st[i].inputs[j].topic;
            int k;
            for (k = 0; k < ns; k++)
                if (strcmp(seen[k], tp) == 0)
                    break;
            if (k < ns || ns >= 32)
                continue;
            snprintf(seen[ns++], sizeof seen[0], "%s", tp);
            uint64_t m = 0;
            for (int a = 0; a < set->n; a++)
                for (uint32_t b = 0; b < n_inputs(&set->st[a]); b++)
                    if (!is_recorder(&set->st[a]) && strcmp(set->st[a].inputs[b].topic, tp) == 0)
                        m += set->st[a].inputs[b].deadline_misses;
            fprintf(f, " %s %llu", tp, (unsigned long long)m);
        }
    }
    fprintf(f, "\n");
}

void epsil_up_print_summary(FILE *f, const epsil_up_summary *s)
{
    const epsil_status_set *set = s->set;
    const epsil_up_totals *t = &s->totals;
    fprintf(f, "\nepsil up summary (profile %s, domain %d, %.1f s armed)\n", s->profile, s->domain, s->run_s);
    fprintf(f, "  cycles %llu   deadline misses %llu (DDS deadline %llu)   late cycles %llu   seq gaps %llu   "
               "overruns %llu   timer floor %llu wake-ups > 1 period late\n",
            (unsigned long long)t->cycles, (unsigned long long)t->misses, (unsigned long long)t->dds_misses,
            (unsigned long long)t->late, (unsigned long long)t->gaps, (unsigned long long)t->overruns,
            (unsigned long long)t->timer_late);
    fprintf(f, "  %-24s %-22s %9s %7s %7s %6s %6s %9s %9s %9s %9s %9s\n", "service", "input", "samples", "misses",
            "dds", "gaps", "rej", "p50 us", "p99 us", "max us", "hop50 us", "hop99 us");
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        char lab[48];
        epsil_status_label(st, lab, sizeof lab);
        fprintf(f, "  %-24s cycles %-15llu state %-3u cpu %.1f us/cycle  rss %.1f MB\n", lab,
                (unsigned long long)st->cycles, (unsigned)st->state, st->cpu_us_per_cycle, st->rss_MB);
        for (uint32_t j = 0; j < n_inputs(st); j++) {
            const epsil_InputStatus *in = &st->inputs[j];
            fprintf(f, "  %-24s %-22s %9llu %7llu %7llu %6llu %6llu %9.1f %9.1f %9.1f %9.1f %9.1f\n", "", in->topic,
                    (unsigned long long)in->samples, (unsigned long long)in->deadline_misses,
                    (unsigned long long)in->dds_deadline_misses, (unsigned long long)in->seq_gaps,
                    (unsigned long long)in->rejected, in->latency_p50_us, in->latency_p99_us, in->latency_max_us,
                    in->hop_p50_us, in->hop_p99_us);
        }
    }
    print_topic_misses(f, set);
    fprintf(f, "  latency: from the sample's t_source_ns (rig-sim's stamp of cycle k) to its arrival at the input;\n"
               "  hop: from its writer's DDS source timestamp (this hop alone)\n");
    const epsil_analyze_result *ar = s->ar, *as = s->ar_settled;
    const epsil_up_window *w = &s->window;
    if (as)
        fprintf(f, "  force tracking (eq. 19), settled (t_s >= %.3f s: the arm at cycle %llu + walk %d + fade-in %d + "
                   "%d cycles): left sigma %.4f skewness %.3f   right sigma %.4f skewness %.3f  (%zu samples)\n",
                w->from_s, (unsigned long long)w->arm_seq, w->walk_cycles, w->fade_cycles, w->settle_cycles,
                as->left.sigma, as->left.skewness, as->right.sigma, as->right.skewness, as->samples);
    else if (ar)
        fprintf(f, "  force tracking (eq. 19), settled: not computed (%s)\n", s->settled_note ? s->settled_note : "-");
    if (ar)
        fprintf(f, "  force tracking (eq. 19), whole run with the arming transient: left sigma %.4f skewness %.3f   "
                   "right sigma %.4f skewness %.3f  (%zu samples)\n",
                ar->left.sigma, ar->left.skewness, ar->right.sigma, ar->right.skewness, ar->samples);
    else
        fprintf(f, "  force tracking: not computed (%s)\n", s->ar_note);
    if (s->recording)
        fprintf(f, "  recording: %s (%llu samples, %llu gaps)\n", s->recording, (unsigned long long)t->rec_samples,
                (unsigned long long)t->rec_gaps);
    else
        fprintf(f, "  recording: none (recorder not built or --no-recorder)\n");
}

/* keys[i]: vals[i], in that order */
static void add_numbers(cJSON *o, const char *const *keys, const double *vals, size_t n)
{
    for (size_t i = 0; i < n; i++)
        cJSON_AddNumberToObject(o, keys[i], vals[i]);
}

/* one service's row, and its inputs' latencies (latency_us["TOPIC@SERVICE"]) and misses per topic */
static void json_service(cJSON *svcs, cJSON *lat, cJSON *mt, const epsil_ServiceStatus *st)
{
    char lab[48];
    epsil_status_label(st, lab, sizeof lab);
    cJSON *so = cJSON_AddObjectToObject(svcs, lab);
    cJSON_AddNumberToObject(so, "cycles", (double)st->cycles);
    cJSON_AddNumberToObject(so, "state", st->state);
    cJSON_AddNumberToObject(so, "overruns", (double)st->overruns);
    cJSON_AddNumberToObject(so, "late_cycles", (double)st->late_cycles);
    cJSON_AddNumberToObject(so, "deadline_misses", (double)status_misses(st));
    cJSON_AddNumberToObject(so, "cpu_us_per_cycle", st->cpu_us_per_cycle);
    cJSON_AddNumberToObject(so, "rss_MB", st->rss_MB);
    if (is_recorder(st))
        return;
    for (uint32_t j = 0; j < n_inputs(st); j++) {
        const epsil_InputStatus *in = &st->inputs[j];
        char hop[96];
        snprintf(hop, sizeof hop, "%s@%s", in->topic, lab);
        static const char *const key[] = { "p50",     "p99",     "max",    "hop_p50",    "hop_p99",
                                           "hop_max", "samples", "misses", "dds_misses", "seq_gaps" };
        const double val[] = { in->latency_p50_us,       in->latency_p99_us,          in->latency_max_us,
                               in->hop_p50_us,           in->hop_p99_us,              in->hop_max_us,
                               (double)in->samples,      (double)in->deadline_misses, (double)in->dds_deadline_misses,
                               (double)in->seq_gaps };
        add_numbers(cJSON_AddObjectToObject(lat, hop), key, val, sizeof val / sizeof val[0]);
        cJSON *prev = cJSON_GetObjectItemCaseSensitive(mt, in->topic);
        if (prev)
            cJSON_SetNumberValue(prev, prev->valuedouble + (double)in->deadline_misses);
        else
            cJSON_AddNumberToObject(mt, in->topic, (double)in->deadline_misses);
    }
}

static void json_force_tracking(cJSON *root, const char *key, const epsil_analyze_result *ar)
{
    cJSON *re = cJSON_AddObjectToObject(root, key);
    const epsil_analyze_side *sd[2] = { &ar->left, &ar->right };
    const char *nm[2] = { "left", "right" };
    for (int i = 0; i < 2; i++) {
        cJSON *o = cJSON_AddObjectToObject(re, nm[i]);
        cJSON_AddNumberToObject(o, "mean", sd[i]->mean);
        cJSON_AddNumberToObject(o, "sigma", sd[i]->sigma);
        cJSON_AddNumberToObject(o, "skewness", sd[i]->skewness);
        cJSON_AddNumberToObject(o, "rmse_N", sd[i]->rmse_N);
    }
    cJSON_AddNumberToObject(re, "samples", (double)ar->samples);
}

cJSON *epsil_up_summary_json(const epsil_up_summary *s, cJSON *extra)
{
    const epsil_up_totals *t = &s->totals;
    cJSON *root = cJSON_CreateObject();
    if (s->hosts)
        cJSON_AddStringToObject(root, "hosts", s->hosts);
    if (extra) { /* fault outcome, recording range: moved into the summary */
        cJSON *it = extra->child;
        while (it) {
            cJSON *next = it->next;
            cJSON_AddItemToObject(root, it->string, cJSON_DetachItemViaPointer(extra, it));
            it = next;
        }
        cJSON_Delete(extra);
    }
    cJSON_AddStringToObject(root, "profile", s->profile);
    static const char *const key[] = { "domain",      "duration_s", "cycles",   "deadline_misses", "dds_deadline_misses",
                                       "late_cycles", "seq_gaps",   "overruns", "timer_late" };
    const double val[] = { s->domain,        s->run_s,          (double)t->cycles,   (double)t->misses,
                           (double)t->dds_misses, (double)t->late, (double)t->gaps, (double)t->overruns,
                           (double)t->timer_late };
    add_numbers(root, key, val, sizeof val / sizeof val[0]);
    cJSON *mt = cJSON_AddObjectToObject(root, "misses_per_topic");
    cJSON *lat = cJSON_AddObjectToObject(root, "latency_us");
    cJSON *svcs = cJSON_AddObjectToObject(root, "services");
    for (int i = 0; i < s->set->n; i++)
        json_service(svcs, lat, mt, &s->set->st[i]);
    cJSON *rec = cJSON_AddObjectToObject(root, "recorder");
    cJSON_AddNumberToObject(rec, "samples", (double)t->rec_samples);
    cJSON_AddNumberToObject(rec, "gaps", (double)t->rec_gaps);
    /* relative_error: the settled window's (the headline figure), else the whole run's */
    if (s->ar_settled || s->ar)
        json_force_tracking(root, "relative_error", s->ar_settled ? s->ar_settled : s->ar);
    if (s->ar)
        json_force_tracking(root, "relative_error_whole_run", s->ar);
    if (s->ar) {
        cJSON *wj = cJSON_AddObjectToObject(root, "relative_error_window");
        if (s->ar_settled) {
            cJSON_AddNumberToObject(wj, "from_s", s->window.from_s);
            cJSON_AddNumberToObject(wj, "arm_seq", (double)s->window.arm_seq);
            cJSON_AddNumberToObject(wj, "walk_cycles", s->window.walk_cycles);
            cJSON_AddNumberToObject(wj, "fade_cycles", s->window.fade_cycles);
            cJSON_AddNumberToObject(wj, "settle_cycles", s->window.settle_cycles);
        } else {
            cJSON_AddStringToObject(wj, "whole_run_because", s->settled_note ? s->settled_note : "-");
        }
    }
    if (s->recording)
        cJSON_AddStringToObject(root, "recording", s->recording);
    else
        cJSON_AddNullToObject(root, "recording");
    return root;
}

int epsil_up_write_json(const char *path, const cJSON *root)
{
    char *text = cJSON_Print(root);
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = text ? fopen(tmp, "w") : NULL;
    int rc = 0;
    if (!f || fputs(text, f) < 0 || fputc('\n', f) < 0)
        rc = text ? -errno : -ENOMEM;
    if (f && fclose(f) != 0 && rc == 0)
        rc = -errno;
    if (rc == 0 && rename(tmp, path) != 0)
        rc = -errno;
    if (rc < 0) {
        unlink(tmp);
        fprintf(stderr, "epsil up: cannot write %s: %s\n", path, strerror(-rc));
    }
    free(text);
    return rc;
}

/* The worst inputs against the floors, and every control input together. */
typedef struct floor_worst {
    double ratio, rate, chain;
    double all_missed, all_due; /* every control input together: the run's misses per deadline */
    char in[80], chain_in[80];
} floor_worst;

static void floor_worst_of(const epsil_status_set *set, const epsil_up_floor *fl, double floor,
                           const struct epsil_hosts *hosts, int compose, floor_worst *w)
{
    memset(w, 0, sizeof *w);
    for (int i = 0; i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        if (is_recorder(st))
            continue;
        char lab[48];
        epsil_status_label(st, lab, sizeof lab);
        for (uint32_t k = 0; k < n_inputs(st); k++) {
            const epsil_InputStatus *in = &st->inputs[k];
            double tot = (double)(in->samples + in->deadline_misses);
            double r = tot > 0 ? (double)in->deadline_misses / tot / floor : 0.0;
            w->all_missed += (double)in->deadline_misses;
            w->all_due += tot;
            if (r > w->ratio) {
                w->ratio = r;
                w->rate = (double)in->deadline_misses / tot;
                snprintf(w->in, sizeof w->in, "%s@%s", in->topic, lab);
            }
            /* the bare chain at the input's depth (common/supervise/bare_chain.c) */
            double xc = fl->chain_rc == 0 && tot > 0
                            ? (double)in->deadline_misses / tot /
                                  epsil_bare_chain_floor(&fl->chain, epsil_input_depth(hosts, compose, in->topic, lab))
                            : 0.0;
            if (xc > w->chain) {
                w->chain = xc;
                snprintf(w->chain_in, sizeof w->chain_in, "%s@%s", in->topic, lab);
            }
        }
    }
}

double epsil_up_worst_ratio(const epsil_status_set *set, const epsil_up_floor *fl, char *in, size_t n)
{
    floor_worst w;
    floor_worst_of(set, fl, epsil_bare_floor_rate(&fl->loop), NULL, 0, &w);
    snprintf(in, n, "%s", w.in);
    return w.ratio;
}

/* --floor: the bare loop's missed periods next to each input's miss rate (DESIGN: the VM's own
 * floor; misses / (samples + misses) against missed / (cycles + missed), the same unit). */
void epsil_up_floor_report(FILE *f, cJSON *fj, const epsil_status_set *set, const epsil_up_floor *fl,
                           const struct epsil_hosts *hosts, int compose)
{
    const epsil_bare_result *br = &fl->loop;
    if (fl->loop_rc < 0) {
        fprintf(f, "  floor: the bare loop failed\n");
        return;
    }
    double floor = epsil_bare_floor_rate(br);
    floor_worst w;
    floor_worst_of(set, fl, floor, hosts, compose, &w);
    fprintf(f, "  floor: bare 1 kHz loop %llu cycles, %llu wake-ups > 1 ms late, %llu periods missed = %.4f %% "
               "(max %.0f us); worst input %s, %.4f %% of its cycles, at %.2f x that (target <= 1.5)\n",
            (unsigned long long)br->cycles, (unsigned long long)br->late, (unsigned long long)br->missed,
            100.0 * floor, br->max_late_us, w.in[0] ? w.in : "-", 100.0 * w.rate, w.ratio);
    double all_rate = w.all_due > 0 ? w.all_missed / w.all_due : 0.0, all_ratio = floor > 0 ? all_rate / floor : 0.0;
    fprintf(f, "         every control input together: %.0f misses of %.0f deadlines = %.4f %%, %.2f x the loop's "
               "(the verdict stays with the worst input)\n",
            w.all_missed, w.all_due, 100.0 * all_rate, all_ratio);
    cJSON *b = cJSON_AddObjectToObject(fj, "bare_loop");
    cJSON_AddNumberToObject(b, "all_inputs_miss_rate", all_rate);
    cJSON_AddNumberToObject(b, "all_inputs_ratio", all_ratio);
    cJSON_AddNumberToObject(b, "cycles", (double)br->cycles);
    cJSON_AddNumberToObject(b, "late", (double)br->late);
    cJSON_AddNumberToObject(b, "missed_periods", (double)br->missed);
    cJSON_AddNumberToObject(b, "missed_period_rate", floor);
    cJSON_AddNumberToObject(b, "max_late_us", br->max_late_us);
    cJSON_AddNumberToObject(b, "worst_ratio", w.ratio);
    cJSON_AddNumberToObject(b, "worst_miss_rate", w.rate);
    cJSON_AddStringToObject(b, "worst_input", w.in);
    if (fl->chain_rc == 0) {
        cJSON *cj = epsil_bare_chain_report(f, &fl->chain, floor);
        cJSON_AddNumberToObject(cj, "worst_ratio", w.chain);
        cJSON_AddStringToObject(cj, "worst_input", w.chain_in);
        cJSON_AddItemToObject(fj, "bare_chain", cj);
        fprintf(f, "  floor of a chain: worst input against the bare chain at its depth %s, %.2f x (no target: what "
                   "%d processes in a row%s cost here anyway)\n", w.chain_in[0] ? w.chain_in : "-", w.chain,
                fl->chain.stages, fl->chain.udp ? " on the layout's hosts" : "");
    } else if (fl->chain_tried) {
        fprintf(f, "  floor of a chain: the bare chain failed\n");
    }
}

void epsil_up_recording_report(FILE *f, cJSON *fj, const char *recording)
{
    epsil_recording *r = NULL;
    uint64_t a = 0, b = 0;
    if (recording && epsil_recording_load(recording, &r, NULL) == 0 &&
        epsil_recording_seq_range(r, EPSIL_REC_RIG_SENSORS, 0, &a, &b) == 0) {
        size_t rows = 0;
        for (int q = 0; q < EPSIL_REC_NTOPICS; q++)
            rows += r->n[q];
        fprintf(f, "  recording: RigSensors seq %llu..%llu, %zu rows, %llu samples lost by seq (/gaps)\n",
                (unsigned long long)a, (unsigned long long)b, rows, (unsigned long long)r->seq_gaps_total);
        cJSON *rs = cJSON_AddObjectToObject(fj, "recording_file");
        cJSON_AddNumberToObject(rs, "rig_seq_first", (double)a);
        cJSON_AddNumberToObject(rs, "rig_seq_last", (double)b);
        cJSON_AddNumberToObject(rs, "rows", (double)rows);
        cJSON_AddNumberToObject(rs, "seq_gaps", (double)r->seq_gaps_total);
    }
    epsil_recording_free(r);
}

/* The controllers' trips from their logs (a line each, supervise/verdict.h), their times after the
 * arm from the recording's ActuatorCommand of that cycle. */
int epsil_up_read_trips(const struct epsil_stack *st, const char *run_dir, const char *recording, int64_t t_arm_ns,
                        epsil_verdict_trip *trips, int max)
{
    int n = 0;
    const char *done[2] = { NULL, NULL };
    for (int k = 0; k < 2 && st; k++) {
        int svc = k ? EPSIL_SVC_CTL_R : EPSIL_SVC_CTL_L;
        const char *lab = epsil_stack_label(st, svc);
        if (!epsil_stack_present(st, svc) || (done[0] && strcmp(done[0], lab) == 0))
            continue;
        done[k] = lab;
        char path[PATH_MAX + 64];
        snprintf(path, sizeof path, "%s/%s.log", run_dir, lab);
        FILE *f = fopen(path, "r");
        char line[1024];
        while (f && n < max && fgets(line, sizeof line, f))
            n += epsil_verdict_parse_trip(line, &trips[n]);
        if (f)
            fclose(f);
    }
    epsil_recording *r = NULL;
    if (n && recording && epsil_recording_load(recording, &r, NULL) == 0) {
        for (int i = 0; i < n; i++) {
            const epsil_ActuatorCommand *c = epsil_recording_find(r, EPSIL_REC_ACTUATOR_COMMAND, trips[i].side,
                                                                  trips[i].seq);
            if (c && t_arm_ns > 0)
                trips[i].t_s = (double)(c->t_source_ns - t_arm_ns) * 1e-9;
        }
    }
    epsil_recording_free(r);
    return n;
}
