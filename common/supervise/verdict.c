/* The verdict of a run (supervise/verdict.h). */
#include "supervise/verdict.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

static const char *const names[EPSIL_VERDICT_N] = {
    [EPSIL_VERDICT_PASS] = "pass",
    [EPSIL_VERDICT_TRIPPED] = "tripped",
    [EPSIL_VERDICT_NO_CYCLES] = "no-cycles",
    [EPSIL_VERDICT_MISSES] = "misses-over-target",
    [EPSIL_VERDICT_REFUSED] = "refused",
    [EPSIL_VERDICT_INTERRUPTED] = "interrupted",
    [EPSIL_VERDICT_ERROR] = "error",
};

static const int exits[EPSIL_VERDICT_N] = {
    [EPSIL_VERDICT_PASS] = EPSIL_EXIT_PASS,
    [EPSIL_VERDICT_TRIPPED] = EPSIL_EXIT_TRIPPED,
    [EPSIL_VERDICT_NO_CYCLES] = EPSIL_EXIT_NO_CYCLES,
    [EPSIL_VERDICT_MISSES] = EPSIL_EXIT_MISSES,
    [EPSIL_VERDICT_REFUSED] = EPSIL_EXIT_REFUSED,
    [EPSIL_VERDICT_INTERRUPTED] = EPSIL_EXIT_INTERRUPTED,
    [EPSIL_VERDICT_ERROR] = EPSIL_EXIT_ERROR,
};

const char *epsil_verdict_name(epsil_verdict_kind k)
{
    return k >= 0 && k < EPSIL_VERDICT_N ? names[k] : "error";
}

int epsil_verdict_exit(epsil_verdict_kind k)
{
    return k >= 0 && k < EPSIL_VERDICT_N ? exits[k] : EPSIL_EXIT_ERROR;
}

void epsil_verdict_in_init(epsil_verdict_in *in)
{
    memset(in, 0, sizeof *in);
}

static void reason(epsil_verdict *v, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void reason(epsil_verdict *v, const char *fmt, ...)
{
    if (v->n_reasons >= EPSIL_VERDICT_MAX_REASONS)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(v->reasons[v->n_reasons++], sizeof v->reasons[0], fmt, ap);
    va_end(ap);
}

/* The control services without a cycle (the recorder counts none): named in one reason. 1 if any
 * (or no status at all), else 0. */
static int no_cycles(const epsil_verdict_in *in, epsil_verdict *v)
{
    const epsil_status_set *set = in->set;
    int control = 0;
    char who[160] = "";
    size_t len = 0;
    for (int i = 0; set && i < set->n; i++) {
        const epsil_ServiceStatus *st = &set->st[i];
        if (strcmp(st->service, "recorder") == 0)
            continue;
        control++;
        if (st->cycles == 0 && len < sizeof who) {
            int w = snprintf(who + len, sizeof who - len, "%s%s%s", len ? ", " : "", st->service,
                             strcmp(st->service, "actuator-controller") == 0 ? (st->instance ? "/R" : "/L") : "");
            len += w > 0 ? (size_t)w : 0;
        }
    }
    if (control == 0) {
        reason(v, "no-cycles: no control service reported a status");
        return 1;
    }
    if (len) {
        reason(v, "no-cycles: no cycle ran in %s", who);
        return 1;
    }
    return 0;
}

static void trip_reasons(const epsil_verdict_in *in, epsil_verdict *v)
{
    for (int i = 0; i < in->n_trips && i < EPSIL_VERDICT_MAX_TRIPS; i++) {
        const epsil_verdict_trip *t = &in->trips[i];
        char when[48] = "";
        if (t->t_s >= 0)
            snprintf(when, sizeof when, " at %.3f s", t->t_s);
        reason(v, "tripped%s: %s controller left 10%s, cycle %llu: %s%s", in->allow_trip ? " (allowed)" : "",
               t->side ? "right" : "left", when, (unsigned long long)t->seq,
               t->input[0] ? "stale input " : "", t->input[0] ? t->input : t->cause);
        if (v->trip < 0)
            v->trip = i;
    }
}

void epsil_verdict_decide(const epsil_verdict_in *in, epsil_verdict *v)
{
    memset(v, 0, sizeof *v);
    v->trip = -1;
    const epsil_ServiceStatus *rig = in->set ? epsil_status_set_find(in->set, "rig-sim", 0) : NULL;
    v->cycle_reached = rig ? rig->cycles : 0;
    if (in->refused) {
        v->kind = EPSIL_VERDICT_REFUSED;
        reason(v, "refused: %s", in->refused_why ? in->refused_why : "another run holds this host");
        return;
    }
    int kinds[EPSIL_VERDICT_N] = { 0 };
    if (in->interrupted) {
        kinds[EPSIL_VERDICT_INTERRUPTED] = 1;
        reason(v, "interrupted at cycle %llu, %.1f s of %.1f s armed", (unsigned long long)v->cycle_reached,
               in->armed_s, in->planned_s);
    }
    if (in->error) {
        kinds[EPSIL_VERDICT_ERROR] = 1;
        reason(v, "error: %s", in->error_why ? in->error_why : "the run failed (see above)");
    }
    if (!in->interrupted || in->set)
        kinds[EPSIL_VERDICT_NO_CYCLES] = no_cycles(in, v);
    trip_reasons(in, v);
    kinds[EPSIL_VERDICT_TRIPPED] = in->n_trips > 0 && !in->allow_trip;
    if (in->max_miss_ratio > 0) {
        if (!in->floor_measured) {
            kinds[EPSIL_VERDICT_MISSES] = 1;
            reason(v, "misses-over-target: no floor measured to judge against (target <= %.2f x)", in->max_miss_ratio);
        } else if (in->worst_ratio > in->max_miss_ratio) {
            kinds[EPSIL_VERDICT_MISSES] = 1;
            reason(v, "misses-over-target: worst input %s at %.2f x the bare loop (target <= %.2f x)",
                   in->worst_input && in->worst_input[0] ? in->worst_input : "-", in->worst_ratio, in->max_miss_ratio);
        }
    }
    static const epsil_verdict_kind order[] = { EPSIL_VERDICT_INTERRUPTED, EPSIL_VERDICT_ERROR, EPSIL_VERDICT_NO_CYCLES,
                                                EPSIL_VERDICT_TRIPPED, EPSIL_VERDICT_MISSES };
    v->kind = EPSIL_VERDICT_PASS;
    for (size_t i = 0; i < sizeof order / sizeof order[0]; i++)
        if (kinds[order[i]]) {
            v->kind = order[i];
            break;
        }
    if (v->kind == EPSIL_VERDICT_PASS && in->floor_measured && in->max_miss_ratio > 0)
        reason(v, "pass: worst input %s at %.2f x the bare loop (target <= %.2f x)",
               in->worst_input && in->worst_input[0] ? in->worst_input : "-", in->worst_ratio, in->max_miss_ratio);
}

void epsil_verdict_print(FILE *f, const epsil_verdict *v)
{
    fprintf(f, "verdict: %s (exit %d)", epsil_verdict_name(v->kind), epsil_verdict_exit(v->kind));
    for (int i = 0; i < v->n_reasons; i++)
        fprintf(f, "%s%s", i ? "; " : ": ", v->reasons[i]);
    fprintf(f, "\n");
}

void epsil_verdict_to_json(cJSON *root, const epsil_verdict *v, const epsil_verdict_in *in)
{
    cJSON_AddStringToObject(root, "verdict", epsil_verdict_name(v->kind));
    cJSON_AddNumberToObject(root, "exit_status", epsil_verdict_exit(v->kind));
    cJSON *rs = cJSON_AddArrayToObject(root, "reasons");
    for (int i = 0; i < v->n_reasons; i++)
        cJSON_AddItemToArray(rs, cJSON_CreateString(v->reasons[i]));
    if (v->trip >= 0) {
        const epsil_verdict_trip *t = &in->trips[v->trip];
        cJSON *tj = cJSON_AddObjectToObject(root, "trip");
        cJSON_AddStringToObject(tj, "side", t->side ? "right" : "left");
        if (t->t_s >= 0)
            cJSON_AddNumberToObject(tj, "t_s", t->t_s);
        else
            cJSON_AddNullToObject(tj, "t_s");
        cJSON_AddNumberToObject(tj, "seq", (double)t->seq);
        cJSON_AddStringToObject(tj, "input", t->input);
        cJSON_AddStringToObject(tj, "cause", t->cause);
        cJSON_AddBoolToObject(tj, "allowed", in->allow_trip);
    }
    if (in->interrupted) {
        cJSON *ij = cJSON_AddObjectToObject(root, "interrupted_at");
        cJSON_AddNumberToObject(ij, "cycle", (double)v->cycle_reached);
        cJSON_AddNumberToObject(ij, "armed_s", in->armed_s);
        cJSON_AddNumberToObject(ij, "planned_s", in->planned_s);
    }
}

int epsil_verdict_parse_trip(const char *line, epsil_verdict_trip *t)
{
    const char *p = strstr(line, "side ");
    const char *q = p ? strstr(p, ": tripped to 0") : NULL;
    if (!q)
        return 0;
    memset(t, 0, sizeof *t);
    t->t_s = -1.0;
    if (strncmp(p + 5, "left", 4) == 0)
        t->side = 0;
    else if (strncmp(p + 5, "right", 5) == 0)
        t->side = 1;
    else
        return 0;
    const char *c = strstr(q, " at cycle ");
    if (c)
        t->seq = strtoull(c + 10, NULL, 10);
    const char *why = c ? strchr(c + 10, ':') : NULL;
    why = why ? why + 1 : q + 14;
    while (*why == ' ')
        why++;
    snprintf(t->cause, sizeof t->cause, "%s", why);
    size_t n = strcspn(t->cause, "\r\n");
    t->cause[n] = '\0';
    const char *s = strstr(why, "stale input:");
    if (s) {
        s += 12;
        while (*s == ' ')
            s++;
        size_t len = strcspn(s, " ;\r\n");
        if (len >= sizeof t->input)
            len = sizeof t->input - 1;
        memcpy(t->input, s, len);
        t->input[len] = '\0';
    }
    return 1;
}
