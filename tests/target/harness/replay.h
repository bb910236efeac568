/*
 * Replay harness shared by the host build and the QEMU target build: reads recorded
 * inputs, steps one scenario per tick and writes every output word. The host run and
 * the target run of the same input file must produce byte-identical output files.
 *
 * Input file (little-endian 32-bit words):
 *   'FXRI' (0x49525846), version 1, scenario id, ticks, words per tick (= scenario n_in),
 *   config word count, config words..., then ticks x n_in input words.
 * Output file: 'FXRO' (0x4F525846), scenario id, ticks, n_out, then ticks x n_out words.
 * Cost file (target only): two uint32 per tick, the SysTick counts spent in the
 * scenario's prepare (requests arriving at that tick: moves, parameter writes) and in
 * its step (the per-tick control function).
 */
#ifndef FLEXARM_REPLAY_H
#define FLEXARM_REPLAY_H

#include <stddef.h>
#include <stdint.h>

#define REPLAY_IN_MAGIC  0x49525846u
#define REPLAY_OUT_MAGIC 0x4F525846u
#define REPLAY_VERSION   1u
#define REPLAY_MAX_WORDS 64u     /* per tick, in and out */
#define REPLAY_MAX_CFG   1024u

typedef struct {
    uint32_t id;
    const char *name;
    uint32_t n_in;
    uint32_t n_out;
    /* Configure from cfg[0..n_cfg-1]; 0 = ok. */
    int (*init)(const int32_t *cfg, uint32_t n_cfg);
    /* Requests of tick k (moves, mode and parameter changes), before the step; NULL if none. */
    void (*prepare)(uint32_t tick);
    /* One control tick: inputs of tick k to outputs of tick k. */
    void (*step)(uint32_t tick, const int32_t *in, int32_t *out);
} replay_scenario_t;

typedef struct {
    size_t (*read)(void *ctx, void *buf, size_t len);           /* bytes read */
    int (*write)(void *ctx, const void *buf, size_t len);       /* 0 = ok */
    void (*cost_start)(void *ctx);                              /* NULL on the host */
    void (*cost_stop)(void *ctx, uint32_t tick);                /* one cost per call */
    void *ctx;
} replay_io_t;

/* The scenario table (replay_scenarios.c). */
const replay_scenario_t *replay_find(uint32_t id);

/* Runs one input stream to its output stream. 0 = ok; else a negative error:
 * -1 bad header, -2 unknown scenario, -3 init refused, -4 short input, -5 write failed. */
int replay_run(const replay_io_t *io);

#endif
