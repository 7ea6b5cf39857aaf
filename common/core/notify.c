#include "core/notify.h"

#include <stdio.h>

#ifdef EPSIL_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
void epsil_notify_ready(void) { sd_notify(0, "READY=1"); }
void epsil_notify_watchdog(void) { sd_notify(0, "WATCHDOG=1"); }
void epsil_notify_stopping(void) { sd_notify(0, "STOPPING=1"); }
void epsil_notify_status(const char *status)
{
    char buf[256];
    snprintf(buf, sizeof buf, "STATUS=%s", status);
    sd_notify(0, buf);
}
uint64_t epsil_notify_watchdog_usec(void)
{
    uint64_t usec = 0;
    return sd_watchdog_enabled(0, &usec) > 0 ? usec : 0;
}
#else
void epsil_notify_ready(void) {}
void epsil_notify_watchdog(void) {}
void epsil_notify_stopping(void) {}
void epsil_notify_status(const char *status) { (void)status; }
uint64_t epsil_notify_watchdog_usec(void) { return 0; }
#endif
