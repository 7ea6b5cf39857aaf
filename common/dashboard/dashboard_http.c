/* The live dashboard's web server (civetweb): the page, dygraphs, the frame stream, what the
 * page drew, the run directory's files (dashboard/dashboard.h lists the routes). */
#include "dashboard/dashboard_priv.h"

#include <civetweb.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define DRAWN_MAX (256 * 1024)

static int send_text(struct mg_connection *c, int code, const char *type, const char *body)
{
    size_t n = strlen(body);
    mg_printf(c,
              "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
              "Connection: close\r\n\r\n",
              code, code == 200 ? "OK" : "Error", type, n);
    mg_write(c, body, n);
    return code;
}

static int send_file(struct mg_connection *c, const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISREG(st.st_mode))
        return send_text(c, 404, "text/plain", "not found\n");
    mg_send_mime_file(c, path, NULL);
    return 200;
}

/* "/", "/index.html", "/app.js", "/style.css": the page dir's files, nothing else */
static int h_page(struct mg_connection *c, void *cb)
{
    epsil_dashboard *d = cb;
    const char *uri = mg_get_request_info(c)->local_uri;
    static const char *const files[] = { "index.html", "app.js", "style.css" };
    const char *name = uri && strcmp(uri, "/") == 0 ? "index.html" : NULL;
    for (size_t i = 0; !name && uri && i < sizeof files / sizeof files[0]; i++)
        if (strcmp(uri + 1, files[i]) == 0)
            name = files[i];
    if (!name)
        return send_text(c, 404, "text/plain", "not found\n");
    char path[PATH_MAX + 32];
    snprintf(path, sizeof path, "%s/%s", d->page_dir, name);
    return send_file(c, path);
}

/* /javascript/REST: the system's JavaScript dir (Debian's /usr/share/javascript) */
static int h_js(struct mg_connection *c, void *cb)
{
    epsil_dashboard *d = cb;
    const char *uri = mg_get_request_info(c)->local_uri;
    const char *rest = uri ? uri + strlen("/javascript/") : "";
    if (!uri || strncmp(uri, "/javascript/", 12) != 0 || strstr(rest, "..") || !rest[0])
        return send_text(c, 404, "text/plain", "not found\n");
    char path[PATH_MAX + 256];
    snprintf(path, sizeof path, "%s/%s", d->js_dir, rest);
    return send_file(c, path);
}

/* /run/NAME: only the files the frame links */
static int h_run(struct mg_connection *c, void *cb)
{
    epsil_dashboard *d = cb;
    const char *uri = mg_get_request_info(c)->local_uri;
    char path[PATH_MAX];
    path[0] = 0;
    pthread_mutex_lock(&d->lock);
    for (size_t i = 0; uri && d->links_ready && i < d->nlinks; i++)
        if (strcmp(uri, d->link_href[i]) == 0)
            snprintf(path, sizeof path, "%s", d->link_path[i]);
    pthread_mutex_unlock(&d->lock);
    if (!path[0])
        return send_text(c, 404, "text/plain", "not a file of the run\n");
    return send_file(c, path);
}

static uint64_t query_after(const struct mg_request_info *ri, const char *name)
{
    char v[32];
    if (!ri->query_string || mg_get_var(ri->query_string, strlen(ri->query_string), name, v, sizeof v) <= 0)
        return 0;
    return strtoull(v, NULL, 10);
}

static int h_frame(struct mg_connection *c, void *cb)
{
    uint64_t closed, snaps;
    const struct mg_request_info *ri = mg_get_request_info(c);
    char *s = epsil_dash_make_frame(cb, query_after(ri, "after"), &closed, query_after(ri, "after_status"), &snaps);
    if (!s)
        return send_text(c, 500, "text/plain", "out of memory\n");
    int rc = send_text(c, 200, "application/json", s);
    free(s);
    return rc;
}

/* Server-sent events: the kept bins first, then a frame of the new ones at every tick, until
 * the client goes or the dashboard stops. */
static int h_stream(struct mg_connection *c, void *cb)
{
    epsil_dashboard *d = cb;
    mg_printf(c, "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n"
                 "Connection: close\r\n\r\n");
    const struct mg_request_info *ri = mg_get_request_info(c);
    uint64_t closed = query_after(ri, "after"), snaps = query_after(ri, "after_status"), ticks = 0;
    while (!atomic_load(&d->stop)) {
        char *s = epsil_dash_make_frame(d, closed, &closed, snaps, &snaps);
        if (!s)
            break;
        int ok = mg_write(c, "data: ", 6) > 0 && mg_write(c, s, strlen(s)) > 0 && mg_write(c, "\n\n", 2) > 0;
        free(s);
        if (!ok)
            break;
        pthread_mutex_lock(&d->lock);
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        ts.tv_sec += 1;
        while (d->ticks == ticks && !atomic_load(&d->stop))
            if (pthread_cond_timedwait(&d->tick, &d->lock, &ts) == ETIMEDOUT)
                break;
        ticks = d->ticks;
        pthread_mutex_unlock(&d->lock);
    }
    return 200;
}

static int h_drawn(struct mg_connection *c, void *cb)
{
    epsil_dashboard *d = cb;
    const struct mg_request_info *ri = mg_get_request_info(c);
    if (strcmp(ri->request_method, "POST") == 0) {
        if (ri->content_length <= 0 || ri->content_length > DRAWN_MAX)
            return send_text(c, 413, "text/plain", "body missing or too large\n");
        size_t n = (size_t)ri->content_length, got = 0;
        char *body = malloc(n + 1);
        if (!body)
            return send_text(c, 500, "text/plain", "out of memory\n");
        while (got < n) {
            int r = mg_read(c, body + got, n - got);
            if (r <= 0)
                break;
            got += (size_t)r;
        }
        body[got] = 0;
        pthread_mutex_lock(&d->lock);
        free(d->drawn);
        d->drawn = body;
        pthread_mutex_unlock(&d->lock);
        return send_text(c, 200, "application/json", "{}");
    }
    pthread_mutex_lock(&d->lock);
    char *s = strdup(d->drawn ? d->drawn : "{}");
    pthread_mutex_unlock(&d->lock);
    int rc = s ? send_text(c, 200, "application/json", s) : send_text(c, 500, "text/plain", "out of memory\n");
    free(s);
    return rc;
}

int epsil_dash_http_start(epsil_dashboard *d, epsil_error *err)
{
    char ports[96];
    snprintf(ports, sizeof ports, "%s:%d", d->bind, d->o.port);
    const char *opts[] = { "listening_ports", ports, "num_threads", "12", "enable_directory_listing", "no", NULL };
    mg_init_library(0);
    struct mg_callbacks cbs;
    memset(&cbs, 0, sizeof cbs);
    d->http = mg_start(&cbs, d, opts);
    if (!d->http)
        return epsil_fail(err, -EADDRINUSE, "dashboard: cannot listen on %s (port taken, or not an address of this "
                                            "host)", ports);
    mg_set_request_handler(d->http, "/api/stream$", h_stream, d);
    mg_set_request_handler(d->http, "/api/frame$", h_frame, d);
    mg_set_request_handler(d->http, "/api/drawn$", h_drawn, d);
    mg_set_request_handler(d->http, "/javascript/", h_js, d);
    mg_set_request_handler(d->http, "/run/", h_run, d);
    mg_set_request_handler(d->http, "/$", h_page, d);
    mg_set_request_handler(d->http, "/index.html$", h_page, d);
    mg_set_request_handler(d->http, "/app.js$", h_page, d);
    mg_set_request_handler(d->http, "/style.css$", h_page, d);
    return 0;
}

void epsil_dash_http_stop(epsil_dashboard *d)
{
    if (d->http)
        mg_stop(d->http);
    d->http = NULL;
}
