/* The dashboard test's comparison with the recording: every sample the page says it drew
 * (POST /api/drawn: {"samples": {"rack_pos_m": [{"seq", "v"}], "sw_angle_rad": [...]}}) is the
 * recording's value of that cycle, bit for bit (RackState.rack_pos_m, RigSensors.sw_angle_rad),
 * The recording's samples lost by seq are printed, not judged: the stack-up tests judge them
 * (within 1 in 10^4); here a browser drawing live shares the machine's two CPUs with the stack.
 *   dashboard_check RECORDING.h5 DRAWN.json     exit 0 all equal, 1 a mismatch or nothing to compare */
#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "epsil_rig.h"
#include "epsil_control.h"
#include "io/recording.h"

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = malloc((size_t)n + 1);
    if (s && fread(s, 1, (size_t)n, f) != (size_t)n) {
        free(s);
        s = NULL;
    }
    if (s)
        s[n] = 0;
    fclose(f);
    return s;
}

static int check(epsil_recording *r, const cJSON *list, const char *what, int *compared)
{
    int bad = 0;
    const cJSON *it;
    cJSON_ArrayForEach(it, list) {
        uint64_t seq = (uint64_t)cJSON_GetObjectItem(it, "seq")->valuedouble;
        double v = cJSON_GetObjectItem(it, "v")->valuedouble, rec;
        if (strcmp(what, "rack_pos_m") == 0) {
            const epsil_RackState *x = epsil_recording_find(r, EPSIL_REC_RACK_STATE, 0, seq);
            if (!x) {
                printf("FAIL: %s seq %llu: not in the recording\n", what, (unsigned long long)seq);
                bad++;
                continue;
            }
            rec = x->rack_pos_m;
        } else {
            const epsil_RigSensors *x = epsil_recording_find(r, EPSIL_REC_RIG_SENSORS, 0, seq);
            if (!x) {
                printf("FAIL: %s seq %llu: not in the recording\n", what, (unsigned long long)seq);
                bad++;
                continue;
            }
            rec = x->sw_angle_rad;
        }
        (*compared)++;
        if (rec != v) {
            printf("FAIL: %s seq %llu: drawn %.17g, recorded %.17g\n", what, (unsigned long long)seq, v, rec);
            bad++;
        }
    }
    return bad;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: dashboard_check RECORDING.h5 DRAWN.json\n");
        return 2;
    }
    epsil_recording *r = NULL;
    epsil_error err = { 0 };
    if (epsil_recording_load(argv[1], &r, &err) < 0) {
        printf("FAIL: %s\n", err.msg);
        return 1;
    }
    char *text = slurp(argv[2]);
    cJSON *o = text ? cJSON_Parse(text) : NULL;
    const cJSON *samples = o ? cJSON_GetObjectItem(o, "samples") : NULL;
    if (!samples) {
        printf("FAIL: %s: no samples\n", argv[2]);
        return 1;
    }
    int compared = 0, bad = 0;
    bad += check(r, cJSON_GetObjectItem(samples, "rack_pos_m"), "rack_pos_m", &compared);
    bad += check(r, cJSON_GetObjectItem(samples, "sw_angle_rad"), "sw_angle_rad", &compared);
    size_t rows = 0;
    for (int t = 0; t < EPSIL_REC_NTOPICS; t++)
        rows += r->n[t];
    printf("%s: %d drawn samples compared with the recording, %d differ (recording: %zu samples, %llu lost by seq)\n",
           bad || !compared ? "FAIL" : "ok  ", compared, bad, rows, (unsigned long long)r->seq_gaps_total);
    int rc = bad || !compared ? 1 : 0;
    cJSON_Delete(o);
    free(text);
    epsil_recording_free(r);
    return rc;
}
