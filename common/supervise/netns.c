#include "supervise/netns.h"

#include <arpa/inet.h>
#include <dirent.h>
#include <libgen.h>
#include <limits.h>
#include <poll.h>
#include <errno.h>
#include <fcntl.h>
#include <ini.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "supervise/spawn.h"

#define IP_BIN "/usr/sbin/ip"
#define TC_BIN "/usr/sbin/tc"
#define NETNS_DIR "/run/netns"

static int netdelay_off(epsil_host *x, epsil_error *err);

const char *const epsil_hosts_services[] = {
    "rig-sim", "rack-fusion", "vehicle-gateway", "shaper", "actuator-controller-left", "actuator-controller-right",
    "recorder", "monitor", NULL,
};
/* the first six must be placed somewhere */
#define N_REQUIRED 6

/* ---- hosts file ---------------------------------------------------------------------------- */

struct hosts_ctx {
    epsil_hosts *h;
    FILE *f;
    int line, header_line;
    epsil_error *err;
    int failed;
    int seen_subnet, seen_multicast;
    int cur;             /* host index of the current section, -1 for [network] */
    int cur_addr, cur_svc;
};

static char *counting_reader(char *str, int num, void *stream)
{
    struct hosts_ctx *c = stream;
    char *r = fgets(str, num, c->f);
    if (r) {
        c->line++;
        const char *q = r;
        while (*q == ' ' || *q == '\t')
            q++;
        if (*q == '[')
            c->header_line = c->line;
    }
    return r;
}

static int valid_host_name(const char *s)
{
    size_t n = strlen(s);
    if (n == 0 || n > 10)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (!((s[i] >= 'a' && s[i] <= 'z') || (s[i] >= '0' && s[i] <= '9') || (s[i] == '-' && i > 0)))
            return 0;
    return 1;
}

static int fail_at(struct hosts_ctx *c, int line, int code, const char *fmt, const char *a, const char *b)
{
    char msg[300];
    snprintf(msg, sizeof msg, fmt, a, b);
    epsil_fail(c->err, code, "%s:%d: %s", c->h->path, line, msg);
    c->failed = 1;
    return 0;
}

static int parse_bool(const char *v, int *out)
{
    if (!strcmp(v, "true") || !strcmp(v, "yes") || !strcmp(v, "on") || !strcmp(v, "1"))
        *out = 1;
    else if (!strcmp(v, "false") || !strcmp(v, "no") || !strcmp(v, "off") || !strcmp(v, "0"))
        *out = 0;
    else
        return -1;
    return 0;
}

static int parse_ipv4(const char *s, unsigned *out)
{
    struct in_addr a;
    if (inet_pton(AF_INET, s, &a) != 1)
        return -1;
    *out = ntohl(a.s_addr);
    return 0;
}

static int on_section(struct hosts_ctx *c, const char *section)
{
    epsil_hosts *h = c->h;
    if (strcmp(section, "network") == 0) {
        c->cur = -1;
        return 1;
    }
    if (strncmp(section, "host ", 5) != 0)
        return fail_at(c, c->header_line, -ENOENT, "unknown section [%s] (expected [network] or [host NAME])%s",
                       section, "");
    const char *name = section + 5;
    while (*name == ' ')
        name++;
    if (!valid_host_name(name))
        return fail_at(c, c->header_line, -EINVAL,
                       "host name '%s': expected 1-10 characters a-z, 0-9, '-'%s", name, "");
    for (int i = 0; i < h->n; i++)
        if (strcmp(h->host[i].name, name) == 0)
            return fail_at(c, c->header_line, -EINVAL, "host '%s' given twice%s", name, "");
    if (h->n >= EPSIL_HOSTS_MAX)
        return fail_at(c, c->header_line, -ENOSPC, "more than %s hosts%s", "8", "");
    epsil_host *x = &h->host[h->n];
    memset(x, 0, sizeof *x);
    snprintf(x->name, sizeof x->name, "%s", name);
    x->line = c->header_line;
    c->cur = h->n++;
    c->cur_addr = c->cur_svc = 0;
    return 1;
}

static int add_services(struct hosts_ctx *c, epsil_host *x, const char *value)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", value);
    char *save = NULL;
    for (char *tok = strtok_r(buf, ", \t", &save); tok; tok = strtok_r(NULL, ", \t", &save)) {
        int known = 0;
        for (int k = 0; epsil_hosts_services[k]; k++)
            if (strcmp(tok, epsil_hosts_services[k]) == 0)
                known = 1;
        if (!known)
            return fail_at(c, c->line, -ENOENT,
                           "unknown service '%s' (expected rig-sim, rack-fusion, vehicle-gateway, shaper, "
                           "actuator-controller-left, actuator-controller-right, recorder, monitor)%s",
                           tok, "");
        for (int i = 0; i < c->h->n; i++)
            for (int j = 0; j < c->h->host[i].n_services; j++)
                if (strcmp(c->h->host[i].services[j], tok) == 0)
                    return fail_at(c, c->line, -EINVAL, "service '%s' already placed on host '%s'", tok,
                                   c->h->host[i].name);
        if (x->n_services >= EPSIL_HOSTS_MAX_SERVICES)
            return fail_at(c, c->line, -ENOSPC, "too many services on host '%s'%s", x->name, "");
        snprintf(x->services[x->n_services++], sizeof x->services[0], "%s", tok);
    }
    return 1;
}

static int on_key(void *user, const char *section, const char *name, const char *value)
{
    struct hosts_ctx *c = user;
    if (c->failed)
        return 0;
    epsil_hosts *h = c->h;
    /* a new section: inih gives no header callback in every build, so detect it by line */
    int new_section = 0;
    if (c->cur == -2)
        new_section = 1;
    else if (c->cur == -1)
        new_section = strcmp(section, "network") != 0;
    else
        new_section = strncmp(section, "host ", 5) != 0 || strcmp(section + 5, h->host[c->cur].name) != 0;
    if (new_section && !on_section(c, section))
        return 0;
    if (!name)
        return 1;
    if (!value)
        value = "";
    if (c->cur == -1) {
        if (strcmp(name, "subnet") == 0) {
            char buf[32];
            snprintf(buf, sizeof buf, "%s", value);
            char *slash = strchr(buf, '/');
            unsigned a;
            if (!slash || strcmp(slash, "/24") != 0)
                return fail_at(c, c->line, -EINVAL, "subnet '%s': expected a private /24 such as 10.203.0.0/24%s",
                               value, "");
            *slash = 0;
            if (parse_ipv4(buf, &a) < 0 || (a & 0xffu) != 0)
                return fail_at(c, c->line, -EINVAL, "subnet '%s': expected a.b.c.0/24%s", value, "");
            int priv = (a >> 24) == 10 || ((a >> 24) == 192 && ((a >> 16) & 0xff) == 168) ||
                       ((a >> 24) == 172 && ((a >> 16) & 0xf0) == 16);
            if (!priv)
                return fail_at(c, c->line, -EINVAL, "subnet '%s' is not private (10/8, 172.16/12, 192.168/16)%s",
                               value, "");
            h->subnet_addr = a;
            snprintf(h->subnet, sizeof h->subnet, "%s", value);
            c->seen_subnet = 1;
        } else if (strcmp(name, "multicast") == 0) {
            if (parse_bool(value, &h->multicast) < 0)
                return fail_at(c, c->line, -EINVAL, "multicast '%s': expected true or false%s", value, "");
            c->seen_multicast = 1;
        } else
            return fail_at(c, c->line, -ENOENT, "unknown key '%s' in [network] (expected subnet, multicast)%s", name,
                           "");
        return 1;
    }
    epsil_host *x = &h->host[c->cur];
    if (strcmp(name, "address") == 0) {
        if (c->cur_addr)
            return fail_at(c, c->line, -EINVAL, "address of host '%s' given twice%s", x->name, "");
        unsigned a;
        if (parse_ipv4(value, &a) < 0)
            return fail_at(c, c->line, -EINVAL, "address '%s': expected dotted IPv4%s", value, "");
        snprintf(x->address, sizeof x->address, "%s", value);
        c->cur_addr = 1;
    } else if (strcmp(name, "services") == 0) {
        return add_services(c, x, value);
    } else
        return fail_at(c, c->line, -ENOENT, "unknown key '%s' in [host %s] (expected address, services)", name,
                       x->name);
    return 1;
}

int epsil_hosts_load(const char *path, epsil_hosts *h, epsil_error *err)
{
    memset(h, 0, sizeof *h);
    snprintf(h->path, sizeof h->path, "%s", path);
    struct hosts_ctx c = { .h = h, .err = err, .cur = -2 };
    c.f = fopen(path, "r");
    if (!c.f)
        return epsil_fail(err, -errno, "%s: cannot open hosts file: %s", path, strerror(errno));
    int rc = ini_parse_stream(counting_reader, &c, on_key, &c);
    fclose(c.f);
    if (c.failed)
        return err ? err->code : -EINVAL;
    if (rc > 0)
        return epsil_fail(err, -EINVAL, "%s:%d: syntax error (expected [section] or key = value)", path, rc);
    if (rc < 0)
        return epsil_fail(err, -EIO, "%s: cannot read", path);
    if (!c.seen_subnet)
        return epsil_fail(err, -EINVAL, "%s: [network] subnet = a.b.c.0/24 is required", path);
    if (h->n == 0)
        return epsil_fail(err, -EINVAL, "%s: no [host NAME] section", path);
    for (int i = 0; i < h->n; i++) {
        epsil_host *x = &h->host[i];
        unsigned a;
        if (!x->address[0] || parse_ipv4(x->address, &a) < 0)
            return epsil_fail(err, -EINVAL, "%s:%d: host '%s' has no address", path, x->line, x->name);
        if ((a & 0xffffff00u) != h->subnet_addr || (a & 0xffu) == 0 || (a & 0xffu) == 255)
            return epsil_fail(err, -EINVAL, "%s:%d: host '%s' address %s is not a host address of %s", path, x->line,
                              x->name, x->address, h->subnet);
        for (int j = 0; j < i; j++)
            if (strcmp(h->host[j].address, x->address) == 0)
                return epsil_fail(err, -EINVAL, "%s:%d: host '%s' has the address of host '%s' (%s)", path, x->line,
                                  x->name, h->host[j].name, x->address);
    }
    for (int k = 0; k < N_REQUIRED; k++)
        if (epsil_hosts_find(h, epsil_hosts_services[k]) < 0)
            return epsil_fail(err, -EINVAL, "%s: service '%s' is placed on no host", path, epsil_hosts_services[k]);
    return 0;
}

int epsil_hosts_find(const epsil_hosts *h, const char *service)
{
    for (int i = 0; i < h->n; i++)
        for (int j = 0; j < h->host[i].n_services; j++)
            if (strcmp(h->host[i].services[j], service) == 0)
                return i;
    return -1;
}

/* ---- ip / tc ------------------------------------------------------------------------------- */

int epsil_netns_exec(char *const argv[], int verbose, epsil_error *err)
{
    pid_t pid = fork();
    if (pid < 0)
        return epsil_fail(err, -errno, "fork: %s", strerror(errno));
    if (pid == 0) {
        sigset_t none;
        sigemptyset(&none);
        sigprocmask(SIG_SETMASK, &none, NULL);
        if (!verbose) {
            int nul = open("/dev/null", O_WRONLY);
            if (nul >= 0) {
                dup2(nul, 1);
                dup2(nul, 2);
            }
        }
        execv(argv[0], argv);
        _exit(127);
    }
    int st;
    while (waitpid(pid, &st, 0) < 0)
        if (errno != EINTR)
            return epsil_fail(err, -errno, "waitpid: %s", strerror(errno));
    if (WIFEXITED(st) && WEXITSTATUS(st) == 0)
        return 0;
    char cmd[400] = "";
    size_t n = 0;
    for (int i = 0; argv[i] && n < sizeof cmd - 2; i++)
        n += (size_t)snprintf(cmd + n, sizeof cmd - n, "%s%s", i ? " " : "", argv[i]);
    return epsil_fail(err, -EIO, "'%s' failed (%s %d)", cmd, WIFEXITED(st) ? "status" : "signal",
                      WIFEXITED(st) ? WEXITSTATUS(st) : WTERMSIG(st));
}

#define RUN(err, ...)                                                                                          \
    do {                                                                                                       \
        char *const av_[] = { __VA_ARGS__, NULL };                                                             \
        int r_ = epsil_netns_exec(av_, 0, err);                                                                \
        if (r_ < 0)                                                                                            \
            return r_;                                                                                         \
    } while (0)

static int netns_add(const char *ns, epsil_error *err)
{
    RUN(err, IP_BIN, "netns", "add", (char *)ns);
    RUN(err, IP_BIN, "-n", (char *)ns, "link", "set", "lo", "up");
    return 0;
}

static int create(epsil_hosts *h, const char *tag, epsil_error *err)
{
    snprintf(h->bridge_ns, sizeof h->bridge_ns, "%s%s-br", EPSIL_NETNS_PREFIX, tag);
    h->up = 1;
    int rc = netns_add(h->bridge_ns, err);
    if (rc < 0)
        return rc;
    char *br = h->bridge_ns;
    RUN(err, IP_BIN, "-n", br, "link", "add", "br0", "type", "bridge");
    RUN(err, IP_BIN, "-n", br, "link", "set", "br0", "up");
    /* nothing filters in the bridge's namespace, but with br_netfilter built in (this kernel)
     * every bridged frame still took the IP hooks' detour (br_nf_pre_routing and on: 1.5 % of
     * the two CPUs in a three-host run, perf). Per namespace since Linux 5.3; where the files
     * are absent (no br_netfilter) there is nothing to turn off */
    RUN(err, IP_BIN, "netns", "exec", br, "/bin/sh", "-c",
        "for f in /proc/sys/net/bridge/bridge-nf-call-*; do [ -w \"$f\" ] && echo 0 > \"$f\"; done; true");
    for (int i = 0; i < h->n; i++) {
        epsil_host *x = &h->host[i];
        char nsbuf[sizeof x->ns]; /* via a local: gcc -O0 -Wrestrict cannot tell tag from h */
        snprintf(nsbuf, sizeof nsbuf, "%s%s-%s", EPSIL_NETNS_PREFIX, tag, x->name);
        memcpy(x->ns, nsbuf, sizeof nsbuf);
        if ((rc = netns_add(x->ns, err)) < 0)
            return rc;
        char port[16], cidr[24];
        snprintf(port, sizeof port, "v-%s", x->name);
        snprintf(cidr, sizeof cidr, "%s/24", x->address);
        RUN(err, IP_BIN, "-n", br, "link", "add", port, "type", "veth", "peer", "name", EPSIL_NETNS_IFACE, "netns",
            x->ns);
        RUN(err, IP_BIN, "-n", br, "link", "set", port, "master", "br0");
        RUN(err, IP_BIN, "-n", br, "link", "set", port, "up");
        RUN(err, IP_BIN, "-n", x->ns, "addr", "add", cidr, "dev", EPSIL_NETNS_IFACE);
        RUN(err, IP_BIN, "-n", x->ns, "link", "set", EPSIL_NETNS_IFACE, "up", "multicast", "on");
        if (h->multicast) /* no default route in the namespace: send multicast out of the veth */
            RUN(err, IP_BIN, "-n", x->ns, "route", "add", "224.0.0.0/4", "dev", EPSIL_NETNS_IFACE);
    }
    return 0;
}

int epsil_netns_create(epsil_hosts *h, const char *tag, epsil_error *err)
{
    if (access(IP_BIN, X_OK) != 0)
        return epsil_fail(err, -ENOENT, "%s not found (iproute2 is needed for --hosts)", IP_BIN);
    int rc = create(h, tag, err);
    if (rc < 0)
        epsil_netns_destroy(h);
    return rc;
}

static void netns_del(const char *ns)
{
    if (!ns[0])
        return;
    char path[128];
    snprintf(path, sizeof path, NETNS_DIR "/%s", ns);
    if (access(path, F_OK) != 0)
        return;
    char *const av[] = { IP_BIN, "netns", "del", (char *)ns, NULL };
    epsil_netns_exec(av, 0, NULL);
}

void epsil_netns_destroy(epsil_hosts *h)
{
    if (!h->up)
        return;
    for (int i = 0; i < h->n; i++) /* a delayer first: it holds packets of that namespace */
        netdelay_off(&h->host[i], NULL);
    for (int i = 0; i < h->n; i++)
        netns_del(h->host[i].ns);
    netns_del(h->bridge_ns);
    h->up = 0;
}

/* the names of the namespaces that start with prefix, at most max (names NULL: only counted) */
static int list_ns(const char *prefix, char (*names)[64], int max)
{
    DIR *d = opendir(NETNS_DIR);
    if (!d)
        return 0;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) && n < max)
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0) {
            if (names)
                snprintf(names[n], sizeof names[0], "%s", e->d_name);
            n++;
        }
    closedir(d);
    return n;
}

int epsil_netns_count(const char *prefix)
{
    return list_ns(prefix, NULL, INT_MAX);
}

int epsil_netns_cleanup_all(int verbose)
{
    char names[64][64];
    int n = list_ns(EPSIL_NETNS_PREFIX, names, 64);
    for (int i = 0; i < n; i++) {
        if (verbose)
            printf("removing network namespace %s\n", names[i]);
        netns_del(names[i]);
    }
    return n;
}

int epsil_netns_enter(const char *ns, int *saved, epsil_error *err)
{
    *saved = open("/proc/self/ns/net", O_RDONLY | O_CLOEXEC);
    char path[128];
    snprintf(path, sizeof path, NETNS_DIR "/%s", ns);
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return epsil_fail(err, -errno, "%s: %s", path, strerror(errno));
    int rc = setns(fd, CLONE_NEWNET);
    int e = errno;
    close(fd);
    if (rc != 0)
        return epsil_fail(err, -e, "setns(%s): %s", ns, strerror(e));
    return 0;
}

void epsil_netns_leave(int *saved)
{
    if (*saved >= 0) {
        if (setns(*saved, CLONE_NEWNET) != 0)
            perror("setns (back to the original network namespace)");
        close(*saved);
    }
    *saved = -1;
}

int epsil_netns_write_cyclone(const epsil_hosts *h, int i, const char *path, epsil_error *err)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return epsil_fail(err, -errno, "%s: %s", path, strerror(errno));
    fprintf(f,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<!-- epsil net profile for host '%s' of %s (written by epsil up --hosts) -->\n"
            "<CycloneDDS xmlns=\"https://cdds.io/config\">\n"
            "  <Domain id=\"any\">\n"
            "    <General>\n"
            "      <Interfaces>\n"
            "        <NetworkInterface address=\"%s\"/>\n"
            "      </Interfaces>\n"
            "      <AllowMulticast>%s</AllowMulticast>\n"
            "      <MaxMessageSize>65500B</MaxMessageSize>\n"
            "    </General>\n"
            "    <Discovery>\n"
            "      <ParticipantIndex>auto</ParticipantIndex>\n"
            "      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>\n"
            "      <SPDPInterval>1s</SPDPInterval>\n"
            "      <Peers>\n",
            h->host[i].name, h->path, h->host[i].address, h->multicast ? "true" : "false");
    /* itself too: the services of one host find each other by unicast. SPDPInterval 1 s (default
     * 30 s): a participant whose first announcements were dropped by a busy peer is found again
     * within a second, not half a minute into the run */
    for (int j = 0; j < h->n; j++)
        fprintf(f, "        <Peer address=\"%s\"/>\n", h->host[j].address);
    fprintf(f, "      </Peers>\n"
               "    </Discovery>\n"
               "    <Tracing>\n"
               "      <Verbosity>warning</Verbosity>\n"
               "      <OutputFile>stderr</OutputFile>\n"
               "    </Tracing>\n"
               "  </Domain>\n"
               "</CycloneDDS>\n");
    if (fclose(f) != 0)
        return epsil_fail(err, -errno, "%s: %s", path, strerror(errno));
    return 0;
}

static int netem_one(const char *ns, const char *dev, double delay_ms, double jitter_ms, double loss_pct,
                     epsil_error *err)
{
    char d[32], j[32], l[32];
    snprintf(d, sizeof d, "%gms", delay_ms);
    snprintf(j, sizeof j, "%gms", jitter_ms);
    snprintf(l, sizeof l, "%g%%", loss_pct);
    {   /* remove a previous one; fails harmlessly when there is none */
        char *const av[] = { IP_BIN, "netns", "exec", (char *)ns, TC_BIN, "qdisc", "del", "dev", (char *)dev, "root",
                             NULL };
        epsil_netns_exec(av, 0, NULL);
    }
    if (delay_ms <= 0 && jitter_ms <= 0 && loss_pct <= 0)
        return 0;
    if (jitter_ms > 0)
        RUN(err, IP_BIN, "netns", "exec", (char *)ns, TC_BIN, "qdisc", "add", "dev", (char *)dev, "root", "netem",
            "delay", d, j, "loss", l);
    else
        RUN(err, IP_BIN, "netns", "exec", (char *)ns, TC_BIN, "qdisc", "add", "dev", (char *)dev, "root", "netem",
            "delay", d, "loss", l);
    return 0;
}

#define IPT_BIN "/usr/sbin/iptables"

/* loss without netem: the statistic match drops a random share of the host's packets, out of and
 * into its veth (both directions, as netem on both ends would) */
/* one iptables rule on the host's veth in namespace ns: dir 0 out of it (OUTPUT -o), 1 into it
 * (INPUT -i); rule: the match and target, NULL-terminated. -w: the xtables lock is one file for
 * every namespace of the machine */
static int veth_rule(const char *ns, int add, int dir, char *const *rule, epsil_error *err)
{
    char *av[32] = { IP_BIN, "netns", "exec", (char *)ns, IPT_BIN, "-w", "5", add ? "-A" : "-D",
                     dir ? "INPUT" : "OUTPUT", dir ? "-i" : "-o", EPSIL_NETNS_IFACE };
    int n = 11;
    for (int i = 0; rule[i] && n < 31; i++)
        av[n++] = rule[i];
    av[n] = NULL;
    return epsil_netns_exec(av, 0, err);
}

static int iptables_loss(const char *ns, double loss_pct, int add, epsil_error *err)
{
    char prob[32];
    snprintf(prob, sizeof prob, "%.6f", loss_pct / 100.0);
    char *const rule[] = { "-m", "statistic", "--mode", "random", "--probability", prob, "-j", "DROP", NULL };
    for (int dir = 0; dir < 2; dir++) {
        int rc = veth_rule(ns, add, dir, rule, err);
        if (rc < 0 && add)
            return rc;
    }
    return 0;
}

/* ---- delay without netem: epsil-netdelay on NFQUEUE ---------------------------------------- */

#define NETDELAY_NAME "epsil-netdelay"

/* $EPSIL_SERVICES_DIR/../tools, $EPSIL_SERVICES_DIR (installed side by side), then next to this
 * program: BUILD/tools/epsil, or BUILD/tests/X/Y for a test binary */
static int find_netdelay(char *out, size_t n, char *looked, size_t looked_n)
{
    char dirs[5][PATH_MAX];
    int nd = 0;
    const char *env = getenv("EPSIL_SERVICES_DIR");
    if (env && *env) {
        snprintf(dirs[nd++], sizeof dirs[0], "%s/../tools", env);
        snprintf(dirs[nd++], sizeof dirs[0], "%s", env);
    }
    char self[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
    if (len > 0) {
        self[len] = 0;
        char *dir = dirname(self);
        snprintf(dirs[nd++], sizeof dirs[0], "%s", dir);
        snprintf(dirs[nd++], sizeof dirs[0], "%s/../tools", dir);
        snprintf(dirs[nd++], sizeof dirs[0], "%s/../../tools", dir);
    }
    size_t k = 0;
    looked[0] = 0;
    for (int i = 0; i < nd; i++) {
        snprintf(out, n, "%s/" NETDELAY_NAME, dirs[i]);
        if (access(out, X_OK) == 0)
            return 0;
        if (k < looked_n)
            k += (size_t)snprintf(looked + k, looked_n - k, "%s%s", i ? ", " : "", dirs[i]);
    }
    return -ENOENT;
}

/* the NFQUEUE rules of host x's veth, both directions; add stops at the first failure (bits say
 * which are in), delete removes those in x->nfq_rules */
static int netdelay_rules(epsil_host *x, int add, epsil_error *err)
{
    char q[16];
    snprintf(q, sizeof q, "%d", x->nfq_queue);
    char *const rule[] = { "-j", "NFQUEUE", "--queue-num", q, "--queue-bypass", NULL };
    for (int dir = 0; dir < 2; dir++) {
        if (!add && !(x->nfq_rules & (1 << dir)))
            continue;
        int rc = veth_rule(x->ns, add, dir, rule, add ? err : NULL);
        if (add) {
            if (rc < 0)
                return rc;
            x->nfq_rules |= 1 << dir;
        } else if (rc == 0)
            x->nfq_rules &= ~(1 << dir);
    }
    return 0;
}

/* rules out first (no packet is queued any more), then SIGTERM: it accepts what it holds and
 * prints its last line. 0, or -EIO when the delayer had died before (the fault was not there) */
static int netdelay_off(epsil_host *x, epsil_error *err)
{
    int rc = 0;
    if (x->nfq_rules)
        netdelay_rules(x, 0, NULL);
    if (x->nfq_pid > 0) {
        pid_t pid = (pid_t)x->nfq_pid;
        int st = 0;
        if (waitpid(pid, &st, WNOHANG) == pid)
            rc = epsil_fail(err, -EIO, "%s on host '%s' had exited during the fault (%s %d): packets were not "
                            "delayed after that", NETDELAY_NAME, x->name, WIFEXITED(st) ? "status" : "signal",
                            WIFEXITED(st) ? WEXITSTATUS(st) : WTERMSIG(st));
        else
            epsil_child_stop(pid, SIGTERM, 3000000000LL, NULL);
    }
    x->nfq_pid = 0;
    x->nfq_rules = 0;
    return rc;
}

/* start epsil-netdelay in x's namespace (ip netns exec execs it: the pid is the delayer's) and wait
 * until it has bound its queue: it writes "ok" or "error: CAUSE" to a pipe */
static int netdelay_start(epsil_host *x, int queue, double delay_ms, double jitter_ms, double loss_pct,
                          epsil_error *err)
{
    char exe[PATH_MAX], looked[1024];
    if (find_netdelay(exe, sizeof exe, looked, sizeof looked) < 0)
        return epsil_fail(err, -ENOENT, "netem delay/jitter on host '%s': this kernel has no netem qdisc "
                          "(CONFIG_NET_SCH_NETEM) and %s, the NFQUEUE fallback, was not found (looked in %s): it "
                          "is built only with libnetfilter-queue-dev and libmnl-dev (scripts/deps.sh, then meson "
                          "setup --reconfigure)", x->name, NETDELAY_NAME, looked);
    if (access(IPT_BIN, X_OK) != 0)
        return epsil_fail(err, -EOPNOTSUPP, "netem delay/jitter on host '%s': no %s for the NFQUEUE rules of the "
                          "fallback (apt-get install iptables)", x->name, IPT_BIN);
    char q[16], d[32], j[32], l[32], fdarg[16], prio[16];
    snprintf(q, sizeof q, "%d", queue);
    snprintf(d, sizeof d, "%g", delay_ms);
    snprintf(j, sizeof j, "%g", jitter_ms);
    snprintf(l, sizeof l, "%g", loss_pct);
    snprintf(fdarg, sizeof fdarg, "3");
    /* it sits in the path of the services' packets: one priority above a real-time caller (epsil
     * up runs one below its services), otherwise the caller's policy, inherited */
    struct sched_param sp;
    int pol = sched_getscheduler(0), rt = 0;
    if ((pol == SCHED_FIFO || pol == SCHED_RR) && sched_getparam(0, &sp) == 0)
        rt = sp.sched_priority < 99 ? sp.sched_priority + 1 : 99;
    snprintf(prio, sizeof prio, "%d", rt);
    char *av[] = { IP_BIN, "netns", "exec", x->ns, exe, "--queue", q, "--delay-ms", d, "--jitter-ms", j,
                   "--loss-pct", l, "--ready-fd", fdarg, rt ? "--rt-priority" : NULL, prio, NULL };
    int p[2];
    if (pipe2(p, O_CLOEXEC) != 0)
        return epsil_fail(err, -errno, "pipe: %s", strerror(errno));
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid < 0) {
        int e = errno;
        close(p[0]);
        close(p[1]);
        return epsil_fail(err, -e, "fork: %s", strerror(e));
    }
    if (pid == 0) {
        sigset_t none;
        sigemptyset(&none);
        sigprocmask(SIG_SETMASK, &none, NULL);
        signal(SIGPIPE, SIG_DFL);
        /* a caller that dies without its teardown (SIGKILL) takes the delayer with it */
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        if (getppid() != parent)
            _exit(1);
        if (p[1] != 3) {
            dup2(p[1], 3); /* the dup has no close-on-exec */
        } else
            fcntl(3, F_SETFD, 0);
        close_range(4, ~0U, 0); /* none of the caller's sockets into the delayer */
        int nul = open("/dev/null", O_RDONLY);
        if (nul >= 0 && nul != 0) {
            dup2(nul, 0);
            close(nul);
        }
        execv(av[0], av);
        dprintf(3, "error: exec %s: %s\n", av[0], strerror(errno));
        _exit(127);
    }
    close(p[1]);
    char line[600] = "";
    size_t n = 0;
    struct pollfd pfd = { .fd = p[0], .events = POLLIN };
    while (n < sizeof line - 1 && !memchr(line, '\n', n)) {
        int r = poll(&pfd, 1, 5000);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            break;
        ssize_t k = read(p[0], line + n, sizeof line - 1 - n);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            break;
        n += (size_t)k;
        line[n] = 0;
    }
    close(p[0]);
    line[n] = 0;
    char *nl = strchr(line, '\n');
    if (nl)
        *nl = 0;
    if (strcmp(line, "ok") == 0) {
        x->nfq_pid = (int)pid;
        x->nfq_queue = queue;
        return 0;
    }
    int st = 0;
    if (!epsil_child_stop(pid, 0, 1000000000LL, &st))
        return epsil_fail(err, -ETIMEDOUT, "%s in namespace %s did not bind NFQUEUE queue %d within 5 s", exe,
                          x->ns, queue);
    if (strncmp(line, "error: ", 7) == 0)
        return epsil_fail(err, -EIO, "%s in namespace %s: %s", NETDELAY_NAME, x->ns, line + 7);
    return epsil_fail(err, -EIO, "%s in namespace %s exited (%s %d) before binding NFQUEUE queue %d (ip netns exec "
                      "failed?)", exe, x->ns, WIFEXITED(st) ? "status" : "signal",
                      WIFEXITED(st) ? WEXITSTATUS(st) : WTERMSIG(st), queue);
}

static int netdelay_on(epsil_hosts *h, int i, double delay_ms, double jitter_ms, double loss_pct, epsil_error *err)
{
    epsil_host *x = &h->host[i];
    int rc = netdelay_start(x, EPSIL_NETNS_NFQUEUE_BASE + i, delay_ms, jitter_ms, loss_pct, err);
    if (rc < 0)
        return rc;
    if ((rc = netdelay_rules(x, 1, err)) < 0) {
        netdelay_off(x, NULL);
        return rc;
    }
    return 0;
}

int epsil_netns_netem(epsil_hosts *h, int i, double delay_ms, double jitter_ms, double loss_pct, char *method,
                      size_t method_len, epsil_error *err)
{
    if (!h->up || i < 0 || i >= h->n)
        return epsil_fail(err, -EINVAL, "netem: no such host in the running layout");
    epsil_host *x = &h->host[i];
    char port[16];
    snprintf(port, sizeof port, "v-%s", x->name);
    int off = delay_ms <= 0 && jitter_ms <= 0 && loss_pct <= 0;
    if (off) { /* remove whichever is on */
        netem_one(x->ns, EPSIL_NETNS_IFACE, 0, 0, 0, NULL);
        netem_one(h->bridge_ns, port, 0, 0, 0, NULL);
        if (x->ipt_loss_pct > 0)
            iptables_loss(x->ns, x->ipt_loss_pct, 0, NULL);
        x->ipt_loss_pct = 0;
        return netdelay_off(x, err);
    }
    netdelay_off(x, NULL); /* a new setting replaces a running delayer (it holds the queue) */
    epsil_error e1 = { 0 };
    int rc = netem_one(x->ns, EPSIL_NETNS_IFACE, delay_ms, jitter_ms, loss_pct, &e1);
    if (rc == 0)
        rc = netem_one(h->bridge_ns, port, delay_ms, jitter_ms, loss_pct, &e1);
    if (rc == 0) {
        snprintf(method, method_len, "tc netem on both ends of the veth");
        return 0;
    }
    netem_one(x->ns, EPSIL_NETNS_IFACE, 0, 0, 0, NULL);
    /* a kernel without sch_netem (CONFIG_NET_SCH_NETEM unset): delay/jitter (and loss with them)
     * by epsil-netdelay on NFQUEUE, loss alone by an iptables statistic match */
    if (delay_ms > 0 || jitter_ms > 0) {
        if ((rc = netdelay_on(h, i, delay_ms, jitter_ms, loss_pct, err)) < 0)
            return rc;
        snprintf(method, method_len, "NFQUEUE delayer (epsil-netdelay) in and out of the veth (kernel without netem)");
        return 0;
    }
    if (access(IPT_BIN, X_OK) != 0)
        return epsil_fail(err, -EOPNOTSUPP, "netem loss on host '%s': %s, and no %s for the fallback (apt-get install "
                          "iptables)", x->name, e1.msg, IPT_BIN);
    rc = iptables_loss(x->ns, loss_pct, 1, err);
    if (rc < 0) {
        iptables_loss(x->ns, loss_pct, 0, NULL);
        return rc;
    }
    x->ipt_loss_pct = loss_pct;
    snprintf(method, method_len, "iptables statistic DROP in and out of the veth (kernel without netem)");
    return 0;
}
