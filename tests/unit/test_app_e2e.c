/* CRC-8 SAE J1850 / CRC-32 test vectors and E2E receive classification. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "crc.h"
#include "e2e.h"

/* AUTOSAR SWS CRC Library, 8-bit SAE J1850 check values */
static void test_crc8_vectors(void **state)
{
    (void)state;
    static const uint8_t v1[] = {0x00, 0x00, 0x00, 0x00};
    static const uint8_t v2[] = {0xF2, 0x01, 0x83};
    static const uint8_t v3[] = {0x0F, 0xAA, 0x00, 0x55};
    static const uint8_t v4[] = {0x00, 0xFF, 0x55, 0x11};
    static const uint8_t v5[] = {0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF};
    static const uint8_t v6[] = {0x92, 0x6B, 0x55};
    static const uint8_t v7[] = {0xFF, 0xFF, 0xFF, 0xFF};
    static const uint8_t check[] = "123456789";
    assert_int_equal(crc_8_j1850(v1, sizeof v1), 0x59);
    assert_int_equal(crc_8_j1850(v2, sizeof v2), 0x37);
    assert_int_equal(crc_8_j1850(v3, sizeof v3), 0x79);
    assert_int_equal(crc_8_j1850(v4, sizeof v4), 0xB8);
    assert_int_equal(crc_8_j1850(v5, sizeof v5), 0xCB);
    assert_int_equal(crc_8_j1850(v6, sizeof v6), 0x8C);
    assert_int_equal(crc_8_j1850(v7, sizeof v7), 0x74);
    assert_int_equal(crc_8_j1850(check, 9), 0x4B);
    /* incremental = one shot */
    uint8_t s = crc_8_j1850_update(CRC_8_J1850_INIT, v5, 4);
    s = crc_8_j1850_update(s, v5 + 4, 5);
    assert_int_equal(s ^ CRC_8_J1850_XOROUT, 0xCB);
}

static void test_crc32_vector(void **state)
{
    (void)state;
    static const uint8_t check[] = "123456789";
    assert_int_equal(crc_32(check, 9), 0xCBF43926u);
}

static void test_e2e_crc_covers_id_and_payload(void **state)
{
    (void)state;
    uint8_t d[8] = {0, 0, 1, 2, 3, 4, 5, 6};
    e2e_protect(0x181, d, 8, 3);
    assert_int_equal(d[1] & 0x0F, 3);
    /* CRC = J1850 over id lo, id hi, bytes 1..7 */
    uint8_t buf[9] = {0x81, 0x01, d[1], 1, 2, 3, 4, 5, 6};
    assert_int_equal(d[0], crc_8_j1850(buf, 9));
    /* same payload under another id: different CRC */
    assert_int_not_equal(e2e_crc(0x182, d, 8), d[0]);
    /* every single-bit flip in bytes 1..7 is detected */
    for (unsigned byte = 1; byte < 8; byte++) {
        for (unsigned bit = 0; bit < 8; bit++) {
            d[byte] ^= (uint8_t)(1u << bit);
            assert_int_not_equal(e2e_crc(0x181, d, 8), d[0]);
            d[byte] ^= (uint8_t)(1u << bit);
        }
    }
    /* counters wrap mod 15 */
    e2e_protect(0x181, d, 8, 15);
    assert_int_equal(e2e_counter(d), 0);
    e2e_protect(0x181, d, 8, 29);
    assert_int_equal(e2e_counter(d), 14);
}

static e2e_class_t rx(e2e_rx_t *st, uint32_t counter, uint8_t maxd, e2e_cause_t *cause)
{
    uint8_t d[8] = {0, 0, 9, 9, 9, 9, 9, 9};
    e2e_protect(0x181, d, 8, counter);
    return e2e_check(st, 0x181, d, 8, 8, maxd, cause);
}

static void test_e2e_classification(void **state)
{
    (void)state;
    e2e_rx_t st;
    e2e_cause_t cause;
    e2e_counts_t cnt = {{0, 0, 0, 0}, 0, 0, 0, 0};
    e2e_rx_init(&st);
    assert_int_equal(rx(&st, 5, 2, &cause), E2E_OK);   /* first frame */
    e2e_count(&cnt, E2E_OK, cause);
    assert_int_equal(rx(&st, 6, 2, &cause), E2E_OK);
    assert_int_equal(rx(&st, 6, 2, &cause), E2E_REPEATED);
    assert_int_equal(cause, E2E_CAUSE_NONE);
    assert_int_equal(rx(&st, 8, 2, &cause), E2E_LOST_SOME);  /* one lost */
    assert_int_equal(rx(&st, 12, 2, &cause), E2E_WRONG);     /* jump of 4 */
    assert_int_equal(cause, E2E_CAUSE_COUNTER);
    e2e_count(&cnt, E2E_WRONG, cause);
    assert_int_equal(rx(&st, 13, 2, &cause), E2E_OK);        /* resynchronised */
    assert_int_equal(rx(&st, 14, 2, &cause), E2E_OK);
    assert_int_equal(rx(&st, 15, 2, &cause), E2E_OK);        /* 15 -> counter 0, wrap */
    /* counter value 15 is never valid */
    uint8_t d[8] = {0, 0x0F, 1, 1, 1, 1, 1, 1};
    d[0] = e2e_crc(0x181, d, 8);
    assert_int_equal(e2e_check(&st, 0x181, d, 8, 8, 2, &cause), E2E_WRONG);
    assert_int_equal(cause, E2E_CAUSE_COUNTER);
    /* bad CRC and bad length are wrong and do not move the state */
    uint8_t g[8] = {0, 0, 1, 1, 1, 1, 1, 1};
    e2e_protect(0x181, g, 8, 1);
    g[0] ^= 0x01;
    assert_int_equal(e2e_check(&st, 0x181, g, 8, 8, 2, &cause), E2E_WRONG);
    assert_int_equal(cause, E2E_CAUSE_CRC);
    e2e_count(&cnt, E2E_WRONG, cause);
    g[0] ^= 0x01;
    assert_int_equal(e2e_check(&st, 0x181, g, 7, 8, 2, &cause), E2E_WRONG);
    assert_int_equal(cause, E2E_CAUSE_LENGTH);
    e2e_count(&cnt, E2E_WRONG, cause);
    assert_int_equal(e2e_check(&st, 0x181, g, 8, 8, 2, &cause), E2E_OK);  /* 0 -> 1 */
    assert_int_equal(cnt.n[E2E_OK], 1);
    assert_int_equal(cnt.n[E2E_WRONG], 3);
    assert_int_equal(cnt.bad_crc, 1);
    assert_int_equal(cnt.bad_length, 1);
    assert_int_equal(cnt.bad_counter, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc8_vectors),
        cmocka_unit_test(test_crc32_vector),
        cmocka_unit_test(test_e2e_crc_covers_id_and_payload),
        cmocka_unit_test(test_e2e_classification),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
