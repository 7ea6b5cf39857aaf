/* One run of the stack per host and domain: `epsil up` holds an flock on a lock file for the
 * host's RouDi (shm: iceoryx shares one RouDi host-wide) and one for its DDS domain (every
 * profile), with the owner's pid, domain, profile and start time in it as text; a second run
 * meets the lock and is refused with the holder named. The lock goes with the process (closed
 * on exec, released by the kernel when the holder dies), the file stays.
 *
 *   epsil_runlock l; char why[300];
 *   if (epsil_runlock_take(NULL, "shm", 61, &l, why, sizeof why) == -EBUSY) refuse(why);
 *   ...; epsil_runlock_release(&l); */
#ifndef EPSIL_SUPERVISE_RUNLOCK_H
#define EPSIL_SUPERVISE_RUNLOCK_H

#include <stddef.h>
#include <sys/types.h>

/* The directory of the locks: $EPSIL_LOCK_DIR, else /tmp (where iox-roudi keeps its own). */
const char *epsil_runlock_dir(void);

/* DIR/epsil-up-shm.lock (host, for the shm profile's RouDi) or DIR/epsil-up-domain-N.lock.
 * 0, or -ENAMETOOLONG. */
int epsil_runlock_path(const char *dir, int host_wide, int domain, char *out, size_t n);

typedef struct epsil_runlock_info {
    pid_t pid;
    int domain;
    char profile[16];
    long long since_unix;  /* seconds since the epoch */
} epsil_runlock_info;

/* The text in a lock file: "pid P\ndomain D\nprofile NAME\nsince UNIX (ISO-8601 UTC)\n". Returns
 * its length (truncated at n), as snprintf. */
int epsil_runlock_format(const epsil_runlock_info *i, char *buf, size_t n);
/* Back from that text; 0, or -EINVAL when the pid or the domain is missing. */
int epsil_runlock_parse(const char *text, epsil_runlock_info *i);
/* "pid P, domain D, profile NAME, since HH:MM:SS UTC (N s ago)" at now_unix */
void epsil_runlock_describe(const epsil_runlock_info *i, long long now_unix, char *out, size_t n);

typedef struct epsil_runlock {
    int fd[2];             /* the host's (shm) and the domain's; -1: not held */
} epsil_runlock;

/* Take the locks of a run of profile on domain in dir (NULL: epsil_runlock_dir()): the host's
 * when profile is "shm", the domain's always. 0; -EBUSY when another process holds one (why:
 * who, from its file, and the file); other negative errno (why says). Nothing held on failure. */
int epsil_runlock_take(const char *dir, const char *profile, int domain, epsil_runlock *l, char *why, size_t n);
void epsil_runlock_release(epsil_runlock *l);

#endif
