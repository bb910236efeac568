#include "scen_fx.h"

#include "fx.h"

static int scen_fx_init(const int32_t *cfg, uint32_t n_cfg)
{
    (void)cfg;
    return n_cfg == 0u ? 0 : -1;
}

static void scen_fx_put64(int32_t *out, int64_t v)
{
    out[0] = (int32_t)(uint32_t)((uint64_t)v & 0xFFFFFFFFu);
    out[1] = (int32_t)(uint32_t)((uint64_t)v >> 32);
}

static void scen_fx_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    int32_t a = in[0], b = in[1], c = in[2], d = in[3];
    unsigned s = (unsigned)((uint32_t)c % 63u);
    unsigned q = (unsigned)((uint32_t)d % 31u);
    int64_t wa = (int64_t)(((uint64_t)(uint32_t)a << 32) | (uint32_t)b) >> (tick % 8u);
    int64_t wb = (int64_t)(((uint64_t)(uint32_t)c << 32) | (uint32_t)d) >> (tick % 5u);
    out[0] = fx_mul_q(a, b, q + 16u);
    out[1] = fx_div_q(a, b, q);
    out[2] = fx_sqrt_q(a, q);
    out[3] = fx_exp_q(c >> 6, 24u, 16u);
    out[4] = fx_sin_q30(a);
    out[5] = fx_cos_q30(b);
    out[6] = fx_atan2_q27(c, d);
    out[7] = fx_rshift_round_sat(wa, s);
    out[8] = fx_q_convert(a, q, (unsigned)((uint32_t)b % 31u));
    out[9] = fx_sat32(fx_mac((int64_t)c << 20, a, b) >> 16);
    scen_fx_put64(&out[10], fx_w56_mul(wa, wb));
    scen_fx_put64(&out[12], fx_w56_div(wa, wb));
    scen_fx_put64(&out[14], fx_w56_sqrt(wa));
    scen_fx_put64(&out[16], fx_w56_sin(wb));
    scen_fx_put64(&out[18], fx_w56_atan2(wa, wb));
}

const replay_scenario_t scen_fx = { 1u, "fx", 4u, 20u, scen_fx_init, 0, scen_fx_step };
