#include "superv.h"

void sup_init(sup_t *s)
{
    for (unsigned j = 0; j < SUP_JOINTS; j++) {
        s->miss[j] = 0;
    }
    s->faults = 0;
}

uint16_t sup_step(sup_t *s, uint32_t good_mask, uint32_t joints, uint32_t miss_limit)
{
    for (unsigned j = 0; j < SUP_JOINTS && j < joints; j++) {
        if ((good_mask >> j) & 1u) {
            s->miss[j] = 0;
        } else {
            if (s->miss[j] < 0xFFFFFFFFu) {
                s->miss[j]++;
            }
            if (s->miss[j] >= miss_limit) {
                s->faults = (uint16_t)(s->faults | SUP_F_SENSOR(j));
            }
        }
    }
    return s->faults;
}

void sup_raise(sup_t *s, uint16_t bits)
{
    s->faults = (uint16_t)(s->faults | bits);
}

void sup_clear(sup_t *s, uint16_t mask)
{
    for (unsigned j = 0; j < SUP_JOINTS; j++) {
        if (mask & SUP_F_SENSOR(j)) {
            s->miss[j] = 0;
        }
    }
    s->faults = (uint16_t)(s->faults & (uint16_t)~mask);
}

bool sup_safe_state(const sup_t *s)
{
    return (s->faults & SUP_F_SAFE_MASK) != 0u;
}
