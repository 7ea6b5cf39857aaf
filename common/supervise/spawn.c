#include "supervise/spawn.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "core/clock.h"
#include "dds/endpoint.h" /* epsil_nap */

pid_t epsil_spawn(char *const argv[], const epsil_spawn_opts *o)
{
    static const epsil_spawn_opts none_given = { 0 };
    if (!o)
        o = &none_given;
    pid_t pid = fork();
    if (pid != 0)
        return pid;
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, o->death_signal ? o->death_signal : SIGTERM);
    if (o->env_name && o->env_value)
        setenv(o->env_name, o->env_value, 1);
    /* Debian's libhdf5 links libcurl-gnutls, whose GnuTLS initialises itself in a library
     * constructor (crypto back-ends, p11-kit modules) although no service uses TLS: 0.85 MB of
     * the recorder's RSS. Unless the caller chose otherwise */
    setenv("GNUTLS_NO_IMPLICIT_INIT", "1", 0);
    if (o->log) {
        int fd = open(o->log, O_WRONLY | O_CREAT | (o->append ? O_APPEND : O_TRUNC) | O_CLOEXEC, 0644);
        if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
        }
    }
    int nul = open("/dev/null", O_RDONLY);
    if (nul >= 0)
        dup2(nul, 0);
    execv(argv[0], argv);
    _exit(127);
}

void epsil_proc_reap(epsil_proc *p, int n)
{
    for (int i = 0; i < n; i++) {
        if (p[i].pid <= 0 || p[i].exited)
            continue;
        int s;
        if (waitpid(p[i].pid, &s, WNOHANG) == p[i].pid) {
            p[i].exited = 1;
            p[i].status = s;
        }
    }
}

int epsil_proc_running(const epsil_proc *p, int n)
{
    int k = 0;
    for (int i = 0; i < n; i++)
        k += p[i].pid > 0 && !p[i].exited;
    return k;
}

void epsil_proc_signal(epsil_proc *p, int n, int sig)
{
    for (int i = 0; i < n; i++)
        if (p[i].pid > 0 && !p[i].exited)
            kill(p[i].pid, sig);
}

void epsil_proc_end(epsil_proc *p, int n, int64_t term_ns, int64_t kill_ns, epsil_proc_tick tick, void *arg,
                    const char *kill_note)
{
    int64_t t0 = epsil_now_ns();
    int termed = 0, killed = 0;
    for (;;) {
        epsil_proc_reap(p, n);
        int now_please = tick ? tick(arg) : 0;
        if (!epsil_proc_running(p, n))
            break;
        int64_t el = epsil_now_ns() - t0;
        if (!termed && (el >= term_ns || now_please)) {
            for (int i = 0; i < n; i++)
                p[i].termed |= p[i].pid > 0 && !p[i].exited;
            epsil_proc_signal(p, n, SIGTERM);
            termed = 1;
        }
        if (!killed && el > kill_ns) {
            if (kill_note)
                fprintf(stderr, "%s\n", kill_note);
            epsil_proc_signal(p, n, SIGKILL);
            killed = 1;
        }
        epsil_nap(20000000LL);
    }
}

int epsil_child_stop(pid_t pid, int sig, int64_t timeout_ns, int *status)
{
    int st = 0;
    if (sig)
        kill(pid, sig);
    int64_t until = epsil_now_ns() + timeout_ns;
    for (;;) {
        pid_t r = waitpid(pid, &st, WNOHANG);
        if (r == pid || (r < 0 && errno == ECHILD)) {
            if (status)
                *status = st;
            return 1;
        }
        if (epsil_now_ns() > until)
            break;
        epsil_nap(10000000LL);
    }
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
    if (status)
        *status = st;
    return 0;
}

int epsil_svc_cmd_argv(const epsil_svc_cmd *c, char **av, int n, int max)
{
    const char *opt[][2] = {
        { "--profile", c->profile }, { "--domain", c->domain },       { "--config", c->config },
        { "--rt-priority", c->rt_priority }, { "--cpu", c->cpu },     { "--side", c->side },
        { "--manoeuvre", c->manoeuvre }, { "--duration", c->duration }, { "--out", c->out },
    };
    int need = 1 + (c->lockstep ? 1 : 0) + c->n_hosted + 1;
    for (size_t i = 0; i < sizeof opt / sizeof opt[0]; i++)
        need += opt[i][1] ? 2 : 0;
    if (n < 0 || c->n_hosted < 0 || c->n_hosted > (int)(sizeof c->hosted / sizeof c->hosted[0]) || n + need > max)
        return -E2BIG;
    av[n++] = (char *)c->exe;
    for (size_t i = 0; i < sizeof opt / sizeof opt[0]; i++)
        if (opt[i][1]) {
            av[n++] = (char *)opt[i][0];
            av[n++] = (char *)opt[i][1];
        }
    if (c->lockstep)
        av[n++] = "--lockstep";
    for (int i = 0; i < c->n_hosted; i++)
        av[n++] = (char *)c->hosted[i];
    av[n] = NULL;
    return n;
}

int epsil_services_dir(char *out, size_t n)
{
    const char *env = getenv("EPSIL_SERVICES_DIR");
    if (env && *env) {
        snprintf(out, n, "%s", env);
        return 0;
    }
    char self[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
    if (len <= 0)
        return -errno;
    self[len] = 0;
    char *dir = dirname(self);
    /* build tree: BUILD/tools/epsil, BUILD/tests/X/Y; installed: side by side */
    const char *cand[] = { "%s/../services", "%s/../../services", "%s" };
    for (size_t i = 0; i < sizeof cand / sizeof cand[0]; i++) {
        char probe[PATH_MAX + 64];
        snprintf(out, n, cand[i], dir);
        if (epsil_service_exe(out, "rig-sim", probe, sizeof probe) == 0)
            return 0;
    }
    return -ENOENT;
}

int epsil_service_exe(const char *dir, const char *name, char *out, size_t outlen)
{
    snprintf(out, outlen, "%s/%s/epsil-%s", dir, name, name);
    if (access(out, X_OK) == 0)
        return 0;
    snprintf(out, outlen, "%s/epsil-%s", dir, name);
    return access(out, X_OK) == 0 ? 0 : -ENOENT;
}

int epsil_mkdir_p(const char *path)
{
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", path);
    for (char *p = tmp + 1; *p; p++) {
        if (*p == '/') {
            *p = 0;
            if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
                return -errno;
            *p = '/';
        }
    }
    if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
        return -errno;
    return 0;
}

void epsil_log_tail(FILE *to, const char *path, int lines)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return;
    char buf[64][256];
    int n = 0;
    while (fgets(buf[n % 64], sizeof buf[0], f))
        n++;
    fclose(f);
    int from = n > lines ? n - lines : 0;
    if (n - from > 64)
        from = n - 64;
    for (int i = from; i < n; i++)
        fprintf(to, "    | %s", buf[i % 64]);
}

long epsil_cpu_parse(const char *s)
{
    char *end = NULL;
    errno = 0;
    long c = strtol(s, &end, 10);
    return end != s && !*end && errno == 0 && c >= 0 && c < sysconf(_SC_NPROCESSORS_ONLN) ? c : -1;
}

int epsil_signals_open(sigset_t *old)
{
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGHUP);
    sigprocmask(SIG_BLOCK, &set, old);
    return signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
}

int epsil_signals_take(int sigfd)
{
    struct signalfd_siginfo si;
    int got = 0;
    while (sigfd >= 0 && read(sigfd, &si, sizeof si) == (ssize_t)sizeof si)
        got = (int)si.ssi_signo;
    return got;
}

void epsil_signals_close(int sigfd, const sigset_t *old)
{
    if (sigfd >= 0)
        close(sigfd);
    sigprocmask(SIG_SETMASK, old, NULL);
}
