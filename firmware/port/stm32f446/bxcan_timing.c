/* Pure bit-timing arithmetic, kept apart from the register code so the host tests it. */
#include "bxcan.h"

bool bxcan_timing_compute(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing_t *out)
{
    bool found = false;
    uint32_t best_err = 0xFFFFFFFFu;
    if (bitrate == 0u || out == 0) {
        return false;
    }
    for (uint32_t ntq = 25u; ntq >= 8u; ntq--) {
        uint64_t per_bit = (uint64_t)bitrate * ntq;
        if ((uint64_t)pclk_hz % per_bit != 0u) {
            continue;
        }
        uint64_t brp = (uint64_t)pclk_hz / per_bit;
        if (brp < 1u || brp > 1024u) {
            continue;
        }
        /* sample point tq count nearest to 7/8 of the bit (sync segment included) */
        uint32_t sp_tq = (ntq * 7u + 4u) / 8u;
        uint32_t tseg1 = sp_tq - 1u;
        uint32_t tseg2 = ntq - sp_tq;
        if (tseg1 < 1u || tseg1 > 16u || tseg2 < 1u || tseg2 > 8u) {
            continue;
        }
        uint32_t sample = sp_tq * 1000u / ntq;
        uint32_t err = sample > 875u ? sample - 875u : 875u - sample;
        if (err < best_err) {   /* strict: on a tie the larger ntq (seen first) stays */
            best_err = err;
            out->brp = (uint16_t)brp;
            out->tseg1 = (uint8_t)tseg1;
            out->tseg2 = (uint8_t)tseg2;
            out->sjw = (uint8_t)(tseg2 < 4u ? tseg2 : 4u);
            out->sample_permille = (uint16_t)sample;
            found = true;
        }
    }
    return found;
}
