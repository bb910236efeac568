#include "superv.h"

void sup_init(sup_t *s)
{
    for (unsigned j = 0; j < SUP_JOINTS; j++) {
        s->miss[j] = 0;
        s->cause[j] = SUP_BAD_MISSING;
        s->noted[j] = SUP_BAD_MISSING;
    }
    s->faults = 0;
    s->bad_enc_jump = 0;
    s->bad_accel = 0;
    for (unsigned b = 0; b < 16u; b++) {
        s->latched_at[b] = 0;
    }
    s->tick = 0;
}

void sup_note(sup_t *s, unsigned j, sup_bad_t cause)
{
    if (j < SUP_JOINTS) {
        s->cause[j] = (uint8_t)cause;
        s->noted[j] = (uint8_t)cause;
    }
}

static uint16_t sup_bit_of(unsigned j, uint8_t cause)
{
    switch (cause) {
    case SUP_BAD_ENC_JUMP:
        return SUP_F_ENC_JUMP(j);
    case SUP_BAD_ACCEL:
        return SUP_F_ACCEL(j);
    default:
        return SUP_F_SENSOR(j);
    }
}

void sup_raise(sup_t *s, uint16_t bits)
{
    uint16_t fresh = (uint16_t)(bits & ~s->faults);
    for (unsigned b = 0; b < 16u; b++) {
        if ((fresh >> b) & 1u) {
            s->latched_at[b] = s->tick;
        }
    }
    s->faults = (uint16_t)(s->faults | bits);
}

uint16_t sup_step_at(sup_t *s, uint32_t tick, uint32_t good_mask, uint32_t joints,
                     uint32_t miss_limit)
{
    s->tick = tick;
    for (unsigned j = 0; j < SUP_JOINTS && j < joints; j++) {
        if ((good_mask >> j) & 1u) {
            s->miss[j] = 0;
            s->cause[j] = SUP_BAD_MISSING;
        } else {
            if (s->noted[j] == SUP_BAD_ENC_JUMP) {
                s->bad_enc_jump++;
            } else if (s->noted[j] == SUP_BAD_ACCEL) {
                s->bad_accel++;
            }
            s->noted[j] = SUP_BAD_MISSING;
            if (s->miss[j] < 0xFFFFFFFFu) {
                s->miss[j]++;
            }
            if (s->miss[j] >= miss_limit) {
                sup_raise(s, sup_bit_of(j, s->cause[j]));
            }
        }
    }
    return s->faults;
}

void sup_skip_at(sup_t *s, uint32_t tick, uint32_t skipped, uint32_t joints, uint32_t miss_limit)
{
    s->tick = tick;
    for (unsigned j = 0; j < SUP_JOINTS && j < joints; j++) {
        s->miss[j] = skipped > 0xFFFFFFFFu - s->miss[j] ? 0xFFFFFFFFu : s->miss[j] + skipped;
        if (skipped > 0u && s->miss[j] >= miss_limit) {
            sup_raise(s, sup_bit_of(j, s->cause[j]));
        }
    }
}

uint16_t sup_step(sup_t *s, uint32_t good_mask, uint32_t joints, uint32_t miss_limit)
{
    return sup_step_at(s, s->tick + 1u, good_mask, joints, miss_limit);
}

void sup_clear(sup_t *s, uint16_t mask)
{
    for (unsigned j = 0; j < SUP_JOINTS; j++) {
        if (mask & (SUP_F_SENSOR(j) | SUP_F_ENC_JUMP(j) | SUP_F_ACCEL(j))) {
            s->miss[j] = 0;
        }
    }
    s->faults = (uint16_t)(s->faults & (uint16_t)~mask);
}

bool sup_safe_state(const sup_t *s)
{
    return (s->faults & SUP_F_SAFE_MASK) != 0u;
}
