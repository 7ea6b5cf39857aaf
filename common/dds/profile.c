#include "dds/profile.h"

#include "core/log.h"

#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

/* iceoryx 2.x RouDi listens on a unix datagram socket of this name. */
#define EPSIL_ROUDI_SOCKET "/tmp/roudi"

int epsil_profile_parse(const char *name, epsil_profile *ret, epsil_error *err)
{
    if (name && strcmp(name, "shm") == 0) {
        *ret = EPSIL_PROFILE_SHM;
        return 0;
    }
    if (name && strcmp(name, "net") == 0) {
        *ret = EPSIL_PROFILE_NET;
        return 0;
    }
    if (name && strcmp(name, "net-secure") == 0) {
        *ret = EPSIL_PROFILE_NET_SECURE;
        return 0;
    }
    return epsil_fail(err, -EINVAL, "unknown DDS profile '%s' (expected shm, net or net-secure)",
                      name ? name : "(null)");
}

const char *epsil_profile_name(epsil_profile p)
{
    return p == EPSIL_PROFILE_SHM ? "shm" : p == EPSIL_PROFILE_NET_SECURE ? "net-secure" : "net";
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

int epsil_deploy_dir(char *out, size_t outlen, epsil_error *err)
{
    const char *env = getenv("EPSIL_DEPLOY_DIR");
    const char *cands[3] = { env, EPSIL_SOURCE_ROOT "/deploy", "/usr/local/share/epsil" };
    for (size_t i = 0; i < 3; i++) {
        if (!cands[i] || !cands[i][0])
            continue;
        char probe[4096];
        snprintf(probe, sizeof probe, "%s/cyclonedds-net.xml", cands[i]);
        if (is_file(probe)) {
            snprintf(out, outlen, "%s", cands[i]);
            return 0;
        }
    }
    return epsil_fail(err, -ENOENT, "no deploy directory with cyclonedds-net.xml (tried $EPSIL_DEPLOY_DIR=%s, %s/deploy, "
                      "/usr/local/share/epsil)", env ? env : "", EPSIL_SOURCE_ROOT);
}

/* net-secure: the variables cyclonedds-net-secure.xml expands, and the files it names. */
static int check_security_env(epsil_error *err)
{
    const char *dir = getenv("EPSIL_SECURITY_DIR");
    const char *id = getenv("EPSIL_SECURITY_IDENTITY");
    if (!dir || !dir[0])
        return epsil_fail(err, -EINVAL, "profile net-secure: EPSIL_SECURITY_DIR is not set (the directory made by "
                          "scripts/make-security.sh DIR)");
    if (!id || !id[0])
        return epsil_fail(err, -EINVAL, "profile net-secure: EPSIL_SECURITY_IDENTITY is not set (controller, rig-sim, "
                          "shaper, vehicle-gateway, rack-fusion, recorder, tooling or monitor)");
    static const char *const files[] = { "ca.pem", "governance.p7s", "identity.pem", "identity.key", "permissions.p7s" };
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        char path[4096];
        if (i < 2)
            snprintf(path, sizeof path, "%s/%s", dir, files[i]);
        else
            snprintf(path, sizeof path, "%s/%s/%s", dir, id, files[i]);
        if (!is_file(path))
            return epsil_fail(err, -ENOENT, "profile net-secure: %s: no such file (EPSIL_SECURITY_DIR=%s, "
                              "EPSIL_SECURITY_IDENTITY=%s; run scripts/make-security.sh %s %s)", path, dir, id, dir, id);
    }
    return 0;
}

int epsil_profile_uri(epsil_profile p, char *out, size_t outlen, epsil_error *err)
{
    const char *env = getenv("EPSIL_DDS_CONFIG");
    if (env && env[0]) {
        if (!is_file(env))
            return epsil_fail(err, -ENOENT, "EPSIL_DDS_CONFIG=%s: no such file", env);
        snprintf(out, outlen, "file://%s", env);
        return 0;
    }
    if (p == EPSIL_PROFILE_NET_SECURE) {
        int rc = check_security_env(err);
        if (rc < 0)
            return rc;
    }
    char dir[4096];
    int rc = epsil_deploy_dir(dir, sizeof dir, err);
    if (rc < 0)
        return rc;
    char base[4352], local[4352];
    snprintf(base, sizeof base, "%s/cyclonedds-%s.xml", dir, epsil_profile_name(p));
    snprintf(local, sizeof local, "%s/cyclonedds-%s.local.xml", dir, epsil_profile_name(p));
    if (!is_file(base))
        return epsil_fail(err, -ENOENT, "%s: no such file (profile %s)", base, epsil_profile_name(p));
    int n = is_file(local) ? snprintf(out, outlen, "file://%s,file://%s", base, local)
                           : snprintf(out, outlen, "file://%s", base);
    if (n < 0 || (size_t)n >= outlen)
        return epsil_fail(err, -ENAMETOOLONG, "Cyclone config path too long: %s", base);
    return 0;
}

static int apply_with(epsil_profile p, const char *extra_xml, epsil_error *err)
{
    char uri[8192];
    int rc = epsil_profile_uri(p, uri, sizeof uri, err);
    if (rc < 0)
        return rc;
    /* epsil's own participants batch (dds/endpoint.h, epsil_write_later): every epsil write
     * flushes, so only the writes a service defers wait, and only until its epsil_flush */
    size_t n = strlen(uri);
    int m = snprintf(uri + n, sizeof uri - n, ",%s%s%s", EPSIL_DDS_BATCH_XML, extra_xml ? "," : "",
                     extra_xml ? extra_xml : "");
    if (m < 0 || (size_t)m >= sizeof uri - n)
        return epsil_fail(err, -ENAMETOOLONG, "Cyclone config URI too long: %s", uri);
    if (setenv("CYCLONEDDS_URI", uri, 1) != 0)
        return epsil_fail(err, -errno, "setenv CYCLONEDDS_URI: %s", strerror(errno));
    return 0;
}

int epsil_profile_apply(epsil_profile p, epsil_error *err)
{
    return apply_with(p, NULL, err);
}

int epsil_dds_ros2_names(void)
{
    const char *v = getenv(EPSIL_DDS_ROS2_NAMES_ENV);
    return v && strcmp(v, "1") == 0;
}

int epsil_dds_naming_apply(int ros2_names, epsil_error *err)
{
    if (ros2_names && setenv(EPSIL_DDS_ROS2_NAMES_ENV, "1", 1) != 0)
        return epsil_fail(err, -errno, "setenv %s: %s", EPSIL_DDS_ROS2_NAMES_ENV, strerror(errno));
    return 0;
}

static int put_name(char *out, size_t outlen, int n)
{
    if (n < 0 || (size_t)n >= outlen) {
        if (outlen)
            out[0] = 0;
        return -ENAMETOOLONG;
    }
    return 0;
}

int epsil_ros2_topic_name(const char *name, char *out, size_t outlen)
{
    return put_name(out, outlen, snprintf(out, outlen, "rt/%s", name));
}

int epsil_ros2_type_name(const char *type_name, char *out, size_t outlen)
{
    /* "a::b::T": module path "a::b", last component "T"; no module: the type alone */
    const char *last = type_name;
    for (const char *c = type_name; (c = strstr(c, "::")) != NULL; c += 2)
        last = c + 2;
    int mod = (int)(last - type_name); /* includes the trailing "::" */
    return put_name(out, outlen, snprintf(out, outlen, "%.*smsg::dds_::%s_", mod, type_name, last));
}

int epsil_roudi_running(void)
{
    int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return 0;
    struct sockaddr_un sa = { .sun_family = AF_UNIX };
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", EPSIL_ROUDI_SOCKET);
    /* connect on a datagram socket fails with ECONNREFUSED if the file is a stale leftover */
    int ok = connect(fd, (struct sockaddr *)&sa, sizeof sa) == 0;
    close(fd);
    return ok && access("/dev/shm/iceoryx_mgmt", F_OK) == 0;
}

/* Warns once if the participant is not created within EPSIL_ROUDI_ANSWER_MS. A RouDi that
 * stopped taking registrations after it removed a SIGKILLed client is a known iceoryx 2.0
 * deadlock (eclipse-iceoryx/iceoryx #1546, #1711: its clean-up waits on a lock in shared memory
 * that the killed publisher held), and only a restart of RouDi and its clients ends it. */
#define EPSIL_ROUDI_ANSWER_MS 5000
static void *registration_watch(void *arg)
{
    struct pollfd pf = { .fd = *(const int *)arg, .events = POLLIN };
    int r;
    while ((r = poll(&pf, 1, EPSIL_ROUDI_ANSWER_MS)) < 0 && errno == EINTR) {
    }
    if (r == 0)
        epsil_warn("dds", "profile shm: RouDi has not taken this process's registration in %d s (iceoryx "
                   "keeps trying for 60 s). If a shm service was killed, RouDi may be stuck removing it "
                   "(iceoryx #1546): restart iox-roudi and every shm service on this host (docs/faults.md)",
                   EPSIL_ROUDI_ANSWER_MS / 1000);
    return NULL;
}

dds_entity_t epsil_participant_create(epsil_profile p, int domain, epsil_error *err)
{
    return epsil_participant_create_xml(p, domain, NULL, err);
}

dds_entity_t epsil_participant_create_xml(epsil_profile p, int domain, const char *extra_xml, epsil_error *err)
{
    if (domain < 0 || domain > 232)
        return epsil_fail(err, -EINVAL, "DDS domain %d out of range 0..232", domain);
    int rc = apply_with(p, extra_xml, err);
    if (rc < 0)
        return rc;
    if (p == EPSIL_PROFILE_SHM && !epsil_roudi_running())
        return epsil_fail(err, -EHOSTDOWN, "profile shm: iceoryx RouDi is not running (no %s socket or "
                          "/dev/shm/iceoryx_mgmt); start iox-roudi first (epsil up does) or use --profile net",
                          EPSIL_ROUDI_SOCKET);
    /* under shm the first participant of a process registers with RouDi, and iceoryx keeps
     * trying for 60 s without a word when RouDi does not answer */
    int watch = p == EPSIL_PROFILE_SHM ? eventfd(0, EFD_CLOEXEC) : -1;
    pthread_t watcher;
    if (watch >= 0 && pthread_create(&watcher, NULL, registration_watch, &watch) != 0) {
        close(watch);
        watch = -1;
    }
    dds_entity_t pp = dds_create_participant((dds_domainid_t)domain, NULL, NULL);
    if (watch >= 0) {
        uint64_t one = 1;
        ssize_t w = write(watch, &one, sizeof one); /* (fails only on a counter overflow) */
        (void)w;
        pthread_join(watcher, NULL);
        close(watch);
    }
    if (pp < 0)
        return epsil_fail(err, -EIO, "dds_create_participant(domain %d, %s): %s (CYCLONEDDS_URI=%s)", domain,
                          epsil_profile_name(p), dds_strretcode(pp), getenv("CYCLONEDDS_URI"));
    return pp;
}
