/* One run per host and domain (supervise/runlock.h). */
#include "supervise/runlock.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <time.h>
#include <unistd.h>

const char *epsil_runlock_dir(void)
{
    const char *d = getenv("EPSIL_LOCK_DIR");
    return d && d[0] ? d : "/tmp";
}

int epsil_runlock_path(const char *dir, int host_wide, int domain, char *out, size_t n)
{
    int w = host_wide ? snprintf(out, n, "%s/epsil-up-shm.lock", dir)
                      : snprintf(out, n, "%s/epsil-up-domain-%d.lock", dir, domain);
    return w < 0 || (size_t)w >= n ? -ENAMETOOLONG : 0;
}

int epsil_runlock_format(const epsil_runlock_info *i, char *buf, size_t n)
{
    time_t t = (time_t)i->since_unix;
    struct tm tm;
    char iso[32] = "?";
    if (gmtime_r(&t, &tm))
        strftime(iso, sizeof iso, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return snprintf(buf, n, "pid %ld\ndomain %d\nprofile %s\nsince %lld (%s)\n", (long)i->pid, i->domain,
                    i->profile, i->since_unix, iso);
}

int epsil_runlock_parse(const char *text, epsil_runlock_info *i)
{
    memset(i, 0, sizeof *i);
    int have_pid = 0, have_domain = 0;
    const char *p = text;
    while (p && *p) {
        long v;
        long long ll;
        char word[16];
        if (sscanf(p, "pid %ld", &v) == 1) {
            i->pid = (pid_t)v;
            have_pid = v > 0;
        } else if (sscanf(p, "domain %ld", &v) == 1) {
            i->domain = (int)v;
            have_domain = 1;
        } else if (sscanf(p, "profile %15s", word) == 1) {
            snprintf(i->profile, sizeof i->profile, "%s", word);
        } else if (sscanf(p, "since %lld", &ll) == 1) {
            i->since_unix = ll;
        }
        p = strchr(p, '\n');
        if (p)
            p++;
    }
    return have_pid && have_domain ? 0 : -EINVAL;
}

void epsil_runlock_describe(const epsil_runlock_info *i, long long now_unix, char *out, size_t n)
{
    time_t t = (time_t)i->since_unix;
    struct tm tm;
    char hms[16] = "?";
    if (gmtime_r(&t, &tm))
        strftime(hms, sizeof hms, "%H:%M:%S", &tm);
    snprintf(out, n, "pid %ld, domain %d, profile %s, since %s UTC (%lld s ago)", (long)i->pid, i->domain,
             i->profile[0] ? i->profile : "?", hms, now_unix - i->since_unix);
}

/* Open and lock one file; write who we are. fd, -EBUSY (why: the holder), or -errno. */
static int take_one(const char *path, const epsil_runlock_info *me, char *why, size_t n)
{
    int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) {
        int e = errno;
        snprintf(why, n, "cannot open the run lock %s: %s", path, strerror(e));
        return -e;
    }
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
        int e = errno;
        if (e == EWOULDBLOCK) {
            char text[256] = "";
            ssize_t r = pread(fd, text, sizeof text - 1, 0);
            text[r > 0 ? r : 0] = '\0';
            epsil_runlock_info other;
            char who[160];
            if (epsil_runlock_parse(text, &other) == 0)
                epsil_runlock_describe(&other, (long long)time(NULL), who, sizeof who);
            else
                snprintf(who, sizeof who, "a process that has not written its name yet");
            snprintf(why, n, "another epsil up runs here: %s (lock %s)", who, path);
            close(fd);
            return -EBUSY;
        }
        snprintf(why, n, "cannot lock %s: %s", path, strerror(e));
        close(fd);
        return -e;
    }
    char text[256];
    int len = epsil_runlock_format(me, text, sizeof text);
    if (ftruncate(fd, 0) != 0 || pwrite(fd, text, (size_t)len, 0) != len) {
        int e = errno ? errno : EIO;
        snprintf(why, n, "cannot write the run lock %s: %s", path, strerror(e));
        close(fd);
        return -e;
    }
    return fd;
}

int epsil_runlock_take(const char *dir, const char *profile, int domain, epsil_runlock *l, char *why, size_t n)
{
    l->fd[0] = l->fd[1] = -1;
    if (!dir)
        dir = epsil_runlock_dir();
    epsil_runlock_info me = { .pid = getpid(), .domain = domain, .since_unix = (long long)time(NULL) };
    snprintf(me.profile, sizeof me.profile, "%s", profile ? profile : "?");
    char path[PATH_MAX];
    for (int k = 0; k < 2; k++) {
        int host_wide = k == 0;
        if (host_wide && (!profile || strcmp(profile, "shm") != 0))
            continue;
        if (epsil_runlock_path(dir, host_wide, domain, path, sizeof path) < 0) {
            snprintf(why, n, "run lock directory too long: %s", dir);
            epsil_runlock_release(l);
            return -ENAMETOOLONG;
        }
        int fd = take_one(path, &me, why, n);
        if (fd < 0) {
            epsil_runlock_release(l);
            return fd;
        }
        l->fd[k] = fd;
    }
    return 0;
}

void epsil_runlock_release(epsil_runlock *l)
{
    for (int k = 0; k < 2; k++) {
        if (l->fd[k] >= 0)
            close(l->fd[k]);
        l->fd[k] = -1;
    }
}
