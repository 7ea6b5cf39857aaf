/* Processes, as the supervisor (supervise/stack.h) and the integration tests start and end them:
 * a child with its log, in its own process group, signalled when this process dies; a set of
 * children reaped, signalled and ended (SIGTERM, then SIGKILL); a service's command line; where
 * the service executables are. */
#ifndef EPSIL_SUPERVISE_SPAWN_H
#define EPSIL_SUPERVISE_SPAWN_H

#include <stddef.h>
#include <stdint.h>
#include <signal.h>
#include <stdio.h>
#include <sys/types.h>

typedef struct epsil_spawn_opts {
    const char *log;                   /* stdout and stderr to this file; NULL: this process's */
    int append;                        /* add to the log (a restart) instead of truncating it */
    const char *env_name, *env_value;  /* both non-NULL: set for the child (e.g. CYCLONEDDS_URI) */
    int death_signal;                  /* sent to the child when this process dies; 0: SIGTERM */
} epsil_spawn_opts;

/* fork + exec argv (argv[0] a path) with every signal unblocked, stdin from /dev/null, in its own
 * process group (o may be NULL: the defaults above). The child's pid, or -1 with errno set. */
pid_t epsil_spawn(char *const argv[], const epsil_spawn_opts *o);

/* A child of a set: pid 0 is none. */
typedef struct epsil_proc {
    pid_t pid;
    int exited, status;  /* reaped, with its wait status */
    int termed;          /* epsil_proc_end sent it SIGTERM while it ran */
} epsil_proc;

/* Reap those of p[0 .. n) that have ended (no waiting). */
void epsil_proc_reap(epsil_proc *p, int n);
/* How many of them have a pid and are not reaped yet. */
int epsil_proc_running(const epsil_proc *p, int n);
/* Send sig to each of them that still runs. */
void epsil_proc_signal(epsil_proc *p, int n, int sig);

/* Called every 20 ms while epsil_proc_end waits: nonzero asks for the SIGTERM at once. */
typedef int (*epsil_proc_tick)(void *arg);
/* End p[0 .. n): wait until each has exited, SIGTERM those still running term_ns after the call
 * (0: at once; earlier when tick returns nonzero), SIGKILL kill_ns after it (kill_note non-NULL:
 * that line on stderr then). tick (may be NULL) runs each round with arg. */
void epsil_proc_end(epsil_proc *p, int n, int64_t term_ns, int64_t kill_ns, epsil_proc_tick tick, void *arg,
                    const char *kill_note);

/* End child pid: send sig (0: none, it is ending by itself), wait up to timeout_ns, then
 * SIGKILL. Returns 1 when it exited within the time, 0 when it had to be killed; *status
 * (may be NULL) is its wait status. */
int epsil_child_stop(pid_t pid, int sig, int64_t timeout_ns, int *status);

/* A service's command line, as the supervisor and the tests start it: every string is used as
 * given (NULL or 0: the option is not passed). */
typedef struct epsil_svc_cmd {
    const char *exe;               /* the service's executable, or epsil-compose */
    const char *profile, *domain;  /* --profile, --domain (always) */
    const char *config;            /* --config */
    const char *rt_priority;       /* --rt-priority */
    int lockstep;                  /* --lockstep */
    const char *cpu;               /* --cpu */
    const char *side;              /* a controller's --side left|right */
    const char *manoeuvre;         /* the gateway's (or its process's) --manoeuvre */
    const char *duration;          /* and --duration */
    const char *out;               /* the recorder's --out */
    const char *hosted[8];         /* epsil-compose: the services it runs, in order */
    int n_hosted;
} epsil_svc_cmd;
/* Append c's argument vector to av[n ..] and terminate it with NULL; av holds max entries.
 * Returns the index of the NULL (the new n), or -E2BIG when it does not fit. */
int epsil_svc_cmd_argv(const epsil_svc_cmd *c, char **av, int n, int max);

/* The directory of the service executables: $EPSIL_SERVICES_DIR, else found from this program's
 * place (BUILD/tools/epsil, BUILD/tests/X/Y, or installed side by side). 0 or negative errno. */
int epsil_services_dir(char *out, size_t n);
/* The executable epsil-NAME in dir: DIR/NAME/epsil-NAME (a build tree) or DIR/epsil-NAME
 * (installed). 0 or -ENOENT. */
int epsil_service_exe(const char *dir, const char *name, char *out, size_t outlen);

/* mkdir -p: create path and its parents (0777 less umask); 0 or negative errno. */
int epsil_mkdir_p(const char *path);
/* The last lines (at most 64) of a log on f, each as "    | LINE". Nothing when it cannot be read. */
void epsil_log_tail(FILE *f, const char *path, int lines);
/* SIGINT, SIGTERM and SIGHUP blocked and taken through a signalfd (non-blocking, close-on-exec),
 * so that a run is always cleaned up: the fd, or -1; *old gets the signal mask before. */
int epsil_signals_open(sigset_t *old);
/* The last of the signals pending on sigfd (its number), 0 when none (or sigfd < 0). */
int epsil_signals_take(int sigfd);
/* Close sigfd (when >= 0) and restore the mask old. */
void epsil_signals_close(int sigfd, const sigset_t *old);
/* A --cpu argument: the CPU number, or -1 unless it is a whole number below the CPUs online. */
long epsil_cpu_parse(const char *s);

#endif
