/*
 * Host shared library of the replay scenarios (build/target/harness/libreplay.so), for
 * recording closed-loop runs from Python: the plant is stepped against exactly the
 * scenario code that is later replayed on the host and under QEMU.
 */
#include "replay.h"

int replay_lib_init(uint32_t id, const int32_t *cfg, uint32_t n_cfg);
int replay_lib_step(uint32_t id, uint32_t tick, const int32_t *in, int32_t *out);

int replay_lib_init(uint32_t id, const int32_t *cfg, uint32_t n_cfg)
{
    const replay_scenario_t *sc = replay_find(id);
    return sc == 0 ? -2 : sc->init(cfg, n_cfg);
}

int replay_lib_step(uint32_t id, uint32_t tick, const int32_t *in, int32_t *out)
{
    const replay_scenario_t *sc = replay_find(id);
    if (sc == 0) {
        return -2;
    }
    if (sc->prepare != 0) {
        sc->prepare(tick);
    }
    sc->step(tick, in, out);
    return 0;
}
