/* traj.c - rest-to-rest trajectories; formulas and formats in traj.h. */
#include "traj.h"

#define TRAJ_VEL_SHIFT 14u /* fraction bits of vel_k below Q24 */
#define TRAJ_2PI (2 * FX_W56_PI)
#define TRAJ_QUARTER ((int64_t)1 << 54) /* a quarter turn of s, W56 */

/* 1/k! in W56: Taylor coefficients of sin (odd k) and cos (even k) */
static const int64_t traj_sin_c[8] = {INT64_C(72057594037927936), INT64_C(12009599006321323),
                                      INT64_C(600479950316066),   INT64_C(14297141674192),
                                      INT64_C(198571412142),      INT64_C(1805194656),
                                      INT64_C(11571761),          INT64_C(55104)};
static const int64_t traj_cos_c[8] = {INT64_C(72057594037927936), INT64_C(36028797018963968),
                                      INT64_C(3002399751580331),  INT64_C(100079991719344),
                                      INT64_C(1787142709274),     INT64_C(19857141214),
                                      INT64_C(150432888),         INT64_C(826554)};

/* round(n / d), d > 0, ties away from zero */
static int64_t traj_div_round(int64_t n, int64_t d)
{
    return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}

static int32_t traj_vel(const traj_t *t, int64_t gv);

/* per-move constants (traj.h): reciprocal of N, velocity and acceleration scales */
static void traj_precompute(traj_t *t)
{
    uint64_t n = t->duration_ticks;
    uint64_t one = (uint64_t)1 << 56;
    int64_t num = (int64_t)t->dist_q27 * (int64_t)t->fs_hz; /* |.| < 2^48 */
    int64_t fs = (int64_t)t->fs_hz;
    int64_t m1;

    t->inv_n_w56 = one / n;
    t->inv_n_frac = (uint32_t)(((one % n) << 32) / n);
    t->vel_k = traj_div_round(num * ((int64_t)1 << TRAJ_VEL_SHIFT), (int64_t)n * 8);
    t->pulse_vel_q24 = traj_vel(t, FX_W56_ONE);
    m1 = traj_div_round((int64_t)t->dist_q27 * 256 * fs, (int64_t)n); /* |.| < 2^56 */
    if (m1 > INT64_MAX / fs || m1 < -(INT64_MAX / fs)) {
        t->acc_k = 0;
        t->acc_k_ok = false; /* acceleration beyond int64 at this scale: per-tick division path */
    } else {
        t->acc_k = traj_div_round(m1 * fs, (int64_t)n);
        t->acc_k_ok = true;
    }
}

traj_status_t traj_init(traj_t *t, traj_type_t type, uint32_t start_tick, uint32_t duration_ticks, uint32_t fs_hz,
                        int32_t p0_q27, int32_t dist_q27)
{
    int64_t end = (int64_t)p0_q27 + dist_q27;

    if (type != TRAJ_CYCLOID && type != TRAJ_QUINTIC && type != TRAJ_PULSE) {
        return TRAJ_E_TYPE;
    }
    if (duration_ticks == 0u || duration_ticks >= 0x80000000u) {
        return TRAJ_E_DURATION;
    }
    if (fs_hz == 0u || fs_hz > TRAJ_FS_MAX) {
        return TRAJ_E_FS;
    }
    if (end > INT32_MAX || end < INT32_MIN) {
        return TRAJ_E_RANGE;
    }
    t->type = type;
    t->start_tick = start_tick;
    t->duration_ticks = duration_ticks;
    t->fs_hz = fs_hz;
    t->p0_q27 = p0_q27;
    t->dist_q27 = dist_q27;
    traj_precompute(t);
    return TRAJ_OK;
}

/* sin and cos of 2 pi s for s in [0, 1] (W56): reduction by quarter turns (exact in s),
 * then Horner in r^2 on |r| <= pi/4 to r^15 / r^14 (truncation < 2^-44; no division) */
static void traj_sincos_turn(int64_t s, int64_t *sn, int64_t *cs)
{
    int64_t q = (s + TRAJ_QUARTER / 2) >> 54; /* nearest quarter turn, 0..4 */
    int64_t r = fx_w56_mul(s - q * TRAJ_QUARTER, TRAJ_2PI);
    int64_t r2 = fx_w56_mul(r, r);
    int64_t ps = traj_sin_c[7];
    int64_t pc = traj_cos_c[7];
    int i;

    for (i = 6; i >= 0; i--) {
        ps = traj_sin_c[i] - fx_w56_mul(r2, ps);
        pc = traj_cos_c[i] - fx_w56_mul(r2, pc);
    }
    ps = fx_w56_mul(r, ps);
    switch ((int)(q & 3)) {
    case 0:
        *sn = ps;
        *cs = pc;
        break;
    case 1:
        *sn = pc;
        *cs = -ps;
        break;
    case 2:
        *sn = -ps;
        *cs = -pc;
        break;
    default:
        *sn = -pc;
        *cs = ps;
        break;
    }
}

bool traj_done(const traj_t *t, uint32_t tick)
{
    uint32_t el = tick - t->start_tick;
    return el < 0x80000000u && el >= t->duration_ticks;
}

/* D fs g_v / (8 N): velocity, Q24, for the W56 shape factor g_v */
static int32_t traj_vel(const traj_t *t, int64_t gv)
{
    int64_t num = (int64_t)t->dist_q27 * (int64_t)t->fs_hz; /* |.| < 2^48 */
    int64_t tmp = fx_w56_mul(num * 256, gv);
    return fx_sat32(traj_div_round(tmp, (int64_t)t->duration_ticks * 2048));
}

/* D fs^2 g_a / (2^7 N^2): acceleration, Q20, for the W56 shape factor g_a */
static int32_t traj_acc(const traj_t *t, int64_t ga)
{
    int64_t n = (int64_t)t->duration_ticks;
    int64_t fs = (int64_t)t->fs_hz;
    int64_t m = fx_w56_mul((int64_t)t->dist_q27 * 256, ga); /* |.| < 2^42 */
    int64_t m1 = traj_div_round(m * fs, n);                  /* |m fs| < 2^59 */
    int64_t lim = INT64_MAX / fs;

    if (m1 > lim || m1 < -lim) {
        return m1 > 0 ? INT32_MAX : INT32_MIN;
    }
    return fx_sat32(traj_div_round(traj_div_round(m1 * fs, n), (int64_t)1 << 15));
}

void traj_eval(const traj_t *t, uint32_t tick, traj_point_t *out)
{
    uint32_t el = tick - t->start_tick;
    int64_t s;
    int64_t gp;
    int64_t gv;
    int64_t ga;

    if (el >= 0x80000000u) { /* before the start */
        out->pos_q27 = t->p0_q27;
        out->vel_q24 = 0;
        out->acc_q20 = 0;
        return;
    }
    if (el >= t->duration_ticks) { /* exact end point */
        out->pos_q27 = (int32_t)((int64_t)t->p0_q27 + t->dist_q27);
        out->vel_q24 = 0;
        out->acc_q20 = 0;
        if (t->type == TRAJ_PULSE && el == t->duration_ticks) {
            out->acc_q20 = fx_sat32(-(((int64_t)t->pulse_vel_q24 * (int64_t)t->fs_hz + 8) >> 4));
        }
        return;
    }
    /* s = el / N from the reciprocal: error < 2 LSB of W56 for el < 2^31 */
    s = (int64_t)((uint64_t)el * t->inv_n_w56 + (((uint64_t)el * t->inv_n_frac) >> 32));
    switch (t->type) {
    case TRAJ_CYCLOID: {
        int64_t sn;
        int64_t cs;
        traj_sincos_turn(s, &sn, &cs);
        gp = s - fx_w56_mul(sn, FX_W56_INV_2PI);
        gv = FX_W56_ONE - cs;
        ga = fx_w56_mul(TRAJ_2PI, sn);
        break;
    }
    case TRAJ_QUINTIC: {
        int64_t u = FX_W56_ONE - s;
        int64_t su = fx_w56_mul(s, u);
        int64_t s3 = fx_w56_mul(fx_w56_mul(s, s), s);
        gp = fx_w56_mul(s3, 10 * FX_W56_ONE + fx_w56_mul(s, 6 * s - 15 * FX_W56_ONE)); /* s^3 (10 - 15 s + 6 s^2) */
        gv = 30 * fx_w56_mul(su, su);                                               /* 30 s^2 (1 - s)^2 */
        ga = 60 * fx_w56_mul(su, u - s);                                            /* 60 s (1-s)(1-2s) */
        break;
    }
    default: /* TRAJ_PULSE */
        gp = s;
        gv = FX_W56_ONE;
        ga = 0;
        break;
    }
    out->pos_q27 = (int32_t)((int64_t)t->p0_q27 +
                             fx_rshift_round64(fx_w56_mul((int64_t)t->dist_q27 * ((int64_t)1 << 24), gp), 24u));
    if (t->type == TRAJ_PULSE) {
        out->vel_q24 = t->pulse_vel_q24;
        out->acc_q20 = el == 0u ? fx_sat32((((int64_t)out->vel_q24 * (int64_t)t->fs_hz) + 8) >> 4) : 0;
    } else {
        out->vel_q24 = fx_sat32(fx_rshift_round64(fx_w56_mul(t->vel_k, gv), TRAJ_VEL_SHIFT));
        out->acc_q20 = t->acc_k_ok ? fx_sat32(fx_rshift_round64(fx_w56_mul(t->acc_k, ga), 15u)) : traj_acc(t, ga);
    }
}
