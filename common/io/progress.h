/* One-line progress display on stderr (or any stream).
 * On a terminal: the line is redrawn in place (carriage return), at most ~4 times a second.
 * Otherwise (a log file, a pipe): plain newline-terminated lines, at most one a second.
 * Each line: "LABEL  12.3 s  45.6 %  DETAIL" where DETAIL is formatted by the caller.
 *
 *   epsil_progress *pg = epsil_progress_new(NULL, "sim", 120.0);
 *   for (...) epsil_progress_update(pg, t_s, "t=%.1f s, %.0fx real time", t_s, rtf);
 *   epsil_progress_finish(pg, "%zu samples", n);     // final line, newline, frees
 */
#ifndef EPSIL_IO_PROGRESS_H
#define EPSIL_IO_PROGRESS_H

#include <stdint.h>
#include <stdio.h>

typedef struct epsil_progress epsil_progress;

/* f NULL: stderr. total <= 0: no percentage. tty < 0: detect with isatty, else force 0/1. */
epsil_progress *epsil_progress_new(FILE *f, const char *label, double total);
epsil_progress *epsil_progress_new_ex(FILE *f, const char *label, double total, int tty);

/* Cheap when rate-limited (one clock read); fmt may be NULL. */
void epsil_progress_update(epsil_progress *p, double done, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* Same with an explicit monotonic time in ns (for tests). Returns 1 if a line was printed. */
int epsil_progress_update_at(epsil_progress *p, int64_t now_ns, double done, const char *detail);

/* Print the final line (always), end it with a newline and free p. fmt may be NULL. */
void epsil_progress_finish(epsil_progress *p, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
void epsil_progress_free(epsil_progress *p);

#endif
