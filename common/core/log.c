#include "core/log.h"

#include <stdarg.h>
#include <stdio.h>
#include <time.h>

void epsil_log(enum epsil_log_level lvl, const char *tag, const char *fmt, ...)
{
    static const char *const names[] = { "debug", "info", "warn", "error" };
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    /* one fprintf per line so lines of concurrent processes do not interleave */
    fprintf(stderr, "[%10.3f] %s %s: %s\n", (double)ts.tv_sec + ts.tv_nsec * 1e-9,
            tag ? tag : "epsil", names[lvl], line);
}
