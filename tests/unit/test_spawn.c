/* The supervisor's processes (supervise/spawn.h) with /bin/sh as the child: a spawned child's
 * output goes to its log (truncated, or appended for a restart), it gets the environment asked
 * for, reads /dev/null and leads its own process group; a set of children is ended by SIGTERM
 * (at once, or when the tick asks), a child that ignores it by SIGKILL, and each end is marked;
 * epsil_child_stop, mkdir -p, the services' executables, a log's tail, --cpu, the signalfd. */
#include <errno.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>

#include "supervise/spawn.h"

#define SH "/bin/sh"
#define NEVER 600000000000LL /* 10 min: a limit the test never reaches */

static char tmpdir[64];

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/epsil-test-spawn-XXXXXX");
    return mkdtemp(tmpdir) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf %s", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void slurp(const char *path, char *out, size_t n)
{
    FILE *f = fopen(path, "r");
    size_t k = f ? fread(out, 1, n - 1, f) : 0;
    out[k] = 0;
    if (f)
        fclose(f);
}

/* spawn sh -c script and wait until it has ended by itself */
static epsil_proc run_sh(const char *script, const epsil_spawn_opts *o)
{
    char *av[] = { SH, "-c", (char *)script, NULL };
    epsil_proc p = { .pid = epsil_spawn(av, o) };
    assert_true(p.pid > 0);
    epsil_proc_end(&p, 1, NEVER, NEVER, NULL, NULL, NULL);
    return p;
}

/* a child that ignores SIGTERM, once it does (it says so in its log) */
static pid_t stubborn(void)
{
    char log[128], text[64] = "";
    snprintf(log, sizeof log, "%s/stubborn.log", tmpdir);
    char *av[] = { SH, "-c", "trap '' TERM; echo ready; exec sleep 30", NULL };
    pid_t pid = epsil_spawn(av, &(epsil_spawn_opts){ .log = log });
    assert_true(pid > 0);
    while (strcmp(text, "ready\n") != 0) {
        usleep(10000);
        slurp(log, text, sizeof text);
    }
    return pid;
}

static void test_log_env_status(void **state)
{
    (void)state;
    char log[128], text[256];
    snprintf(log, sizeof log, "%s/child.log", tmpdir);
    epsil_spawn_opts o = { .log = log, .env_name = "EPSIL_TEST_VALUE", .env_value = "forty-two" };
    epsil_proc p = run_sh("echo \"$EPSIL_TEST_VALUE\"; echo err >&2; exit 3", &o);
    assert_true(p.exited && !p.termed);
    assert_true(WIFEXITED(p.status) && WEXITSTATUS(p.status) == 3);
    slurp(log, text, sizeof text);
    assert_string_equal(text, "forty-two\nerr\n");
    /* a restart continues the log, a new start truncates it */
    o.append = 1;
    run_sh("echo two", &o);
    slurp(log, text, sizeof text);
    assert_string_equal(text, "forty-two\nerr\ntwo\n");
    o.append = 0;
    run_sh("echo three", &o);
    slurp(log, text, sizeof text);
    assert_string_equal(text, "three\n");
    /* stdin is /dev/null: cat ends at once, with nothing */
    p = run_sh("cat; echo \"end $?\"", &o);
    slurp(log, text, sizeof text);
    assert_string_equal(text, "end 0\n");
    /* no environment asked for: none set */
    epsil_spawn_opts plain = { .log = log };
    run_sh("echo \"[${EPSIL_TEST_VALUE:-unset}]\"", &plain);
    slurp(log, text, sizeof text);
    assert_string_equal(text, "[unset]\n");
}

static void test_own_group(void **state)
{
    (void)state;
    char *av[] = { SH, "-c", "exec sleep 30", NULL };
    epsil_proc p = { .pid = epsil_spawn(av, NULL) };
    assert_true(p.pid > 0);
    pid_t g = -1;
    for (int k = 0; k < 1000 && (g = getpgid(p.pid)) != p.pid; k++)
        usleep(10000);
    assert_int_equal(g, p.pid);
    assert_int_not_equal(g, getpgid(0));
    epsil_proc_end(&p, 1, 0, NEVER, NULL, NULL, NULL);
}

static void test_end_term_and_kill(void **state)
{
    (void)state;
    char *sleeper[] = { SH, "-c", "exec sleep 30", NULL };
    /* the shell ignores SIGTERM and so does the sleep it becomes */
    epsil_proc p[3] = { { .pid = epsil_spawn(sleeper, NULL) }, { .pid = 0 }, { .pid = stubborn() } };
    assert_true(p[0].pid > 0 && p[2].pid > 0);
    assert_int_equal(epsil_proc_running(p, 3), 2); /* pid 0: none */
    epsil_proc_end(p, 3, 0, 300000000LL, NULL, NULL, NULL);
    assert_int_equal(epsil_proc_running(p, 3), 0);
    assert_true(p[0].exited && p[0].termed && WIFSIGNALED(p[0].status) && WTERMSIG(p[0].status) == SIGTERM);
    assert_true(!p[1].exited && !p[1].termed);
    assert_true(p[2].exited && p[2].termed && WIFSIGNALED(p[2].status) && WTERMSIG(p[2].status) == SIGKILL);
}

static int ticks;
static int third_tick(void *arg)
{
    (void)arg;
    return ++ticks >= 3;
}

static void test_end_when_asked(void **state)
{
    (void)state;
    char *sleeper[] = { SH, "-c", "exec sleep 30", NULL };
    epsil_proc p = { .pid = epsil_spawn(sleeper, NULL) };
    ticks = 0;
    /* the SIGTERM would come only after NEVER: the tick asks for it */
    epsil_proc_end(&p, 1, NEVER, NEVER, third_tick, NULL, NULL);
    assert_true(ticks >= 3);
    assert_true(p.exited && p.termed && WIFSIGNALED(p.status) && WTERMSIG(p.status) == SIGTERM);
    /* a child that has ended already is reaped, never signalled */
    char *quick[] = { SH, "-c", "exit 0", NULL };
    epsil_proc q = { .pid = epsil_spawn(quick, NULL) };
    while (!q.exited) {
        epsil_proc_reap(&q, 1);
        usleep(10000);
    }
    epsil_proc_signal(&q, 1, SIGKILL);
    epsil_proc_end(&q, 1, 0, 0, NULL, NULL, NULL);
    assert_true(!q.termed && WIFEXITED(q.status) && WEXITSTATUS(q.status) == 0);
}

static void test_child_stop(void **state)
{
    (void)state;
    char *sleeper[] = { SH, "-c", "exec sleep 30", NULL };
    int st = 0;
    pid_t a = epsil_spawn(sleeper, NULL);
    assert_int_equal(epsil_child_stop(a, SIGTERM, NEVER, &st), 1);
    assert_true(WIFSIGNALED(st) && WTERMSIG(st) == SIGTERM);
    pid_t b = stubborn();
    assert_int_equal(epsil_child_stop(b, SIGTERM, 200000000LL, &st), 0);
    assert_true(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL);
}

static void test_files(void **state)
{
    (void)state;
    char path[256], exe[512];
    snprintf(path, sizeof path, "%s/a/b/c", tmpdir);
    assert_int_equal(epsil_mkdir_p(path), 0);
    assert_int_equal(epsil_mkdir_p(path), 0); /* there already */
    struct stat sb;
    assert_true(stat(path, &sb) == 0 && S_ISDIR(sb.st_mode));
    char file[256];
    snprintf(file, sizeof file, "%s/plain", tmpdir);
    FILE *f = fopen(file, "w");
    assert_non_null(f);
    for (int i = 1; i <= 20; i++)
        fprintf(f, "line %d\n", i);
    fclose(f);
    snprintf(path, sizeof path, "%s/plain/sub", tmpdir);
    assert_int_equal(epsil_mkdir_p(path), -ENOTDIR);
    /* a log's last lines */
    char *text = NULL;
    size_t len = 0;
    FILE *m = open_memstream(&text, &len);
    epsil_log_tail(m, file, 3);
    epsil_log_tail(m, "/nonexistent/log", 3);
    fclose(m);
    assert_string_equal(text, "    | line 18\n    | line 19\n    | line 20\n");
    free(text);
    /* a service's executable: DIR/NAME/epsil-NAME (build tree) or DIR/epsil-NAME (installed) */
    snprintf(path, sizeof path, "%s/svc/alpha", tmpdir);
    assert_int_equal(epsil_mkdir_p(path), 0);
    snprintf(path, sizeof path, "%s/svc/alpha/epsil-alpha", tmpdir);
    f = fopen(path, "w");
    fclose(f);
    snprintf(path, sizeof path, "%s/svc", tmpdir);
    assert_int_equal(epsil_service_exe(path, "alpha", exe, sizeof exe), -ENOENT); /* not executable yet */
    snprintf(file, sizeof file, "%s/svc/alpha/epsil-alpha", tmpdir);
    chmod(file, 0755);
    assert_int_equal(epsil_service_exe(path, "alpha", exe, sizeof exe), 0);
    assert_string_equal(exe, file);
    snprintf(file, sizeof file, "%s/svc/epsil-beta", tmpdir);
    f = fopen(file, "w");
    fclose(f);
    chmod(file, 0755);
    assert_int_equal(epsil_service_exe(path, "beta", exe, sizeof exe), 0);
    assert_string_equal(exe, file);
    assert_int_equal(epsil_service_exe(path, "gamma", exe, sizeof exe), -ENOENT);
    /* $EPSIL_SERVICES_DIR first */
    setenv("EPSIL_SERVICES_DIR", path, 1);
    char dir[512];
    assert_int_equal(epsil_services_dir(dir, sizeof dir), 0);
    assert_string_equal(dir, path);
    unsetenv("EPSIL_SERVICES_DIR");
}

static void test_cpu_and_signals(void **state)
{
    (void)state;
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    char s[32];
    assert_int_equal(epsil_cpu_parse("0"), 0);
    snprintf(s, sizeof s, "%ld", n - 1);
    assert_int_equal(epsil_cpu_parse(s), n - 1);
    snprintf(s, sizeof s, "%ld", n);
    assert_int_equal(epsil_cpu_parse(s), -1);
    assert_int_equal(epsil_cpu_parse("-1"), -1);
    assert_int_equal(epsil_cpu_parse("1x"), -1);
    assert_int_equal(epsil_cpu_parse(""), -1);
    /* SIGTERM while the signalfd is open: taken from it, not delivered; the mask restored after */
    sigset_t old, now;
    int fd = epsil_signals_open(&old);
    assert_true(fd >= 0);
    assert_int_equal(epsil_signals_take(fd), 0);
    kill(getpid(), SIGTERM);
    assert_int_equal(epsil_signals_take(fd), SIGTERM);
    assert_int_equal(epsil_signals_take(fd), 0);
    assert_int_equal(epsil_signals_take(-1), 0);
    epsil_signals_close(fd, &old);
    sigprocmask(SIG_SETMASK, NULL, &now);
    assert_int_equal(sigismember(&now, SIGTERM), sigismember(&old, SIGTERM));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_log_env_status), cmocka_unit_test(test_own_group),
        cmocka_unit_test(test_end_term_and_kill), cmocka_unit_test(test_end_when_asked),
        cmocka_unit_test(test_child_stop), cmocka_unit_test(test_files),
        cmocka_unit_test(test_cpu_and_signals),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
