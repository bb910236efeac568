/* Driver for `make bench` (callgrind): runs one core kernel over N samples.
 *   bench_core_driver butter N   8th-order 7 Hz / 1 kHz Butterworth (two-link design)
 *   bench_core_driver shaper N   ZVD x ZVD shaper of the two-link modes (9 impulses)
 *   bench_core_driver traj N     De Luca-Siciliano cycloid profile (90 deg in 2 s), one eval per tick
 *   bench_core_driver q31trunc N the same Butterworth coefficients in the common
 *                                truncating DF-I kernel (no error feedback), for comparison
 * The instruction count per sample is the difference of two runs divided by the
 * difference of their N, so set-up and process start cancel out. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "butter.h"
#include "shaper.h"
#include "traj.h"

static butter_t g_f;

/* the usual embedded DF-I (CMSIS q31 style, postShift 1): int64 sum, truncating shift */
static int32_t q31trunc_step(const butter_sos_t *s, uint32_t ns, int32_t st[][4], int32_t x)
{
    uint32_t i;
    for (i = 0; i < ns; i++) {
        int64_t acc = (int64_t)s[i].b0 * x + (int64_t)s[i].b1 * st[i][0] + (int64_t)s[i].b2 * st[i][1] -
                      (int64_t)s[i].a1 * st[i][2] - (int64_t)s[i].a2 * st[i][3];
        int32_t y = (int32_t)(acc >> 30);
        st[i][1] = st[i][0];
        st[i][0] = x;
        st[i][3] = st[i][2];
        st[i][2] = y;
        x = y;
    }
    return x;
}
static shaper_t g_s;

int main(int argc, char **argv)
{
    uint32_t n;
    uint32_t k;
    uint32_t seed = 1u;
    int64_t sink = 0;

    if (argc != 3) {
        fprintf(stderr, "usage: %s butter|shaper N\n", argv[0]);
        return 2;
    }
    n = (uint32_t)strtoul(argv[2], NULL, 10);
    if (strcmp(argv[1], "butter") == 0) {
        butter_init(&g_f, 0);
        if (butter_configure(&g_f, 8u, 7u * 65536u, 1000u) != BUTTER_OK) {
            return 1;
        }
        for (k = 0; k < n; k++) {
            seed = seed * 1103515245u + 12345u;
            sink += butter_step(&g_f, (int32_t)(seed >> 3) - (1 << 28));
        }
    } else if (strcmp(argv[1], "shaper") == 0) {
        shaper_mode_t m[2] = {{70124u, 118111601}, {152699u, 69793218}};
        shaper_init(&g_s, 0);
        if (shaper_configure(&g_s, SHAPER_NIMPULSE, m, 2u, 3u, 1000u) != SHAPER_OK) {
            return 1;
        }
        for (k = 0; k < n; k++) {
            sink += shaper_step(&g_s, (int32_t)k);
        }
    } else if (strcmp(argv[1], "traj") == 0) {
        traj_t t;
        traj_point_t pt;
        if (traj_init(&t, TRAJ_CYCLOID, 0u, 0x7FFFFFFFu, 1000u, 0, 210828714) != TRAJ_OK) {
            return 1;
        }
        for (k = 0; k < n; k++) {
            traj_eval(&t, k * 1000u, &pt);
            sink += pt.pos_q27 + pt.vel_q24 + pt.acc_q20;
        }
    } else if (strcmp(argv[1], "q31trunc") == 0) {
        int32_t st[BUTTER_MAX_SECTIONS][4];
        butter_sos_t sos[BUTTER_MAX_SECTIONS];
        uint32_t ns;
        memset(st, 0, sizeof st);
        if (butter_design(sos, &ns, 8u, 7u * 65536u, 1000u) != BUTTER_OK) {
            return 1;
        }
        for (k = 0; k < n; k++) {
            seed = seed * 1103515245u + 12345u;
            sink += q31trunc_step(sos, ns, st, (int32_t)(seed >> 3) - (1 << 28));
        }
    } else {
        return 2;
    }
    printf("%lld\n", (long long)sink);
    return 0;
}
