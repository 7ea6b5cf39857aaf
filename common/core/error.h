/* Errors: functions return 0 or a negative errno; the cause goes into an epsil_error. */
#ifndef EPSIL_CORE_ERROR_H
#define EPSIL_CORE_ERROR_H

#include <errno.h>

typedef struct epsil_error {
    int code;        /* negative errno of the first failure, 0 if none */
    char msg[512];   /* names the cause: file, line, key, column, ... */
} epsil_error;

/* Record a failure (first one wins) and return `code` (a negative errno). err may be NULL. */
int epsil_fail(epsil_error *err, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Prefix the message already in err (e.g. with a file name). */
void epsil_error_prefix(epsil_error *err, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

#endif
