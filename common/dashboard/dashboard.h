/* The live dashboard: one more DDS subscriber of a running stack (best-effort, keep-last
 * readers of its own: it never writes and cannot hold a writer up, the recorder's reliable
 * readers are untouched) and a web server on 127.0.0.1 (civetweb) whose page
 * (share/dashboard/) draws strip charts of the signals at display rate with dygraphs (Debian's
 * libjs-dygraphs, served from /usr/share/javascript). Server-sent events at /api/stream carry
 * the frames of dashboard/frame.h: a new page first gets the bins still in the ring.
 *   GET  /                      the page (index.html, app.js, style.css from the page dir)
 *   GET  /javascript/...        files of the JavaScript dir (dygraphs)
 *   GET  /api/stream            text/event-stream of frames (20 Hz)
 *   GET  /api/frame[?after=N&after_status=M]   one frame: the bins closed after count N and the
 *                               status snapshots after count M (all kept: none given)
 *   POST /api/drawn, GET /api/drawn   what the page last drew (it posts it; tests read it)
 *   GET  /run/NAME              a file of the run directory listed in the frame's run.links
 * After the run (a RunControl stop, or the stream silent 2 s after it ran, or
 * epsil_dashboard_run_ended) the run directory's recording and plots are linked; with
 * `analyze`, the force-tracking plots of epsil analyze are made first (RUN_DIR/plots). */
#ifndef EPSIL_DASHBOARD_DASHBOARD_H
#define EPSIL_DASHBOARD_DASHBOARD_H

#include "core/error.h"

typedef struct epsil_dashboard_opts {
    const char *profile_name;  /* the stack's profile, "shm" (default) or "net": the readers' QoS */
    int domain;
    int net_participant;       /* 1: the participant on the net configuration whatever the profile
                                * (a process that already has one there, e.g. epsil up's own) */
    const char *bind;          /* listening address, default "127.0.0.1" */
    int port;                  /* default 8160 */
    const char *run_dir;       /* NULL: no links after the run */
    int analyze;               /* 1: make the analysis plots into RUN_DIR/plots after the run */
    const char *page_dir;      /* NULL: $EPSIL_DASHBOARD_DIR, the source tree's share/dashboard,
                                * the installed share/epsil/dashboard */
    const char *js_dir;        /* NULL: /usr/share/javascript */
    double bin_s;              /* display bin, default 0.02 s (20 cycles) */
    double history_s;          /* bins kept for a new page, default 30 s (the page shows 20) */
} epsil_dashboard_opts;

typedef struct epsil_dashboard epsil_dashboard;

void epsil_dashboard_defaults(epsil_dashboard_opts *o);
/* Create the readers and start the server and the reader thread. Returns 0 or negative errno
 * (err names the cause: RouDi not running under shm, the port taken, no page dir). */
int epsil_dashboard_start(const epsil_dashboard_opts *o, epsil_dashboard **out, epsil_error *err);
/* "http://127.0.0.1:8160/" */
const char *epsil_dashboard_url(const epsil_dashboard *d);
/* The run is over and its files are written: link them (and make the plots with `analyze`). */
void epsil_dashboard_run_ended(epsil_dashboard *d);
/* 1 once the run is over and its links are in the frames. */
int epsil_dashboard_links_ready(epsil_dashboard *d);
/* Stop the thread and the server, delete the readers, free. NULL: no-op. */
void epsil_dashboard_stop(epsil_dashboard *d);

#endif
