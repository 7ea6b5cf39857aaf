/* Progress line: rate-limited, redrawn in place on a terminal, plain lines otherwise. */
#include "io/progress.h"
#include "core/clock.h"

#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct epsil_progress {
    FILE *f;
    char label[64];
    double total, done;
    int tty;
    int64_t t0_ns, last_ns;
    int printed;
    size_t last_len;
};

static int64_t mono_ns(void)
{
    return epsil_now_ns();
}

epsil_progress *epsil_progress_new_ex(FILE *f, const char *label, double total, int tty)
{
    epsil_progress *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->f = f ? f : stderr;
    snprintf(p->label, sizeof p->label, "%s", label ? label : "");
    p->total = total;
    p->tty = tty < 0 ? isatty(fileno(p->f)) : tty != 0;
    p->t0_ns = mono_ns();
    return p;
}

epsil_progress *epsil_progress_new(FILE *f, const char *label, double total)
{
    return epsil_progress_new_ex(f, label, total, -1);
}

static void emit(epsil_progress *p, int64_t now_ns, const char *detail, int final)
{
    char line[512];
    int n = snprintf(line, sizeof line, "%s%s%.1f s", p->label, *p->label ? "  " : "",
                     (double)(now_ns - p->t0_ns) * 1e-9);
    if (p->total > 0 && n >= 0 && (size_t)n < sizeof line) {
        double pct = 100.0 * p->done / p->total;
        n += snprintf(line + n, sizeof line - (size_t)n, "  %5.1f %%", pct > 100 ? 100 : pct);
    }
    if (detail && *detail && n >= 0 && (size_t)n < sizeof line)
        n += snprintf(line + n, sizeof line - (size_t)n, "  %s", detail);
    size_t len = strlen(line);
    if (p->tty) {
        /* pad over the previous, longer line */
        fprintf(p->f, "\r%s%*s%s", line, p->last_len > len ? (int)(p->last_len - len) : 0, "",
                final ? "\n" : "");
    } else {
        fprintf(p->f, "%s\n", line);
    }
    fflush(p->f);
    p->last_len = len;
    p->printed = 1;
}

int epsil_progress_update_at(epsil_progress *p, int64_t now_ns, double done, const char *detail)
{
    if (!p)
        return 0;
    p->done = done;
    int64_t min_gap = p->tty ? 250000000 : 1000000000; /* 4 Hz on a terminal, 1 Hz in logs */
    if (p->printed ? now_ns - p->last_ns < min_gap : now_ns - p->t0_ns < min_gap)
        return 0;
    p->last_ns = now_ns;
    emit(p, now_ns, detail, 0);
    return 1;
}

void epsil_progress_update(epsil_progress *p, double done, const char *fmt, ...)
{
    if (!p)
        return;
    int64_t now = mono_ns();
    int64_t min_gap = p->tty ? 250000000 : 1000000000;
    p->done = done;
    if (p->printed ? now - p->last_ns < min_gap : now - p->t0_ns < min_gap)
        return; /* cheap path: no formatting */
    char detail[384] = "";
    if (fmt) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(detail, sizeof detail, fmt, ap);
        va_end(ap);
    }
    epsil_progress_update_at(p, now, done, detail);
}

void epsil_progress_finish(epsil_progress *p, const char *fmt, ...)
{
    if (!p)
        return;
    char detail[384] = "";
    if (fmt) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(detail, sizeof detail, fmt, ap);
        va_end(ap);
    }
    if (p->total > 0)
        p->done = p->total;
    emit(p, mono_ns(), detail, 1);
    free(p);
}

void epsil_progress_free(epsil_progress *p)
{
    if (p && p->tty && p->printed)
        fputc('\n', p->f);
    free(p);
}
