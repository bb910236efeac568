/*
 * QEMU side of the replay: reads replay.in, writes replay.out and replay.cost (SysTick
 * counts per step) in QEMU's working directory. With -icount shift=0 one instruction is
 * 1 ns of virtual time and the mps2 SysTick (processor clock, 25 MHz) counts every 40 ns,
 * so one count = 40 instructions.
 *
 * Before the replay it measures a calibration loop of known length and prints it, so
 * the test can check that the count-to-instruction scale holds.
 */
#include "replay.h"
#include "semihost.h"

#define MT_SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define MT_SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define MT_SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define MT_COST_BUF 512u

typedef struct {
    int32_t in;
    int32_t out;
    int32_t cost;
    uint32_t start;
    uint32_t costs[MT_COST_BUF];
    uint32_t n_costs;
    int cost_error;
} main_target_t;

static uint32_t main_target_now(void)
{
    return MT_SYST_CVR;
}

static size_t main_target_read(void *ctx, void *buf, size_t len)
{
    main_target_t *t = ctx;
    size_t got = 0;
    while (got < len) {
        size_t n = semihost_read(t->in, (uint8_t *)buf + got, len - got);
        if (n == 0u) {
            break;
        }
        got += n;
    }
    return got;
}

static int main_target_write(void *ctx, const void *buf, size_t len)
{
    return semihost_write(((main_target_t *)ctx)->out, buf, len);
}

static void main_target_flush_costs(main_target_t *t)
{
    if (t->n_costs > 0u && semihost_write(t->cost, t->costs, t->n_costs * 4u) != 0) {
        t->cost_error = 1;
    }
    t->n_costs = 0u;
}

static void main_target_cost_start(void *ctx)
{
    ((main_target_t *)ctx)->start = main_target_now();
}

static void main_target_cost_stop(void *ctx, uint32_t tick)
{
    uint32_t end = main_target_now();
    main_target_t *t = ctx;
    (void)tick;
    t->costs[t->n_costs++] = (t->start - end) & 0x00FFFFFFu;   /* counts down, 24 bits */
    if (t->n_costs == MT_COST_BUF) {
        main_target_flush_costs(t);
    }
}

/* 10000 iterations of a 4-instruction loop (subs, nop, nop, bne) between two reads. */
static uint32_t main_target_calibrate(void)
{
    uint32_t start = main_target_now();
    uint32_t n = 10000u;
    __asm__ volatile("1: subs %0, %0, #1\n\t nop\n\t nop\n\t bne 1b" : "+r"(n) : : "cc");
    uint32_t end = main_target_now();
    return (start - end) & 0x00FFFFFFu;
}

int main(void)
{
    static main_target_t t;
    MT_SYST_CSR = 0u;
    MT_SYST_RVR = 0x00FFFFFFu;
    MT_SYST_CVR = 0u;
    MT_SYST_CSR = 5u;                      /* enable, processor clock, no interrupt */
    while (MT_SYST_CVR == 0u) {
    }
    semihost_put_u32("calibration-counts-40000-insns", main_target_calibrate());

    t.in = semihost_open("replay.in", 0);
    t.out = semihost_open("replay.out", 1);
    t.cost = semihost_open("replay.cost", 1);
    if (t.in < 0 || t.out < 0 || t.cost < 0) {
        semihost_puts("replay: cannot open replay.in / replay.out / replay.cost\n");
        return 1;
    }
    replay_io_t io = { main_target_read, main_target_write, main_target_cost_start,
                       main_target_cost_stop, &t };
    int r = replay_run(&io);
    main_target_flush_costs(&t);
    semihost_close(t.in);
    semihost_close(t.out);
    semihost_close(t.cost);
    if (r != 0 || t.cost_error) {
        semihost_put_u32("replay: failed, code (negated)", (uint32_t)(-r));
        return 1;
    }
    semihost_puts("replay: done\n");
    return 0;
}
