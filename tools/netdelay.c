/* epsil-netdelay: netem's delay, jitter and loss for a kernel without the netem qdisc. iptables
 * rules send packets to NFQUEUE queue N; this program holds each one in a delay queue
 * (supervise/delayq.h: delay + uniform jitter, Bernoulli loss) and gives the kernel its verdict
 * (NF_ACCEPT, NF_DROP for a lost one) when it is due. One thread: ppoll() on the netlink socket
 * with a timeout to the next release (CLOCK_MONOTONIC). SIGTERM/SIGINT: everything still held is
 * accepted at once, the queue unbound, a last line printed (packets, dropped, applied delay).
 *
 *   epsil-netdelay --queue N --delay-ms D [--jitter-ms J] [--loss-pct P] [--seed S]
 *                  [--rt-priority N] [--maxlen N] [--ready-fd FD] [--verbose]
 *
 * Only packet metadata is copied to user space (NFQNL_COPY_META): the packet id is all it needs.
 * The applied delay it reports is from the packet's receipt here to its verdict: the time the
 * packet waited in the kernel's queue before this program read it comes on top (microseconds
 * when this program is scheduled promptly; run it at the services' SCHED_FIFO priority). */
#include <arpa/inet.h>
#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <libmnl/libmnl.h>
#include <linux/netfilter.h>
#include <linux/netfilter/nfnetlink.h>
#include <linux/netfilter/nfnetlink_queue.h>
#include <libnetfilter_queue/libnetfilter_queue.h>

#include "core/clock.h"
#include "supervise/delayq.h"

#define RX_BUF 65536
#define TX_BUF 8192
#define POP_BATCH 256

typedef struct opts {
    long queue;
    double delay_ms, jitter_ms, loss_pct;
    uint64_t seed;
    int seed_given;
    int rt_priority;
    long maxlen;
    int ready_fd;
    int verbose;
} opts;

typedef struct stats {
    uint64_t received, accepted, timed, lost, overflow, stale_verdicts;
    double sum_delay_ns, max_delay_ns;
} stats;

typedef struct ctx {
    opts o;
    struct mnl_socket *nl;
    unsigned portid;
    epsil_delayq *q;
    stats st;
    char tx[TX_BUF];
    size_t tx_len;
} ctx;

static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* a fatal error before the queue is bound: to the ready fd (the parent's error message) or stderr */
static int g_ready_fd = -1;
static void die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));
static void die(const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (g_ready_fd >= 0)
        dprintf(g_ready_fd, "error: %s\n", msg);
    else
        fprintf(stderr, "epsil-netdelay: %s\n", msg);
    exit(1);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: epsil-netdelay --queue N --delay-ms D [--jitter-ms J] [--loss-pct P] [--seed S]\n"
               "                      [--rt-priority N] [--maxlen N] [--ready-fd FD] [--verbose]\n"
               "Delays the packets iptables sends to NFQUEUE queue N (-j NFQUEUE --queue-num N) by D ms\n"
               "plus a jitter uniform in [-J, +J] ms (netem's default), drops P %% of them; run as root.\n"
               "  --seed S         RNG seed (default: from the clock; printed with --verbose)\n"
               "  --rt-priority N  run at SCHED_FIFO N\n"
               "  --maxlen N       packets the kernel may hold for this queue (default 20000)\n"
               "  --ready-fd FD    write \"ok\" (or \"error: ...\") to FD once bound, then close it\n");
}

static double parse_num(const char *key, const char *v, double lo, double hi)
{
    char *end;
    double x = strtod(v, &end);
    if (end == v || *end || !(x >= lo && x <= hi))
        die("%s '%s': expected a number in [%g, %g]", key, v, lo, hi);
    return x;
}

static void parse(int argc, char **argv, opts *o)
{
    memset(o, 0, sizeof *o);
    o->queue = -1;
    o->delay_ms = -1;
    o->maxlen = 20000;
    o->ready_fd = -1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            exit(0);
        }
        if (!strcmp(a, "--verbose") || !strcmp(a, "-v")) {
            o->verbose = 1;
            continue;
        }
        if (i + 1 >= argc)
            die("%s: missing value (see --help)", a);
        const char *v = argv[++i];
        if (!strcmp(a, "--queue"))
            o->queue = (long)parse_num(a, v, 0, 65535);
        else if (!strcmp(a, "--delay-ms"))
            o->delay_ms = parse_num(a, v, 0, 10000);
        else if (!strcmp(a, "--jitter-ms"))
            o->jitter_ms = parse_num(a, v, 0, 10000);
        else if (!strcmp(a, "--loss-pct"))
            o->loss_pct = parse_num(a, v, 0, 100);
        else if (!strcmp(a, "--seed")) {
            char *end;
            o->seed = strtoull(v, &end, 0);
            if (end == v || *end)
                die("--seed '%s': expected an unsigned integer", v);
            o->seed_given = 1;
        } else if (!strcmp(a, "--rt-priority"))
            o->rt_priority = (int)parse_num(a, v, 1, 99);
        else if (!strcmp(a, "--maxlen"))
            o->maxlen = (long)parse_num(a, v, 1, 1 << 20);
        else if (!strcmp(a, "--ready-fd")) {
            o->ready_fd = (int)parse_num(a, v, 0, 1 << 20);
            g_ready_fd = o->ready_fd;
        } else
            die("unknown option '%s' (see --help)", a);
    }
    if (o->queue < 0 || o->delay_ms < 0)
        die("--queue N and --delay-ms D are required (see --help)");
}

/* ---- netlink ------------------------------------------------------------------------------- */

static void tx_flush(ctx *c)
{
    if (!c->tx_len)
        return;
    if (mnl_socket_sendto(c->nl, c->tx, c->tx_len) < 0)
        fprintf(stderr, "epsil-netdelay: sending %zu bytes of verdicts: %s\n", c->tx_len, strerror(errno));
    c->tx_len = 0;
}

static void verdict(ctx *c, uint32_t id, int v)
{
    if (c->tx_len + 64 > sizeof c->tx)
        tx_flush(c);
    struct nlmsghdr *nlh = nfq_nlmsg_put(c->tx + c->tx_len, NFQNL_MSG_VERDICT, (uint32_t)c->o.queue);
    nfq_nlmsg_verdict_put(nlh, (int)id, v);
    c->tx_len += NLMSG_ALIGN(nlh->nlmsg_len);
}

static void on_packet(ctx *c, const struct nlmsghdr *nlh, int64_t arrival_ns)
{
    struct nlattr *attr[NFQA_MAX + 1] = { 0 };
    if (nfq_nlmsg_parse(nlh, attr) < 0 || !attr[NFQA_PACKET_HDR])
        return;
    const struct nfqnl_msg_packet_hdr *ph = mnl_attr_get_payload(attr[NFQA_PACKET_HDR]);
    uint32_t id = ntohl(ph->packet_id);
    c->st.received++;
    if (epsil_delayq_push(c->q, id, arrival_ns, NULL, NULL) < 0) {
        /* more held than the kernel's queue length: drop it, as netem does over its limit */
        c->st.overflow++;
        verdict(c, id, NF_DROP);
    }
}

/* every message of one datagram: packets into the queue; an error message (e.g. a verdict for a
 * packet the kernel no longer holds, after its device went away) is counted, not fatal. Returns
 * the first config error (negative errno) or 1 when an ack was seen. */
static int handle(ctx *c, const char *buf, ssize_t n, int64_t arrival_ns)
{
    int len = (int)n, ack = 0;
    for (const struct nlmsghdr *nlh = (const struct nlmsghdr *)buf; mnl_nlmsg_ok(nlh, len);
         nlh = mnl_nlmsg_next(nlh, &len)) {
        if (nlh->nlmsg_type == NLMSG_ERROR) {
            const struct nlmsgerr *e = mnl_nlmsg_get_payload(nlh);
            if (e->error == 0 || e->msg.nlmsg_seq != 0)
                return e->error ? e->error : 1; /* the reply to a config message (seq != 0) */
            c->st.stale_verdicts++;
            continue;
        }
        if (nlh->nlmsg_type == ((NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET))
            on_packet(c, nlh, arrival_ns);
    }
    return ack;
}

/* a config message with an ack: 0, or the kernel's negative errno */
static int config(ctx *c, struct nlmsghdr *nlh, uint32_t seq)
{
    nlh->nlmsg_flags |= NLM_F_ACK;
    nlh->nlmsg_seq = seq;
    if (mnl_socket_sendto(c->nl, nlh, nlh->nlmsg_len) < 0)
        return -errno;
    static char rx[RX_BUF];
    for (;;) {
        ssize_t n = mnl_socket_recvfrom(c->nl, rx, sizeof rx);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            return -errno;
        }
        int r = handle(c, rx, n, epsil_now_ns());
        if (r != 0)
            return r > 0 ? 0 : r;
    }
}

static void bind_queue(ctx *c)
{
    c->nl = mnl_socket_open(NETLINK_NETFILTER);
    if (!c->nl)
        die("netlink socket (NETLINK_NETFILTER): %s (kernel without CONFIG_NETFILTER_NETLINK?)", strerror(errno));
    if (mnl_socket_bind(c->nl, 0, MNL_SOCKET_AUTOPID) < 0)
        die("binding the netlink socket: %s", strerror(errno));
    c->portid = mnl_socket_get_portid(c->nl);
    int fd = mnl_socket_get_fd(c->nl), one = 1, rcv = 8 << 20;
    /* a burst must not overflow the socket: a packet whose message is lost would be held forever */
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcv, sizeof rcv) < 0)
        setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof rcv);
    mnl_socket_setsockopt(c->nl, NETLINK_NO_ENOBUFS, &one, sizeof one);

    char buf[MNL_SOCKET_BUFFER_SIZE];
    struct nlmsghdr *nlh = nfq_nlmsg_put(buf, NFQNL_MSG_CONFIG, (uint32_t)c->o.queue);
    nfq_nlmsg_cfg_put_cmd(nlh, AF_INET, NFQNL_CFG_CMD_BIND);
    int rc = config(c, nlh, 1);
    if (rc == -EPERM && geteuid() != 0)
        die("binding NFQUEUE queue %ld: not root (CAP_NET_ADMIN is needed)", c->o.queue);
    if (rc == -EPERM || rc == -EBUSY)
        die("NFQUEUE queue %ld is already bound by another process in this network namespace (see "
            "/proc/net/netfilter/nfnetlink_queue)", c->o.queue);
    if (rc < 0)
        die("binding NFQUEUE queue %ld: %s (kernel without CONFIG_NETFILTER_NETLINK_QUEUE?)", c->o.queue,
            strerror(-rc));
    nlh = nfq_nlmsg_put(buf, NFQNL_MSG_CONFIG, (uint32_t)c->o.queue);
    nfq_nlmsg_cfg_put_params(nlh, NFQNL_COPY_META, 0);
    /* GSO: a GSO packet is queued whole, not segmented (only its id is needed) */
    mnl_attr_put_u32(nlh, NFQA_CFG_FLAGS, htonl(NFQA_CFG_F_GSO));
    mnl_attr_put_u32(nlh, NFQA_CFG_MASK, htonl(NFQA_CFG_F_GSO));
    if ((rc = config(c, nlh, 2)) < 0)
        die("NFQUEUE queue %ld: setting copy mode: %s", c->o.queue, strerror(-rc));
    nlh = nfq_nlmsg_put(buf, NFQNL_MSG_CONFIG, (uint32_t)c->o.queue);
    nfq_nlmsg_cfg_put_qmaxlen(nlh, (uint32_t)c->o.maxlen);
    if ((rc = config(c, nlh, 3)) < 0)
        die("NFQUEUE queue %ld: setting maxlen %ld: %s", c->o.queue, c->o.maxlen, strerror(-rc));
}

/* ---- the loop ------------------------------------------------------------------------------ */

/* verdicts for every packet due by until_ns; stats: count their delays (not for the early
 * release at the stop) */
static void release(ctx *c, int64_t until_ns, int stats)
{
    epsil_delayq_pkt out[POP_BATCH];
    size_t k;
    while ((k = epsil_delayq_pop_due(c->q, until_ns, out, POP_BATCH)) > 0) {
        int64_t t = epsil_now_ns();
        for (size_t i = 0; i < k; i++) {
            if (out[i].lost) {
                c->st.lost++;
                verdict(c, out[i].id, NF_DROP);
                continue;
            }
            double d = (double)(t - out[i].arrival_ns);
            c->st.accepted++;
            if (stats) {
                c->st.timed++;
                c->st.sum_delay_ns += d;
                if (d > c->st.max_delay_ns)
                    c->st.max_delay_ns = d;
            }
            verdict(c, out[i].id, NF_ACCEPT);
        }
    }
    tx_flush(c);
}

static void receive_all(ctx *c)
{
    static char rx[RX_BUF];
    int fd = mnl_socket_get_fd(c->nl);
    for (;;) {
        ssize_t n = recv(fd, rx, sizeof rx, MSG_DONTWAIT);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
                fprintf(stderr, "epsil-netdelay: receiving: %s\n", strerror(errno));
            if (errno != EINTR)
                return;
            continue;
        }
        handle(c, rx, n, epsil_now_ns());
    }
}

int main(int argc, char **argv)
{
    static ctx c;
    parse(argc, argv, &c.o);
    if (!c.o.seed_given)
        c.o.seed = (uint64_t)epsil_now_ns() ^ ((uint64_t)getpid() << 32);
    epsil_delayq_cfg qc = {
        .delay_ns = llround(c.o.delay_ms * 1e6),
        .jitter_ns = llround(c.o.jitter_ms * 1e6),
        .loss = c.o.loss_pct / 100.0,
        .seed = c.o.seed,
        .capacity = (size_t)c.o.maxlen,
    };
    epsil_error err = { 0 };
    if (!(c.q = epsil_delayq_new(&qc, &err)))
        die("%s", err.msg);

    sigset_t block, run_mask;
    sigemptyset(&block);
    sigaddset(&block, SIGTERM);
    sigaddset(&block, SIGINT);
    sigprocmask(SIG_BLOCK, &block, &run_mask);
    sigdelset(&run_mask, SIGTERM);
    sigdelset(&run_mask, SIGINT);
    struct sigaction sa = { .sa_handler = on_signal };
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    if (c.o.rt_priority > 0) {
        int r = epsil_rt_setup(c.o.rt_priority, -1); /* the services' real-time set-up */
        if (r < 0)
            die("SCHED_FIFO %d: %s", c.o.rt_priority, strerror(-r));
    }
    prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0); /* wake at the release, not up to 50 us after it */

    bind_queue(&c);
    if (c.o.ready_fd >= 0) {
        dprintf(c.o.ready_fd, "ok\n");
        close(c.o.ready_fd);
        g_ready_fd = -1;
    }
    if (c.o.verbose)
        fprintf(stderr, "epsil-netdelay: queue %ld bound: delay %g ms, jitter %g ms, loss %g %%, seed %" PRIu64 "\n",
                c.o.queue, c.o.delay_ms, c.o.jitter_ms, c.o.loss_pct, c.o.seed);

    struct pollfd pfd = { .fd = mnl_socket_get_fd(c.nl), .events = POLLIN };
    while (!g_stop) {
        release(&c, epsil_now_ns(), 1);
        int64_t next = epsil_delayq_next_release_ns(c.q);
        struct timespec ts, *tsp = NULL;
        if (next != INT64_MAX) {
            int64_t wait = next - epsil_now_ns();
            if (wait < 0)
                wait = 0;
            ts.tv_sec = (time_t)(wait / 1000000000LL);
            ts.tv_nsec = (long)(wait % 1000000000LL);
            tsp = &ts;
        }
        int r = ppoll(&pfd, 1, tsp, &run_mask);
        if (r < 0 && errno != EINTR) {
            fprintf(stderr, "epsil-netdelay: ppoll: %s\n", strerror(errno));
            break;
        }
        if (r > 0 && (pfd.revents & POLLIN))
            receive_all(&c);
    }
    /* stop: whatever arrived and whatever is held goes through now; closing the socket unbinds */
    receive_all(&c);
    size_t held = epsil_delayq_len(c.q);
    release(&c, INT64_MAX, 0);
    mnl_socket_close(c.nl);
    double mean_ms = c.st.timed ? c.st.sum_delay_ns / (double)c.st.timed * 1e-6 : 0.0;
    fprintf(stderr,
            "epsil-netdelay: queue %ld: %" PRIu64 " packets, %" PRIu64 " dropped (%" PRIu64 " lost, %" PRIu64
            " over the queue length), mean delay %.3f ms, max %.3f ms (set %g +- %g ms; %zu released early at "
            "the stop)\n",
            c.o.queue, c.st.received, c.st.lost + c.st.overflow, c.st.lost, c.st.overflow, mean_ms,
            c.st.max_delay_ns * 1e-6, c.o.delay_ms, c.o.jitter_ms, held);
    epsil_delayq_free(c.q);
    return 0;
}
