/* Multi-host layouts on one machine: a hosts file (deploy/hosts/NAME.ini, parsed with inih) names
 * the hosts, their addresses in a private /24 and the services each one runs; the layout is
 * built as network namespaces (one per host, plus one holding the bridge), each host joined to
 * the bridge by a veth pair. Nothing is created in the caller's namespace: deleting the
 * namespaces removes every veth and the bridge. `ip` (iproute2) does the work, by fork/exec with
 * an argument vector (never a shell string).
 *
 *   [network]                      [host NAME]
 *   subnet = 10.203.0.0/24         address = 10.203.0.1
 *   multicast = false              services = rig-sim, rack-fusion, ...
 */
#ifndef EPSIL_SUPERVISE_NETNS_H
#define EPSIL_SUPERVISE_NETNS_H

#include <stddef.h>

#include "core/error.h"

#define EPSIL_HOSTS_MAX 8
#define EPSIL_HOSTS_MAX_SERVICES 12
#define EPSIL_NETNS_PREFIX "epsil-"      /* every namespace the tools create starts with this */
#define EPSIL_NETNS_IFACE "epsil0"       /* the host's end of its veth, inside its namespace */
#define EPSIL_NETNS_NFQUEUE_BASE 100     /* host i's delay fallback uses NFQUEUE queue BASE + i */

typedef struct epsil_host {
    char name[12];                       /* [a-z0-9-], at most 10 characters */
    char address[16];                    /* dotted IPv4 inside the subnet */
    char services[EPSIL_HOSTS_MAX_SERVICES][32];
    int n_services;
    int line;                            /* line of its [host NAME] header */
    char ns[40];                         /* namespace name once the layout is up */
    double ipt_loss_pct;                 /* iptables loss rules on (no-netem fallback) */
    int nfq_pid;                         /* epsil-netdelay on its link (no-netem fallback), 0 if none */
    int nfq_queue;                       /* its NFQUEUE number in the host's namespace */
    int nfq_rules;                       /* its iptables NFQUEUE rules in: bit 0 OUTPUT, bit 1 INPUT */
} epsil_host;

typedef struct epsil_hosts {
    char path[512];
    char subnet[20];                     /* a.b.c.0/24 */
    unsigned subnet_addr;                /* host order */
    int multicast;
    epsil_host host[EPSIL_HOSTS_MAX];
    int n;
    char bridge_ns[40];
    int up;                              /* namespaces created */
} epsil_hosts;

/* Services a hosts file may place: the six of the chain (the controllers by side), the recorder
 * and "monitor" (where `epsil up`'s own participant, the monitor, runs). */
extern const char *const epsil_hosts_services[];

/* Parse and check a hosts file: unknown section, key or service, a bad or duplicate address, a
 * service placed twice or a chain service placed nowhere is an error naming file:line. */
int epsil_hosts_load(const char *path, epsil_hosts *h, epsil_error *err);

/* Index of the host running service, or -1. */
int epsil_hosts_find(const epsil_hosts *h, const char *service);

/* Run argv (argv[0] an absolute path), stdout/stderr to /dev/null unless verbose; wait. Returns
 * 0 when it exits 0, else -EIO with the command in err. */
int epsil_netns_exec(char *const argv[], int verbose, epsil_error *err);

/* Create the namespaces EPSIL_NETNS_PREFIX TAG-HOST and TAG-br, the bridge, the veths, the
 * addresses, lo up. On failure whatever was created is removed. */
int epsil_netns_create(epsil_hosts *h, const char *tag, epsil_error *err);
/* Remove the namespaces of the layout (idempotent). */
void epsil_netns_destroy(epsil_hosts *h);
/* Remove every namespace whose name starts with EPSIL_NETNS_PREFIX. Returns how many. */
int epsil_netns_cleanup_all(int verbose);
/* How many namespaces there are whose name starts with prefix. */
int epsil_netns_count(const char *prefix);

/* Move the calling thread into namespace ns (before creating DDS threads). *saved gets an fd of
 * the previous namespace for epsil_netns_leave. */
int epsil_netns_enter(const char *ns, int *saved, epsil_error *err);
void epsil_netns_leave(int *saved);

/* The Cyclone DDS configuration of host i (the net profile's settings): NetworkInterface = its
 * address, peers = every host's address, multicast as the file says. */
int epsil_netns_write_cyclone(const epsil_hosts *h, int i, const char *path, epsil_error *err);

/* netem on host i's link (both ends of its veth, so both directions): delay/jitter in ms, loss in
 * percent; all zero removes it. A kernel without the netem qdisc gets loss alone from an iptables
 * statistic match instead, and delay/jitter (with any loss) from epsil-netdelay: started in the
 * host's namespace on NFQUEUE queue EPSIL_NETNS_NFQUEUE_BASE + i, fed by iptables NFQUEUE rules
 * on the veth's OUTPUT and INPUT (each direction delayed once). method says which was used.
 * epsil-netdelay is looked for in $EPSIL_SERVICES_DIR/../tools, $EPSIL_SERVICES_DIR and next to
 * the running program. Turning it off (or epsil_netns_destroy) removes the rules and stops it
 * (SIGTERM, reaped); an off that finds it died during the fault is an -EIO error. */
int epsil_netns_netem(epsil_hosts *h, int i, double delay_ms, double jitter_ms, double loss_pct, char *method,
                      size_t method_len, epsil_error *err);

#endif
