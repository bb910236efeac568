#include "pstore.h"

#include "crc.h"
#include "hal.h"

/* every port offers records of at least 1024 bytes (hal.h): the stored entries (not the
 * whole table) must fit; a stored parameter more than the room left breaks the build */
typedef char pst_record_fits_1024[(PST_RECORD_BYTES <= 1024u) ? 1 : -1];

static void pst_put32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static uint32_t pst_get32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

void pst_encode(uint8_t buf[PST_RECORD_BYTES], uint32_t seq, const int32_t value[PRM_COUNT])
{
    pst_put32(buf, PST_MAGIC);
    pst_put32(buf + 4, PRM_SCHEMA_CRC);
    pst_put32(buf + 8, seq);
    pst_put32(buf + 12, PRM_STORED_COUNT);
    for (unsigned k = 0; k < PRM_STORED_COUNT; k++) {
        pst_put32(buf + 16 + 4 * k, (uint32_t)value[prm_stored[k]]);
    }
    pst_put32(buf + PST_RECORD_BYTES - 4, crc_32(buf, PST_RECORD_BYTES - 4));
}

int pst_decode(const uint8_t buf[PST_RECORD_BYTES], uint32_t *seq, int32_t value[PRM_COUNT])
{
    if (pst_get32(buf) != PST_MAGIC || pst_get32(buf + 4) != PRM_SCHEMA_CRC ||
        pst_get32(buf + 12) != PRM_STORED_COUNT || pst_get32(buf + 8) == 0u ||
        pst_get32(buf + PST_RECORD_BYTES - 4) != crc_32(buf, PST_RECORD_BYTES - 4)) {
        return PST_ENONE;
    }
    *seq = pst_get32(buf + 8);
    if (value != NULL) {
        for (unsigned k = 0; k < PRM_STORED_COUNT; k++) {
            value[prm_stored[k]] = (int32_t)pst_get32(buf + 16 + 4 * k);
        }
    }
    return PST_OK;
}

static bool pst_erased(const uint8_t *buf)
{
    for (unsigned i = 0; i < PST_RECORD_BYTES; i++) {
        if (buf[i] != 0xFFu) {
            return false;
        }
    }
    return true;
}

int pst_load(pst_t *ps, int32_t value[PRM_COUNT])
{
    static uint8_t buf[PST_RECORD_BYTES];
    uint32_t best_seq = 0;
    int32_t best = -1;
    bool io_error = false;
    bool refused = false;
    for (uint32_t r = 0; r < HAL_STORAGE_RECORDS; r++) {
        uint32_t seq;
        if (hal_storage_read(r, 0, buf, PST_RECORD_BYTES) != HAL_OK) {
            io_error = true;
            continue;
        }
        if (pst_decode(buf, &seq, NULL) != PST_OK) {
            refused = refused || !pst_erased(buf);
        } else if (best < 0 || (int32_t)(seq - best_seq) > 0) {
            best_seq = seq;
            best = (int32_t)r;
        }
    }
    if (best < 0) {
        ps->seq = 0;
        ps->newest = -1;
        return io_error ? PST_EIO : (refused ? PST_EREFUSED : PST_ENONE);
    }
    if (hal_storage_read((uint32_t)best, 0, buf, PST_RECORD_BYTES) != HAL_OK ||
        pst_decode(buf, &best_seq, value) != PST_OK) {
        return PST_EIO;
    }
    ps->seq = best_seq;
    ps->newest = best;
    return PST_OK;
}

int pst_save(pst_t *ps, const int32_t value[PRM_COUNT])
{
    static uint8_t buf[PST_RECORD_BYTES];
    uint32_t target = (ps->newest == 0) ? 1u : 0u;
    uint32_t seq = ps->seq + 1u;
    if (seq == 0u) {
        seq = 1u;
    }
    pst_encode(buf, seq, value);
    if (hal_storage_erase(target) != HAL_OK ||
        hal_storage_write(target, 0, buf, PST_RECORD_BYTES) != HAL_OK) {
        return PST_EIO;
    }
    ps->seq = seq;
    ps->newest = (int32_t)target;
    return PST_OK;
}
