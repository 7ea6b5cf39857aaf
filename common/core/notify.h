/* systemd readiness and watchdog (no-ops when not run under systemd). */
#ifndef EPSIL_CORE_NOTIFY_H
#define EPSIL_CORE_NOTIFY_H

#include <stdint.h>

void epsil_notify_ready(void);
void epsil_notify_watchdog(void);
void epsil_notify_stopping(void);
void epsil_notify_status(const char *status);
/* Watchdog interval requested by systemd in microseconds, 0 if none. */
uint64_t epsil_notify_watchdog_usec(void);

#endif
