/* flexarm-fw: the firmware node on Linux (SocketCAN). See --help. */
#include <errno.h>
#include <linux/sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <unistd.h>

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
            "usage: flexarm-fw --can IFACE [--lockstep | --realtime [--rt-priority P]]\n"
            "                  [--storage PATH] [--node-id N] [--ticks N] [--lockstep-timeout-ms MS]\n"
            "                  [--start-safe]\n"
            "The flexarm firmware node on a SocketCAN interface: SYNC producer (1 ms), sensor\n"
            "collection, controller step, COMMAND, heartbeat, parameter service, trace.\n"
            "  --can IFACE              SocketCAN interface (vcan0, can0)\n"
            "  --lockstep               SYNC(k+1) as soon as COMMAND(k) is out (deterministic)\n"
            "                           instead of a 1 ms absolute-deadline timer\n"
            "  --realtime               the 1 ms timer as a real-time service: SCHED_FIFO at\n"
            "                           --rt-priority and all memory locked (mlockall), where the\n"
            "                           process may (CAP_SYS_NICE / RLIMIT_RTPRIO, RLIMIT_MEMLOCK);\n"
            "                           one line says what it got and what it could not\n"
            "  --rt-priority P          SCHED_FIFO priority 1..99 (default 80)\n"
            "  --storage PATH           parameter records file (replaced atomically); default RAM\n"
            "  --node-id N              node id 1..15 (default 1)\n"
            "  --ticks N                stop after N ticks (default: run until SIGINT/SIGTERM)\n"
            "  --lockstep-timeout-ms MS lockstep: wait this long for sensor frames (default 1000)\n"
            "  --start-safe             come up in the safe state (fault 'restart'): every joint\n"
            "                           idle, moves refused, until a CLEAR (for a node that may\n"
            "                           restart while the arm moves)\n");
}

/* Take SCHED_FIFO at prio and lock all memory where the process may; one line on stderr
 * says what it got, what it could not and what that means. */
static void fw_realtime(int prio)
{
    char sched_part[160];
    char mem_part[200];
    /* the raw call: <sched.h> is shadowed by firmware/core/sched.h on this include path;
     * the kernel's struct sched_param is one int */
    struct { int sched_priority; } sp = {prio};
    bool fifo = syscall(SYS_sched_setscheduler, 0, SCHED_FIFO, &sp) == 0;
    int sched_err = errno;
    bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    int mem_err = errno;
    if (locked) {
        /* touch the stack the tick loop may use, so its pages are resident from now on */
        volatile unsigned char stack[64 * 1024];
        for (size_t i = 0; i < sizeof stack; i += 4096) {
            stack[i] = 0;
        }
    }
    if (fifo) {
        snprintf(sched_part, sizeof sched_part, "SCHED_FIFO %d", prio);
    } else {
        snprintf(sched_part, sizeof sched_part,
                 "SCHED_FIFO %d refused (%s: needs CAP_SYS_NICE or RLIMIT_RTPRIO >= %d): "
                 "ticks may start late under CPU load", prio, strerrorname_np(sched_err), prio);
    }
    if (locked) {
        snprintf(mem_part, sizeof mem_part, "memory locked");
    } else {
        snprintf(mem_part, sizeof mem_part,
                 "memory not locked (mlockall %s: needs CAP_IPC_LOCK or RLIMIT_MEMLOCK unlimited): "
                 "page faults may delay ticks under memory load", strerrorname_np(mem_err));
    }
    fprintf(stderr, "flexarm-fw: realtime: %s; %s\n", sched_part, mem_part);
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
    bool realtime = false;
    unsigned long rt_prio = 80;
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
        } else if (strcmp(a, "--realtime") == 0) {
            realtime = true;
        } else if (strcmp(a, "--rt-priority") == 0 && v) {
            if (fw_uint(v, 1, 99, &rt_prio) != 0) {
                fprintf(stderr, "flexarm-fw: error: --rt-priority must be 1..99, got '%s'\n", v);
                return 2;
            }
            i++;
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
    if (realtime && cfg.lockstep) {
        fprintf(stderr, "flexarm-fw: error: --realtime and --lockstep exclude each other "
                        "(lockstep has no timer to keep)\n");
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
    if (realtime) {
        fw_realtime((int)rt_prio);
    }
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
    hal_tick_timing_t tm;
    (void)hal_tick_timing(&tm);
    fprintf(stderr,
            "flexarm-fw: stopped after %u ticks: faults 0x%04x, e2e ok %u repeated %u lost-some %u "
            "wrong %u, deadline misses %u, overruns %u, late ticks <50us %u <100us %u <200us %u "
            "<500us %u <1ms %u >=1 tick %u, max lateness %u us, ticks past their deadline %u, "
            "last tick index %u\n",
            (unsigned)fw_node.ticks, (unsigned)node_faults(&fw_node), (unsigned)fw_node.e2e.n[E2E_OK],
            (unsigned)fw_node.e2e.n[E2E_REPEATED], (unsigned)fw_node.e2e.n[E2E_LOST_SOME],
            (unsigned)fw_node.e2e.n[E2E_WRONG], (unsigned)fw_node.deadline_miss,
            (unsigned)fw_node.overruns, (unsigned)tm.late[0], (unsigned)tm.late[1],
            (unsigned)tm.late[2], (unsigned)tm.late[3], (unsigned)tm.late[4], (unsigned)tm.late[5],
            (unsigned)tm.late_max_us, (unsigned)tm.deadline_miss, (unsigned)fw_node.tick);
    hal_linux_close();
    return 0;
}
