#include "e2e.h"

#include "crc.h"

uint8_t e2e_crc(uint16_t id, const uint8_t *data, uint8_t len)
{
    uint8_t idb[2];
    idb[0] = (uint8_t)(id & 0xFFu);
    idb[1] = (uint8_t)(id >> 8);
    uint8_t s = crc_8_j1850_update(CRC_8_J1850_INIT, idb, 2);
    s = crc_8_j1850_update(s, data + 1, (size_t)(len - 1u));
    return (uint8_t)(s ^ CRC_8_J1850_XOROUT);
}

void e2e_protect(uint16_t id, uint8_t *data, uint8_t len, uint32_t counter)
{
    data[1] = (uint8_t)((data[1] & 0xF0u) | (counter % E2E_COUNTER_MOD));
    data[0] = e2e_crc(id, data, len);
}

uint8_t e2e_counter(const uint8_t *data)
{
    return (uint8_t)(data[1] & 0x0Fu);
}

void e2e_rx_init(e2e_rx_t *rx)
{
    rx->last = 0;
    rx->seen = false;
}

e2e_class_t e2e_check(e2e_rx_t *rx, uint16_t id, const uint8_t *data, uint8_t len,
                      uint8_t expected_len, uint8_t max_delta, e2e_cause_t *cause)
{
    e2e_cause_t why = E2E_CAUSE_NONE;
    e2e_class_t cls;
    if (len != expected_len || len < 2u) {
        why = E2E_CAUSE_LENGTH;
        cls = E2E_WRONG;
    } else if (e2e_crc(id, data, len) != data[0]) {
        why = E2E_CAUSE_CRC;
        cls = E2E_WRONG;
    } else {
        uint8_t c = e2e_counter(data);
        if (c >= E2E_COUNTER_MOD) {
            why = E2E_CAUSE_COUNTER;
            cls = E2E_WRONG;
        } else if (!rx->seen) {
            rx->seen = true;
            rx->last = c;
            cls = E2E_OK;
        } else {
            uint8_t delta = (uint8_t)((c + E2E_COUNTER_MOD - rx->last) % E2E_COUNTER_MOD);
            if (delta == 0u) {
                cls = E2E_REPEATED;
            } else if (delta == 1u) {
                cls = E2E_OK;
            } else if (delta <= max_delta) {
                cls = E2E_LOST_SOME;
            } else {
                why = E2E_CAUSE_COUNTER;
                cls = E2E_WRONG;
            }
            if (delta != 0u) {
                rx->last = c;
            }
        }
    }
    if (cause != NULL) {
        *cause = why;
    }
    return cls;
}

void e2e_count(e2e_counts_t *counts, e2e_class_t cls, e2e_cause_t cause)
{
    counts->n[cls]++;
    if (cause == E2E_CAUSE_LENGTH) {
        counts->bad_length++;
    } else if (cause == E2E_CAUSE_CRC) {
        counts->bad_crc++;
    } else if (cause == E2E_CAUSE_COUNTER) {
        counts->bad_counter++;
    } else if (cause == E2E_CAUSE_VALUE) {
        counts->bad_value++;
    }
}
