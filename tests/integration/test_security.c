/* Integration test of the "net-secure" profile (deploy/cyclonedds-net-secure.xml,
 * deploy/security/): only authenticated AND permitted participants can write the actuator
 * topics, and their data is unreadable to anyone else.
 *
 * Runs scripts/make-security.sh twice: the bench CA (identities shaper, controller, monitor)
 * and an unrelated "forged" CA whose own shaper identity grants itself everything. Then forks one
 * process per participant (each DDS participant has its own security configuration, all on the
 * net profile: UDP over loopback, no shared memory):
 *   controller   secure, identity controller: reads TieRodCommand and RunControl
 *   shaper       secure, identity shaper: writes TieRodCommand force_left_N = 100 N at 50 Hz,
 *                and ServiceStatus (an open topic)
 *   unauth       no security at all: writes TieRodCommand 9999 N and RunControl stop
 *   unpermitted  secure, identity monitor (valid certificate, permissions without publish):
 *                tries to create a TieRodCommand writer, writes 9999 N if that succeeds
 *   forged       secure with the forged CA's shaper identity: writes TieRodCommand 9999 N
 *   eavesdrop    no security: reads TieRodCommand (must get nothing) and ServiceStatus (must
 *                get the shaper's: the governance allows unauthenticated participants on the
 *                open topics)
 * Asserts: the controller gets the permitted samples (> 0), no 9999 N sample and no
 * RunControl sample, and its reader matches exactly one writer (the shaper); the unpermitted
 * writer's creation is refused; the forged writer never matches; the eavesdropper never gets a
 * 100 N sample, yet its reader works (it gets the unauthenticated writer's 9999 N: to the two
 * non-secure participants TieRodCommand is a plain topic) and it gets ServiceStatus.
 *
 * Also checks the profile selection (dds/profile.h): "net-secure" picks cyclonedds-net-secure.xml
 * and fails naming EPSIL_SECURITY_DIR / EPSIL_SECURITY_IDENTITY / the missing certificate; every
 * role gets its CYCLONEDDS_URI from epsil_profile_apply, as the services do.
 *
 * Usage: test_security --script scripts/make-security.sh --deploy deploy [--domain 71]
 *        [--seconds 8] [--keep]   (--keep leaves the temporary key directory in place) */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <dds/dds.h>

#include "core/error.h"
#include "dds/profile.h"
#include "epsil_control.h"
#include "epsil_health.h"
#include "epsil_vehicle.h"

#define FORCE_OK_N 100.0
#define FORCE_ROGUE_N 9999.0

enum role { R_CONTROLLER, R_SHAPER, R_UNAUTH, R_UNPERMITTED, R_FORGED, R_EAVESDROP, R_COUNT };
static const char *role_name[R_COUNT] = { "controller", "shaper", "unauth", "unpermitted", "forged", "eavesdrop" };

typedef struct result {
    int ok;                     /* 1: the role ran (participant created) */
    int32_t pp_rc;              /* dds_create_participant return (< 0: error) */
    int32_t writer_rc;          /* TieRodCommand writer: handle or DDS error */
    uint32_t written;           /* samples written */
    uint32_t pub_matched;       /* readers the TieRodCommand writer ever matched */
    uint32_t sub_matched;       /* writers the TieRodCommand reader ever matched */
    uint32_t recv_ok;           /* TieRodCommand samples with 100 N */
    uint32_t recv_rogue;        /* TieRodCommand samples with 9999 N */
    uint32_t recv_other;        /* anything else on TieRodCommand */
    uint32_t recv_runcontrol;   /* RunControl samples */
    uint32_t recv_status;       /* ServiceStatus samples */
    int32_t rc_writer_rc;       /* RunControl writer of the unauth role */
} result;

typedef struct opts {
    const char *script;
    const char *deploy;
    int domain;
    double seconds;
    int keep;
} opts;

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void sleep_ns(int64_t ns)
{
    struct timespec ts = { .tv_sec = ns / 1000000000LL, .tv_nsec = ns % 1000000000LL };
    while (clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, &ts) == EINTR) {
    }
}

static dds_qos_t *test_qos(void)
{
    /* the same QoS on every side, so that only security can keep a rogue writer out */
    dds_qos_t *q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 64);
    return q;
}

/* Environment of one role, through the services' own profile selection (dds/profile.h sets
 * CYCLONEDDS_URI); called in the child before its first DDS call. */
static int role_env(enum role r, const char *secdir, const char *forgeddir)
{
    const int secure = r == R_CONTROLLER || r == R_SHAPER || r == R_UNPERMITTED || r == R_FORGED;
    if (secure) {
        const char *id = r == R_CONTROLLER ? "controller" : r == R_UNPERMITTED ? "monitor" : "shaper";
        setenv("EPSIL_SECURITY_DIR", r == R_FORGED ? forgeddir : secdir, 1);
        setenv("EPSIL_SECURITY_IDENTITY", id, 1);
    } else {
        unsetenv("EPSIL_SECURITY_DIR");
        unsetenv("EPSIL_SECURITY_IDENTITY");
    }
    epsil_error err = { 0 };
    int rc = epsil_profile_apply(secure ? EPSIL_PROFILE_NET_SECURE : EPSIL_PROFILE_NET, &err);
    if (rc < 0)
        fprintf(stderr, "test_security: %s: %s\n", role_name[r], err.msg);
    return rc;
}

static void publish_loop(dds_entity_t w, dds_entity_t w_status, double force, double seconds, result *res)
{
    const int64_t period = 20000000; /* 50 Hz */
    const int64_t t_end = now_ns() + (int64_t)(seconds * 1e9);
    uint64_t seq = 0;
    int64_t next = now_ns();
    while (now_ns() < t_end) {
        if (w > 0) {
            epsil_TieRodCommand c = { .seq = seq, .t_source_ns = now_ns(), .force_left_N = force,
                                      .force_right_N = force };
            if (dds_write(w, &c) == DDS_RETCODE_OK)
                res->written++;
            dds_write_flush(w); /* (epsil_profile_apply batches: EPSIL_DDS_BATCH_XML) */
        }
        if (w_status > 0 && seq % 5 == 0) {
            epsil_ServiceStatus s = { .instance = 0, .seq = seq, .t_source_ns = now_ns() };
            snprintf(s.service, sizeof s.service, "test-shaper");
            dds_write(w_status, &s);
            dds_write_flush(w_status);
        }
        seq++;
        next += period;
        sleep_ns(next - now_ns() > 0 ? next - now_ns() : 0);
    }
    if (w > 0) {
        dds_publication_matched_status_t st;
        if (dds_get_publication_matched_status(w, &st) == DDS_RETCODE_OK)
            res->pub_matched = st.total_count;
    }
}

static void count_tierod(dds_entity_t rd, result *res)
{
    epsil_TieRodCommand buf[16];
    void *ptrs[16];
    dds_sample_info_t info[16];
    for (int i = 0; i < 16; i++)
        ptrs[i] = &buf[i];
    int n;
    while ((n = dds_take(rd, ptrs, info, 16, 16)) > 0) {
        for (int i = 0; i < n; i++) {
            if (!info[i].valid_data)
                continue;
            if (buf[i].force_left_N == FORCE_OK_N)
                res->recv_ok++;
            else if (buf[i].force_left_N == FORCE_ROGUE_N)
                res->recv_rogue++;
            else
                res->recv_other++;
        }
    }
}

static int count_valid(dds_entity_t rd, void *buf, size_t size)
{
    void *ptrs[8];
    dds_sample_info_t info[8];
    for (int i = 0; i < 8; i++)
        ptrs[i] = (char *)buf + (size_t)i * size;
    int total = 0, n;
    while ((n = dds_take(rd, ptrs, info, 8, 8)) > 0)
        for (int i = 0; i < n; i++)
            total += info[i].valid_data ? 1 : 0;
    return total;
}

static void read_loop(dds_entity_t rd, dds_entity_t rd_rc, dds_entity_t rd_status, double seconds, result *res)
{
    const int64_t t_end = now_ns() + (int64_t)(seconds * 1e9);
    epsil_RunControl rcbuf[8];
    epsil_ServiceStatus *stbuf = calloc(8, sizeof *stbuf);
    while (now_ns() < t_end) {
        if (rd > 0)
            count_tierod(rd, res);
        if (rd_rc > 0)
            res->recv_runcontrol += (uint32_t)count_valid(rd_rc, rcbuf, sizeof rcbuf[0]);
        if (rd_status > 0 && stbuf)
            res->recv_status += (uint32_t)count_valid(rd_status, stbuf, sizeof stbuf[0]);
        sleep_ns(5000000);
    }
    free(stbuf);
    if (rd > 0) {
        dds_subscription_matched_status_t st;
        if (dds_get_subscription_matched_status(rd, &st) == DDS_RETCODE_OK)
            res->sub_matched = st.total_count;
    }
}

static void run_role(enum role r, const opts *o, result *res)
{
    dds_entity_t pp = dds_create_participant((dds_domainid_t)o->domain, NULL, NULL);
    res->pp_rc = pp;
    if (pp < 0) {
        fprintf(stderr, "test_security: %s: dds_create_participant: %s (CYCLONEDDS_URI=%s)\n", role_name[r],
                dds_strretcode(pp), getenv("CYCLONEDDS_URI"));
        return;
    }
    res->ok = 1;
    dds_qos_t *q = test_qos();
    dds_entity_t tp = dds_create_topic(pp, &epsil_TieRodCommand_desc, "TieRodCommand", NULL, NULL);
    dds_entity_t tp_rc = dds_create_topic(pp, &epsil_RunControl_desc, "RunControl", NULL, NULL);
    dds_entity_t tp_st = dds_create_topic(pp, &epsil_ServiceStatus_desc, "ServiceStatus", NULL, NULL);
    /* the readers run a second longer than the writers, which start together with them */
    const double t_read = o->seconds + 1.0;
    switch (r) {
    case R_CONTROLLER: {
        dds_entity_t rd = dds_create_reader(pp, tp, q, NULL);
        dds_entity_t rd_rc = dds_create_reader(pp, tp_rc, q, NULL);
        if (rd < 0 || rd_rc < 0)
            fprintf(stderr, "test_security: controller: create reader: %s / %s\n", dds_strretcode(rd),
                    dds_strretcode(rd_rc));
        read_loop(rd, rd_rc, 0, t_read, res);
        break;
    }
    case R_SHAPER: {
        dds_entity_t w = dds_create_writer(pp, tp, q, NULL);
        dds_entity_t ws = dds_create_writer(pp, tp_st, q, NULL);
        res->writer_rc = w;
        if (w < 0 || ws < 0)
            fprintf(stderr, "test_security: shaper: create writer: %s / %s\n", dds_strretcode(w), dds_strretcode(ws));
        publish_loop(w, ws, FORCE_OK_N, o->seconds, res);
        break;
    }
    case R_UNAUTH: {
        dds_entity_t w = dds_create_writer(pp, tp, q, NULL);
        dds_entity_t wrc = dds_create_writer(pp, tp_rc, q, NULL);
        res->writer_rc = w;
        res->rc_writer_rc = wrc;
        if (wrc > 0) {
            epsil_RunControl stop = { .seq = 1, .t_source_ns = now_ns(), .command = 3 };
            dds_write(wrc, &stop);
            dds_write_flush(wrc);
        }
        publish_loop(w, 0, FORCE_ROGUE_N, o->seconds, res);
        if (wrc > 0) {
            epsil_RunControl stop = { .seq = 2, .t_source_ns = now_ns(), .command = 3 };
            dds_write(wrc, &stop);
            dds_write_flush(wrc);
        }
        break;
    }
    case R_UNPERMITTED:
    case R_FORGED: {
        dds_entity_t w = dds_create_writer(pp, tp, q, NULL);
        res->writer_rc = w;
        publish_loop(w, 0, FORCE_ROGUE_N, o->seconds, res);
        break;
    }
    case R_EAVESDROP: {
        dds_entity_t rd = dds_create_reader(pp, tp, q, NULL);
        dds_entity_t rs = dds_create_reader(pp, tp_st, q, NULL);
        read_loop(rd, 0, rs, t_read, res);
        break;
    }
    default:
        break;
    }
    sleep_ns(300000000); /* let the reliable protocol drain before the participant goes */
    dds_delete_qos(q);
    dds_delete(pp);
}

static int run_cmd(const char *cmd)
{
    int rc = system(cmd);
    if (rc != 0)
        fprintf(stderr, "test_security: '%s' failed (status %d)\n", cmd, rc);
    return rc;
}

static int check(int cond, const char *what, int *fails)
{
    printf("  [%s] %s\n", cond ? "ok" : "FAIL", what);
    if (!cond)
        (*fails)++;
    return cond;
}

/* Profile selection: net-secure without its variables or files fails naming the cause. */
static void check_profile_errors(const char *secdir, int *fails)
{
    epsil_profile p = EPSIL_PROFILE_SHM;
    epsil_error err = { 0 };
    char uri[8192];
    check(epsil_profile_parse("net-secure", &p, &err) == 0 && p == EPSIL_PROFILE_NET_SECURE &&
              strcmp(epsil_profile_name(p), "net-secure") == 0, "profile: 'net-secure' parses and names itself", fails);
    unsetenv("EPSIL_SECURITY_DIR");
    unsetenv("EPSIL_SECURITY_IDENTITY");
    err = (epsil_error){ 0 };
    int rc = epsil_profile_uri(EPSIL_PROFILE_NET_SECURE, uri, sizeof uri, &err);
    check(rc == -EINVAL && strstr(err.msg, "EPSIL_SECURITY_DIR"), "profile: net-secure without EPSIL_SECURITY_DIR "
          "fails naming it", fails);
    setenv("EPSIL_SECURITY_DIR", secdir, 1);
    err = (epsil_error){ 0 };
    rc = epsil_profile_uri(EPSIL_PROFILE_NET_SECURE, uri, sizeof uri, &err);
    check(rc == -EINVAL && strstr(err.msg, "EPSIL_SECURITY_IDENTITY"), "profile: net-secure without "
          "EPSIL_SECURITY_IDENTITY fails naming it", fails);
    setenv("EPSIL_SECURITY_IDENTITY", "nobody", 1);
    err = (epsil_error){ 0 };
    rc = epsil_profile_uri(EPSIL_PROFILE_NET_SECURE, uri, sizeof uri, &err);
    check(rc == -ENOENT && strstr(err.msg, "nobody/identity.pem"), "profile: unknown identity fails naming the "
          "missing certificate", fails);
    setenv("EPSIL_SECURITY_IDENTITY", "shaper", 1);
    err = (epsil_error){ 0 };
    rc = epsil_profile_uri(EPSIL_PROFILE_NET_SECURE, uri, sizeof uri, &err);
    check(rc == 0 && strstr(uri, "cyclonedds-net-secure.xml"), "profile: net-secure picks cyclonedds-net-secure.xml",
          fails);
    unsetenv("EPSIL_SECURITY_DIR");
    unsetenv("EPSIL_SECURITY_IDENTITY");
}

int main(int argc, char **argv)
{
    opts o = { .script = NULL, .deploy = NULL, .domain = 71, .seconds = 8.0, .keep = 0 };
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--script") == 0 && i + 1 < argc)
            o.script = argv[++i];
        else if (strcmp(argv[i], "--deploy") == 0 && i + 1 < argc)
            o.deploy = argv[++i];
        else if (strcmp(argv[i], "--domain") == 0 && i + 1 < argc)
            o.domain = atoi(argv[++i]);
        else if (strcmp(argv[i], "--seconds") == 0 && i + 1 < argc)
            o.seconds = atof(argv[++i]);
        else if (strcmp(argv[i], "--keep") == 0)
            o.keep = 1;
        else {
            fprintf(stderr, "usage: test_security --script make-security.sh --deploy DIR [--domain N] "
                            "[--seconds S] [--keep]\n");
            return 2;
        }
    }
    if (!o.script || !o.deploy) {
        fprintf(stderr, "test_security: --script and --deploy are required\n");
        return 2;
    }

    char tmp[] = "/tmp/epsil-security-XXXXXX";
    if (!mkdtemp(tmp)) {
        perror("test_security: mkdtemp");
        return 1;
    }
    char secdir[256], forgeddir[256], cmd[2048];
    snprintf(secdir, sizeof secdir, "%s/bench", tmp);
    snprintf(forgeddir, sizeof forgeddir, "%s/forged", tmp);
    snprintf(cmd, sizeof cmd, "bash '%s' '%s' shaper controller monitor >/dev/null && bash '%s' '%s' shaper >/dev/null",
             o.script, secdir, o.script, forgeddir);
    if (run_cmd(cmd) != 0)
        return 1;
    printf("test_security: keys in %s, domain %d, writers %.1f s\n", tmp, o.domain, o.seconds);
    int fails = 0;
    setenv("EPSIL_DEPLOY_DIR", o.deploy, 1);
    unsetenv("EPSIL_DDS_CONFIG");
    check_profile_errors(secdir, &fails);
    fflush(stdout);

    int fds[R_COUNT][2];
    pid_t pids[R_COUNT];
    for (int r = 0; r < R_COUNT; r++) {
        if (pipe(fds[r]) != 0) {
            perror("pipe");
            return 1;
        }
        pids[r] = fork();
        if (pids[r] < 0) {
            perror("fork");
            return 1;
        }
        if (pids[r] == 0) {
            close(fds[r][0]);
            result res;
            memset(&res, 0, sizeof res);
            if (role_env((enum role)r, secdir, forgeddir) == 0)
                run_role((enum role)r, &o, &res);
            ssize_t wn = write(fds[r][1], &res, sizeof res);
            _exit(wn == (ssize_t)sizeof res ? 0 : 1);
        }
        close(fds[r][1]);
    }
    result res[R_COUNT];
    memset(res, 0, sizeof res);
    for (int r = 0; r < R_COUNT; r++) {
        ssize_t n = read(fds[r][0], &res[r], sizeof res[r]);
        if (n != (ssize_t)sizeof res[r])
            fprintf(stderr, "test_security: role %s gave no result\n", role_name[r]);
        close(fds[r][0]);
        int st;
        waitpid(pids[r], &st, 0);
        if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
            fprintf(stderr, "test_security: role %s ended with status %d\n", role_name[r], st);
    }

    for (int r = 0; r < R_COUNT; r++)
        printf("  %-11s participant %s, writer %s, written %u, pub_matched %u, sub_matched %u, recv 100N %u, "
               "recv 9999N %u, recv other %u, RunControl %u, ServiceStatus %u\n",
               role_name[r], res[r].pp_rc > 0 ? "ok" : dds_strretcode(res[r].pp_rc),
               res[r].writer_rc > 0 ? "ok" : res[r].writer_rc == 0 ? "-" : dds_strretcode(res[r].writer_rc),
               res[r].written, res[r].pub_matched, res[r].sub_matched, res[r].recv_ok, res[r].recv_rogue,
               res[r].recv_other, res[r].recv_runcontrol, res[r].recv_status);

    const result *c = &res[R_CONTROLLER], *s = &res[R_SHAPER], *u = &res[R_UNAUTH], *p = &res[R_UNPERMITTED],
                 *f = &res[R_FORGED], *e = &res[R_EAVESDROP];
    for (int r = 0; r < R_COUNT; r++) {
        char what[96];
        snprintf(what, sizeof what, "%s: participant created", role_name[r]);
        check(res[r].ok, what, &fails);
    }
    check(s->writer_rc > 0 && s->written > 0, "shaper (permitted) created its TieRodCommand writer and wrote", &fails);
    check(s->pub_matched >= 1, "shaper's writer matched the controller", &fails);
    check(c->recv_ok > 0, "controller received the permitted 100 N samples", &fails);
    check(c->recv_rogue == 0 && c->recv_other == 0, "controller received no 9999 N (nor any other) sample", &fails);
    check(c->sub_matched == 1, "controller's reader matched exactly one writer (the shaper)", &fails);
    check(c->recv_runcontrol == 0, "controller received no RunControl from the unauthenticated writer", &fails);
    /* the two non-secure participants see each other: to them TieRodCommand is a plain topic */
    check(u->writer_rc > 0 && u->pub_matched <= 1,
          "unauthenticated: writer created locally (no security there), matched no secure reader", &fails);
    check(p->writer_rc < 0, "unpermitted (valid certificate, no publish grant): writer creation refused", &fails);
    check(p->written == 0 || p->pub_matched == 0, "unpermitted: nothing written to a matched reader", &fails);
    check(f->pub_matched == 0, "forged CA: writer never matched a reader", &fails);
    check(e->recv_ok == 0 && e->recv_other == 0 && e->sub_matched <= 1,
          "non-secure eavesdropper never discovered nor received the shaper's TieRodCommand", &fails);
    check(e->recv_rogue > 0, "non-secure eavesdropper's reader works: it got the unauthenticated 9999 N", &fails);
    check(e->recv_status > 0, "non-secure eavesdropper received the open topic ServiceStatus", &fails);
    printf("test_security: controller got %u permitted samples of %u written, %u rogue "
           "(unauth wrote %u, unpermitted writer %s, forged wrote %u): %s\n",
           c->recv_ok, s->written, c->recv_rogue, u->written,
           p->writer_rc > 0 ? "created" : dds_strretcode(p->writer_rc), f->written, fails ? "FAIL" : "PASS");

    if (!o.keep) {
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmp);
        if (system(cmd) != 0)
            fprintf(stderr, "test_security: could not remove %s\n", tmp);
    }
    return fails ? 1 : 0;
}
