/* flexarm-fw: the firmware node on Linux (SocketCAN). See --help. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hal_linux.h"
#include "node.h"

static node_t fw_node;

static void fw_on_signal(int sig)
{
    (void)sig;
    hal_linux_request_stop();
}

static void fw_usage(FILE *f)
{
    fprintf(f,
            "usage: flexarm-fw --can IFACE [--lockstep] [--storage PATH] [--node-id N]\n"
            "                  [--ticks N] [--lockstep-timeout-ms MS] [--start-safe]\n"
            "The flexarm firmware node on a SocketCAN interface: SYNC producer (1 ms), sensor\n"
            "collection, controller step, COMMAND, heartbeat, parameter service, trace.\n"
            "  --can IFACE              SocketCAN interface (vcan0, can0)\n"
            "  --lockstep               SYNC(k+1) as soon as COMMAND(k) is out (deterministic)\n"
            "                           instead of a 1 ms absolute-deadline timer\n"
            "  --storage PATH           parameter records file (replaced atomically); default RAM\n"
            "  --node-id N              node id 1..15 (default 1)\n"
            "  --ticks N                stop after N ticks (default: run until SIGINT/SIGTERM)\n"
            "  --lockstep-timeout-ms MS lockstep: wait this long for sensor frames (default 1000)\n"
            "  --start-safe             come up in the safe state (fault 'restart'): every joint\n"
            "                           idle, moves refused, until a CLEAR (for a node that may\n"
            "                           restart while the arm moves)\n");
}

static int fw_uint(const char *s, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end = NULL;
    unsigned long v = strtoul(s, &end, 10);
    if (s[0] == '\0' || s[0] == '-' || *end != '\0' || v < lo || v > hi) {
        return -1;
    }
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    hal_linux_config_t cfg = {NULL, false, 1000, NULL, 0};
    unsigned long node_id = 1;
    bool start_safe = false;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        unsigned long u;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            fw_usage(stdout);
            return 0;
        } else if (strcmp(a, "--start-safe") == 0) {
            start_safe = true;
        } else if (strcmp(a, "--lockstep") == 0) {
            cfg.lockstep = true;
        } else if (strcmp(a, "--can") == 0 && v) {
            cfg.iface = v;
            i++;
        } else if (strcmp(a, "--storage") == 0 && v) {
            cfg.storage_path = v;
            i++;
        } else if (strcmp(a, "--node-id") == 0 && v) {
            if (fw_uint(v, 1, 15, &node_id) != 0) {
                fprintf(stderr, "flexarm-fw: error: --node-id must be 1..15, got '%s'\n", v);
                return 2;
            }
            i++;
        } else if (strcmp(a, "--ticks") == 0 && v) {
            if (fw_uint(v, 1, 0xFFFFFFFFul, &u) != 0) {
                fprintf(stderr, "flexarm-fw: error: --ticks must be a positive integer, got '%s'\n", v);
                return 2;
            }
            cfg.max_ticks = (uint32_t)u;
            i++;
        } else if (strcmp(a, "--lockstep-timeout-ms") == 0 && v) {
            if (fw_uint(v, 1, 600000, &u) != 0) {
                fprintf(stderr, "flexarm-fw: error: --lockstep-timeout-ms must be 1..600000, got '%s'\n", v);
                return 2;
            }
            cfg.lockstep_timeout_ms = (uint32_t)u;
            i++;
        } else {
            fprintf(stderr, "flexarm-fw: error: unknown or incomplete option '%s' (see --help)\n", a);
            return 2;
        }
    }
    if (cfg.iface == NULL) {
        fprintf(stderr, "flexarm-fw: error: --can IFACE is required (see --help)\n");
        return 2;
    }
    char why[512];
    if (hal_linux_open(&cfg, why, sizeof why) != 0) {
        fprintf(stderr, "flexarm-fw: %s\n", why);
        return 1;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = fw_on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    node_init(&fw_node, (uint8_t)node_id);
    if (start_safe) {
        node_start_safe(&fw_node);
    }
    fprintf(stderr, "flexarm-fw: node %lu on %s, %s tick, storage %s%s\n", node_id, cfg.iface,
            cfg.lockstep ? "lockstep" : "real-time 1 ms", cfg.storage_path ? cfg.storage_path : "RAM",
            start_safe ? ", started in the safe state (clear to move)" : "");
    for (;;) {
        hal_linux_set_deadline_us((uint32_t)par_get(&fw_node.par, PRM_NODE_DEADLINE_US));
        if (!node_run_tick(&fw_node)) {
            break;
        }
    }
    fprintf(stderr,
            "flexarm-fw: stopped after %u ticks: faults 0x%04x, e2e ok %u repeated %u lost-some %u "
            "wrong %u, deadline misses %u, overruns %u\n",
            (unsigned)fw_node.ticks, (unsigned)node_faults(&fw_node), (unsigned)fw_node.e2e.n[E2E_OK],
            (unsigned)fw_node.e2e.n[E2E_REPEATED], (unsigned)fw_node.e2e.n[E2E_LOST_SOME],
            (unsigned)fw_node.e2e.n[E2E_WRONG], (unsigned)fw_node.deadline_miss,
            (unsigned)fw_node.overruns);
    hal_linux_close();
    return 0;
}
