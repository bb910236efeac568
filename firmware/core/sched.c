/* sched.c - mode table over the elbow angle; contract in sched.h. */
#include "sched.h"

#include <stddef.h>

#include "fx.h"

sched_status_t sched_check(const sched_table_t *t)
{
    uint32_t k;
    uint32_t m;

    if (t->points == 0u) {
        return SCHED_OK;
    }
    if (t->points < 2u || t->points > SCHED_MAX_POINTS || t->parts < 1u || t->parts > SCHED_MAX_PARTS) {
        return SCHED_E_POINTS;
    }
    for (k = 0; k < t->points; k++) {
        if (t->elbow_q27[k] < 0 || t->elbow_q27[k] > SCHED_PI_Q27 ||
            (k > 0u && t->elbow_q27[k] <= t->elbow_q27[k - 1u])) {
            return SCHED_E_ORDER;
        }
    }
    for (m = 0; m < SCHED_MODES; m++) {
        bool used = t->mode[0][m].freq_q16 > 0u;
        if (m == 0u && !used) {
            return SCHED_E_SLOTS;
        }
        for (k = 1; k < t->points; k++) {
            if ((t->mode[k][m].freq_q16 > 0u) != used) {
                return SCHED_E_SLOTS;
            }
        }
    }
    return SCHED_OK;
}

int32_t sched_elbow(int32_t theta1_q27)
{
    int64_t a = theta1_q27 < 0 ? -(int64_t)theta1_q27 : (int64_t)theta1_q27;
    int64_t e = (int64_t)SCHED_PI_Q27 - a;
    return e < 0 ? 0 : (int32_t)e;
}

/* a + w (b - a), w in Q30 [0, 2^30], rounded */
static int64_t sched_lerp(int64_t a, int64_t b, int64_t w_q30)
{
    return a + fx_rshift_round64((b - a) * w_q30, 30u);
}

uint32_t sched_modes_at(const sched_table_t *t, int32_t elbow_q27, uint32_t mask, shaper_mode_t *out)
{
    uint32_t k = 0u;
    int64_t w = 0;
    uint32_t n = 0u;
    uint32_t m;

    if (t->points == 0u) {
        return 0u;
    }
    if (elbow_q27 >= t->elbow_q27[t->points - 1u]) {
        k = t->points - 1u; /* held at the last breakpoint */
    } else if (elbow_q27 > t->elbow_q27[0]) {
        while (elbow_q27 >= t->elbow_q27[k + 1u]) {
            k++;
        }
        /* e_k <= e < e_k+1: w = (e - e_k) / (e_k+1 - e_k) in Q30 */
        w = (((int64_t)elbow_q27 - t->elbow_q27[k]) << 30) / ((int64_t)t->elbow_q27[k + 1u] - t->elbow_q27[k]);
    }
    for (m = 0; m < SCHED_MODES; m++) {
        const shaper_mode_t *a = &t->mode[k][m];
        if (((mask >> m) & 1u) == 0u || a->freq_q16 == 0u) {
            continue;
        }
        if (w == 0) {
            out[n] = *a;
        } else {
            const shaper_mode_t *b = &t->mode[k + 1u][m];
            out[n].freq_q16 = (uint32_t)sched_lerp(a->freq_q16, b->freq_q16, w);
            out[n].zeta_q30 = (int32_t)sched_lerp(a->zeta_q30, b->zeta_q30, w);
        }
        n++;
    }
    return n;
}

uint32_t sched_impulses(const sched_table_t *t, shaper_type_t type, uint32_t n, uint32_t mask)
{
    uint32_t per = 0u;
    uint64_t count = 1u;
    uint32_t m;

    if (!shaper_type_info(type, &per, NULL)) {
        return UINT32_MAX;
    }
    if (per == 0u) {
        per = n;
    }
    for (m = 0; m < SCHED_MODES; m++) {
        if (((mask >> m) & 1u) != 0u && t->points > 0u && t->mode[0][m].freq_q16 > 0u) {
            count *= per;
            if (count > UINT32_MAX) {
                return UINT32_MAX;
            }
        }
    }
    return (uint32_t)count;
}
