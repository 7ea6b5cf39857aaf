/* Inside the live dashboard: the state the reader thread (dashboard.c) fills and the HTTP
 * handlers (dashboard_http.c) read, under one lock. */
#ifndef EPSIL_DASHBOARD_PRIV_H
#define EPSIL_DASHBOARD_PRIV_H

#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include <dds/dds.h>

#include "dashboard/dashboard.h"
#include "dashboard/frame.h"
#include "dds/profile.h"
#include "dds/status.h"

#define DASH_MAX_LINKS 32
#define DASH_MAX_TOPICS EPSIL_DASH_MAX_TOPICS
#define DASH_SNAPS 64                 /* status snapshots kept (about a minute) */

enum { DASH_RD_RIG, DASH_RD_RACK, DASH_RD_VEHICLE, DASH_RD_CMD, DASH_RD_FB_L, DASH_RD_FB_R, DASH_RD_N };

struct epsil_dashboard {
    epsil_dashboard_opts o;
    char bind[64], run_dir[PATH_MAX], page_dir[PATH_MAX], js_dir[PATH_MAX], url[128];
    epsil_profile prof;
    dds_entity_t pp, rd[DASH_RD_N], rd_status, rd_rc;
    pthread_t thread;
    int thread_started;
    _Atomic int stop;
    _Atomic int end_asked;            /* epsil_dashboard_run_ended */
    struct mg_context *http;

    /* under lock: everything below */
    pthread_mutex_t lock;
    pthread_cond_t tick;              /* broadcast at every frame period */
    uint64_t ticks;
    epsil_dash_decim decim;
    epsil_dash_eq19 eq19[2];
    epsil_dash_latest latest;
    epsil_dash_verdict verdict;
    epsil_status_set *status;
    epsil_dash_status_snap snaps[DASH_SNAPS]; /* ring, snap_count % DASH_SNAPS the next */
    uint64_t snap_count;
    int status_new;                   /* a status came since the last snapshot */
    int64_t snap_ns;
    const char *run_state;            /* "waiting", "running", "ended" */
    int links_ready;
    size_t nlinks;
    char link_name[DASH_MAX_LINKS][128], link_href[DASH_MAX_LINKS][160];
    char link_path[DASH_MAX_LINKS][PATH_MAX];
    char *drawn;                      /* what the page posted last (JSON text) */
};

/* The frame of the bins closed after count `after` (all the ring holds: 0), the status
 * snapshots after count snaps_after, and the rest of the state; malloc'd JSON, NULL on
 * allocation failure. Takes the lock; *closed, *snaps: the counts after the last ones in it. */
char *epsil_dash_make_frame(epsil_dashboard *d, uint64_t after, uint64_t *closed, uint64_t snaps_after,
                            uint64_t *snaps);
/* Start / stop the HTTP server (dashboard_http.c). */
int epsil_dash_http_start(epsil_dashboard *d, epsil_error *err);
void epsil_dash_http_stop(epsil_dashboard *d);

#endif
