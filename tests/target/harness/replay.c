#include "replay.h"

static int replay_read_words(const replay_io_t *io, int32_t *w, uint32_t n)
{
    size_t want = (size_t)n * 4u;
    return io->read(io->ctx, w, want) == want ? 0 : -1;
}

int replay_run(const replay_io_t *io)
{
    static int32_t cfg[REPLAY_MAX_CFG];
    int32_t in[REPLAY_MAX_WORDS];
    int32_t out[REPLAY_MAX_WORDS];
    int32_t head[6];
    if (replay_read_words(io, head, 6u) != 0 || (uint32_t)head[0] != REPLAY_IN_MAGIC
        || (uint32_t)head[1] != REPLAY_VERSION || (uint32_t)head[5] > REPLAY_MAX_CFG) {
        return -1;
    }
    const replay_scenario_t *sc = replay_find((uint32_t)head[2]);
    uint32_t ticks = (uint32_t)head[3];
    if (sc == 0 || sc->n_in != (uint32_t)head[4] || sc->n_in > REPLAY_MAX_WORDS
        || sc->n_out > REPLAY_MAX_WORDS) {
        return -2;
    }
    if (replay_read_words(io, cfg, (uint32_t)head[5]) != 0) {
        return -1;
    }
    if (sc->init(cfg, (uint32_t)head[5]) != 0) {
        return -3;
    }
    int32_t ohead[4] = { (int32_t)REPLAY_OUT_MAGIC, (int32_t)sc->id, (int32_t)ticks, (int32_t)sc->n_out };
    if (io->write(io->ctx, ohead, sizeof ohead) != 0) {
        return -5;
    }
    for (uint32_t k = 0; k < ticks; k++) {
        if (replay_read_words(io, in, sc->n_in) != 0) {
            return -4;
        }
        if (io->cost_start != 0) {
            io->cost_start(io->ctx);
        }
        if (sc->prepare != 0) {
            sc->prepare(k);
        }
        if (io->cost_stop != 0) {
            io->cost_stop(io->ctx, k);
        }
        if (io->cost_start != 0) {
            io->cost_start(io->ctx);
        }
        sc->step(k, in, out);
        if (io->cost_stop != 0) {
            io->cost_stop(io->ctx, k);
        }
        if (io->write(io->ctx, out, (size_t)sc->n_out * 4u) != 0) {
            return -5;
        }
    }
    return 0;
}
