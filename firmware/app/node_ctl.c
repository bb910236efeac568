#include "node_ctl.h"

#include "fx_signals.h"

/* shaper.type (the parameter table's choices, the one list of shaper types) is passed to the
 * core as the shaper_type_t value: the two must name the same types in the same order */
#define NCTL_SAME(a, b) ((unsigned)(a) == (unsigned)(b))
typedef char nctl_shaper_types_match[NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_NIMPULSE, SHAPER_NIMPULSE) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_MZV, SHAPER_MZV) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_EI, SHAPER_EI) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_ZV, SHAPER_ZV) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_ZVD, SHAPER_ZVD) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_2HUMP_EI, SHAPER_EI2) &&
                                     NCTL_SAME(PRM_CHOICE_SHAPER_TYPE_3HUMP_EI, SHAPER_EI3) &&
                                     NCTL_SAME(PRM_CHOICES_SHAPER_TYPE, SHAPER_TYPE_COUNT) ? 1 : -1];

void nctl_init(nctl_t *c)
{
    ctl_init(&c->ctl);
    for (unsigned i = 0; i < NCTL_CF_WORDS; i++) {
        c->cf_words[i] = 0;
    }
    c->joints = 0;
    c->configured = false;
    for (unsigned j = 0; j < NCTL_JOINTS; j++) {
        c->out.j[j].cmd = 0;
        c->out.j[j].theta_ref = 0;
        c->out.j[j].theta_sref = 0;
        c->out.j[j].acc_filt = 0;
        c->out.j[j].omega_used = 0;
        c->out.j[j].flags = 0;
    }
    c->out.tick = 0;
}

/* SI value in Q16 -> command format (Q24 or Q20) */
static int32_t nctl_cmd_units(int32_t v_q16, unsigned cmd_q)
{
    int64_t v = (int64_t)v_q16 << (cmd_q - 16u);
    return v > INT32_MAX ? INT32_MAX : (int32_t)v;
}

static bool nctl_mode_needs(unsigned mode, bool *fb, bool *slew, bool *inv)
{
    *fb = mode == CTL_MODE_FEEDBACK || mode == CTL_MODE_COMPOSITE || mode == CTL_MODE_SHAPED_FB;
    *slew = mode == CTL_MODE_SHAPED || mode == CTL_MODE_COMPOSITE || mode == CTL_MODE_SHAPED_FB;
    *inv = mode == CTL_MODE_INV_OL || mode == CTL_MODE_INV_CL;
    return mode < CTL_MODE_COUNT;
}

bool nctl_cf_word_set(nctl_t *c, unsigned index, int32_t value)
{
    if (index >= NCTL_CF_WORDS) {
        return false;
    }
    c->cf_words[index] = value;
    return true;
}

bool nctl_cf_word_get(const nctl_t *c, unsigned index, int32_t *value)
{
    if (index >= NCTL_CF_WORDS) {
        return false;
    }
    *value = c->cf_words[index];
    return true;
}

static void nctl_cf_take(const int32_t *w, unsigned *k, int32_t *dst, unsigned n)
{
    for (unsigned i = 0; i < n; i++) {
        dst[i] = w[(*k)++];
    }
}

static bool nctl_cf_byte(const int32_t *w, unsigned *k, uint8_t *dst)
{
    int32_t v = w[(*k)++];
    *dst = (uint8_t)v;
    return v >= 0 && v <= 255;
}

/* the design block -> cfine_params_t, n_hat and period from ctl.n_hat, ctl.period_ticks;
 * false when the block was designed for another n_hat or period or a format word is not a
 * byte (cfine_check checks the rest) */
static bool nctl_cf_words(const par_t *p, const int32_t *w, cfine_params_t *cf)
{
    cf->n_hat = (uint8_t)par_get(p, PRM_CTL_N_HAT);
    cf->period_ticks = (uint8_t)par_get(p, PRM_CTL_PERIOD_TICKS);
    unsigned k = 0;
    uint32_t w0 = (uint32_t)w[k++];
    bool ok = (w0 & 0xFFFFu) == ((uint32_t)cf->period_ticks | ((uint32_t)cf->n_hat << 8)) && (w0 >> 24) == 0u;
    cf->nhat = (uint8_t)((w0 >> 16) & 0xFFu);
    cf->theta_f = w[k++];
    cf->phi_f = w[k++];
    cf->l_plus_d = w[k++];
    cf->uz_f_tip = w[k++];
    cf->grav = w[k++];
    nctl_cf_take(w, &k, cf->xd, CF_MAX_ELEMS);
    nctl_cf_take(w, &k, cf->uzf, CF_MAX_ELEMS);
    for (unsigned a = 0; a < CF_AXES; a++) {
        cfine_axis_params_t *ax = &cf->ax[a];
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            ok = nctl_cf_byte(w, &k, &ax->x_q[i]) && ok;
        }
        uint8_t *qs[7] = {&ax->phic_q, &ax->gamc_q, &ax->phif_q, &ax->gamfu_q, &ax->gamfd_q, &ax->k_q, &ax->rest_q};
        for (unsigned i = 0; i < 7u; i++) {
            ok = nctl_cf_byte(w, &k, qs[i]) && ok;
        }
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            nctl_cf_take(w, &k, ax->phic[i], CF_MAX_STATES);
        }
        nctl_cf_take(w, &k, ax->gamc, CF_MAX_STATES);
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            nctl_cf_take(w, &k, ax->phif[i], CF_MAX_STATES);
        }
        nctl_cf_take(w, &k, ax->gamfu, CF_MAX_STATES);
        nctl_cf_take(w, &k, ax->gamfd, CF_MAX_STATES);
        nctl_cf_take(w, &k, ax->k, CF_MAX_STATES);
        nctl_cf_take(w, &k, ax->rest, CF_MAX_STATES);
        ax->c_pd = w[k++];
        ax->d_pd = w[k++];
        ax->sw = w[k++];
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            nctl_cf_take(w, &k, ax->gamn[i], CF_MAX_ELEMS);
        }
        nctl_cf_take(w, &k, ax->gamcn, CF_MAX_STATES);
    }
    return ok && k == NCTL_CF_WORDS;
}

/* the table's breakpoints (.k0..k7) are the core's */
typedef char nctl_points_fit[PRM_POINTS == SCHED_MAX_POINTS ? 1 : -1];

/* shaper.schedule.* -> the core's mode table (sched.h); checked by ctl_configure */
static void nctl_schedule(const par_t *p, sched_table_t *t)
{
    static const unsigned fidx[SCHED_MODES] = {PRM_SHAPER_SCHEDULE_F1_HZ_K0, PRM_SHAPER_SCHEDULE_F2_HZ_K0,
                                               PRM_SHAPER_SCHEDULE_F3_HZ_K0};
    static const unsigned zidx[SCHED_MODES] = {PRM_SHAPER_SCHEDULE_Z1_K0, PRM_SHAPER_SCHEDULE_Z2_K0,
                                               PRM_SHAPER_SCHEDULE_Z3_K0};
    t->points = (uint8_t)par_get(p, PRM_SHAPER_SCHEDULE_POINTS);
    t->parts = (uint8_t)par_get(p, PRM_SHAPER_SCHEDULE_PARTS);
    for (unsigned k = 0; k < SCHED_MAX_POINTS; k++) {
        t->elbow_q27[k] = par_get(p, PRM_SHAPER_SCHEDULE_ELBOW_K0 + k);
        for (unsigned m = 0; m < SCHED_MODES; m++) {
            t->mode[k][m].freq_q16 = (uint32_t)par_get(p, fidx[m] + k);
            t->mode[k][m].zeta_q30 = par_get(p, zidx[m] + k);
        }
    }
}

static void nctl_build(const par_t *p, ctl_params_t *cp, uint32_t joints)
{
    static const unsigned fidx[3] = {PRM_SHAPER_F1_HZ, PRM_SHAPER_F2_HZ, PRM_SHAPER_F3_HZ};
    static const unsigned zidx[3] = {PRM_SHAPER_Z1, PRM_SHAPER_Z2, PRM_SHAPER_Z3};
    cp->n_joints = (uint8_t)joints;
    nctl_schedule(p, &cp->sched);
    bool sched = cp->sched.points > 0u && sched_check(&cp->sched) == SCHED_OK;
    cp->inv_enabled = par_get(p, PRM_INV_ENABLE) != 0;
    inversion_params_t *iv = &cp->inv;
    iv->n_modes = (uint8_t)par_get(p, PRM_INV_N_MODES);
    iv->b11_0 = par_get(p, PRM_INV_B11_0);
    iv->m_link = par_get(p, PRM_INV_M_LINK);
    iv->m_load = par_get(p, PRM_INV_M_LOAD);
    iv->j_load = par_get(p, PRM_INV_J_LOAD);
    iv->length = par_get(p, PRM_INV_LENGTH);
    iv->use_damping = par_get(p, PRM_INV_USE_DAMPING) != 0;
    iv->eta = par_get(p, PRM_INV_ETA);
    iv->gamma_margin = par_get(p, PRM_INV_GAMMA_MARGIN);
    iv->kp = par_get(p, PRM_INV_KP);
    iv->kv = par_get(p, PRM_INV_KV);
    iv->form = (uint8_t)par_get(p, PRM_INV_FORM);
    iv->dk_theta = par_get(p, PRM_INV_DK_THETA);
    iv->dk_theta_dot = par_get(p, PRM_INV_DK_THETA_DOT);
    iv->dk_tau = par_get(p, PRM_INV_DK_TAU);
    iv->amp_pole = par_get(p, PRM_INV_AMP_POLE);
    for (unsigned m = 0; m < INV_MAX_MODES; m++) {
        iv->phi_e[m] = par_get(p, PRM_INV_PHI_E_M1 + m);
        iv->dphi_e[m] = par_get(p, PRM_INV_DPHI_E_M1 + m);
        iv->sigma[m] = par_get(p, PRM_INV_SIGMA_M1 + m);
        iv->k[m] = par_get(p, PRM_INV_K_M1 + m);
        iv->f[m] = par_get(p, PRM_INV_F_M1 + m);
        iv->phi_eta[m] = par_get(p, PRM_INV_PHI_ETA_M1 + m);
        iv->dk_delta[m] = par_get(p, PRM_INV_DK_DELTA_M1 + m);
        iv->dk_delta_dot[m] = par_get(p, PRM_INV_DK_DELTA_DOT_M1 + m);
    }
    for (unsigned j = 0; j < NCTL_JOINTS; j++) {
        ctl_joint_params_t *jp = &cp->joint[j];
        unsigned amp = par_get(p, PRM_AMP_TYPE_J1 + j) == 0 ? CTL_AMP_VELOCITY : CTL_AMP_TORQUE;
        unsigned q = amp == CTL_AMP_VELOCITY ? FXS_ANG_VEL_Q : FXS_TORQUE_Q;
        jp->amp = (uint8_t)amp;
        jp->out_limit = nctl_cmd_units(par_get(p, PRM_CTL_OUT_LIMIT_J1 + j), q);
        jp->rate_limit = nctl_cmd_units(par_get(p, PRM_CTL_RATE_LIMIT_J1 + j), q);
        jp->bumpless_ticks = (uint32_t)par_get(p, PRM_CTL_BUMPLESS_MS_J1 + j);
        jp->vel_filter_hz_q16 = (uint32_t)par_get(p, PRM_CTL_VEL_FILTER_HZ_J1 + j);
        jp->pd.kp = par_get(p, PRM_CTL_KP_J1 + j);
        jp->pd.kv = par_get(p, PRM_CTL_KV_J1 + j);
        jp->pd.kff_v = par_get(p, PRM_CTL_KFF_V_J1 + j);
        jp->pd.kff_a = par_get(p, PRM_CTL_KFF_A_J1 + j);
        jp->fb_enabled = true;
        jp->fb.kp = par_get(p, PRM_CTL_FB_KP_J1 + j);
        jp->fb.ka = par_get(p, PRM_CTL_KA_J1 + j);
        jp->fb.filter_order = (uint8_t)par_get(p, PRM_FILTER_ORDER);
        jp->fb.filter_cutoff_q16 = (uint32_t)par_get(p, PRM_FILTER_CUTOFF_HZ);
        uint32_t mask = (uint32_t)par_get(p, PRM_SHAPER_MODES_J1 + j);
        jp->slew.type = (uint8_t)par_get(p, PRM_SHAPER_TYPE);
        jp->slew.n_impulses = (uint8_t)par_get(p, PRM_SHAPER_IMPULSES);
        jp->slew.n_modes = 0;
        jp->slew.mask = (uint8_t)mask;
        if (sched) {
            /* with a mode table: its slots; designed at the first breakpoint until a move
             * designs its own (ctl.h, Scheduled shaping) */
            jp->slew.n_modes = (uint8_t)sched_modes_at(&cp->sched, cp->sched.elbow_q27[0], mask, jp->slew.modes);
        } else {
            for (unsigned m = 0; m < 3u && m < SLEW_MAX_MODES; m++) {
                if (par_get(p, fidx[m]) > 0 && ((mask >> m) & 1u) != 0u) {
                    jp->slew.modes[jp->slew.n_modes].freq_q16 = (uint32_t)par_get(p, fidx[m]);
                    jp->slew.modes[jp->slew.n_modes].zeta_q30 = par_get(p, zidx[m]);
                    jp->slew.n_modes++;
                }
            }
        }
        /* shaper.f1_hz = 0 (or, with a table, slot 1 unused) switches shaping off for every
         * joint; a mask without any of the configured modes leaves this joint unshaped (its
         * shaped modes are then refused) */
        bool on = sched ? cp->sched.mode[0][0].freq_q16 > 0u : par_get(p, PRM_SHAPER_F1_HZ) > 0;
        jp->slew_enabled = on && jp->slew.n_modes > 0u;
        jp->obs_enabled = false;
    }
    /* the coarse/fine design comes from the design block (nctl_configure) */
    cp->cf_enabled = par_get(p, PRM_CF_ENABLE) != 0;
}

int nctl_configure(nctl_t *c, const par_t *p, uint32_t tick)
{
    static ctl_params_t cp;
    uint32_t joints = (uint32_t)par_get(p, PRM_NODE_JOINTS);
    if (joints < 1u || joints > NCTL_JOINTS) {
        return PAR_ERANGE;
    }
    nctl_build(p, &cp, joints);  /* unmapped fields (observer) stay zero: disabled */
    if (cp.cf_enabled && !nctl_cf_words(p, c->cf_words, &cp.cf)) {
        return PAR_ERANGE;  /* a design block for another ctl.period_ticks / ctl.n_hat */
    }
    for (unsigned j = 0; j < joints; j++) {
        bool fb, slew, inv;
        unsigned mode = (unsigned)par_get(p, PRM_CTL_MODE_J1 + j);
        if (!nctl_mode_needs(mode, &fb, &slew, &inv) ||
            (slew && !cp.joint[j].slew_enabled) ||
            (inv && (!cp.inv_enabled || j != 0u || cp.joint[j].amp != CTL_AMP_TORQUE)) ||
            (mode == CTL_MODE_COARSE_FINE && !cp.cf_enabled)) {
            return PAR_ERANGE;
        }
    }
    /* a running controller keeps holding the joints (ctl_reconfigure); the first one starts IDLE */
    if (ctl_reconfigure(&c->ctl, &cp, tick) != CTL_OK) {
        return PAR_ERANGE;
    }
    c->cp = cp;
    c->joints = joints;
    c->configured = true;
    for (unsigned j = 0; j < joints; j++) {
        ctl_mode_t want = (ctl_mode_t)par_get(p, PRM_CTL_MODE_J1 + j);
        if (ctl_mode(&c->ctl, j) != want) { /* the same mode again would re-arm a composite */
            (void)ctl_set_mode(&c->ctl, j, want, tick);
        }
    }
    return PAR_OK;
}

void nctl_step(nctl_t *c, uint32_t tick, const int32_t *angle_q27, const int32_t *tip_acc_q24,
               const int32_t *rate_q24, uint32_t valid, uint32_t held, uint32_t rate_valid,
               const int32_t *delta_q27, const int32_t *delta_dot_q24, const int32_t *tracker_q24, int32_t *cmd,
               unsigned n_cmd)
{
    ctl_inputs_t in;
    for (unsigned j = 0; j < NCTL_JOINTS; j++) {
        in.theta[j] = j < n_cmd ? angle_q27[j] : 0;
        in.tip_acc[j] = j < n_cmd ? tip_acc_q24[j] : 0;
        in.omega[j] = j < n_cmd ? rate_q24[j] : 0;
        in.strain[j] = 0;
    }
    for (unsigned m = 0; m < CTL_MAX_MODES; m++) {
        in.delta[m] = delta_q27 != NULL ? delta_q27[m] : 0;
        in.delta_dot[m] = delta_dot_q24 != NULL ? delta_dot_q24[m] : 0;
    }
    in.valid = (delta_q27 != NULL && delta_dot_q24 != NULL) ? CTL_IN_MODAL : 0u;
    for (unsigned i = 0; i < 3u; i++) {
        in.tracker[i] = tracker_q24 != NULL ? tracker_q24[i] : 0;
    }
    if (tracker_q24 != NULL) {
        in.valid |= CTL_IN_TRACKER;
    }
    for (unsigned j = 0; j < NCTL_JOINTS && j < c->joints; j++) {
        if ((valid >> j) & 1u) {
            in.valid |= CTL_IN_THETA(j) | CTL_IN_ACC(j);
            if ((rate_valid >> j) & 1u) {
                in.valid |= CTL_IN_OMEGA(j);
            }
            if ((held >> j) & 1u) {
                in.valid |= CTL_IN_HELD(j);
            }
        }
    }
    if (!c->configured || ctl_step(&c->ctl, tick, &in, &c->out) != CTL_OK) {
        for (unsigned j = 0; j < NCTL_JOINTS; j++) {
            c->out.j[j].cmd = 0;
        }
    }
    for (unsigned j = 0; j < n_cmd; j++) {
        cmd[j] = (j < NCTL_JOINTS && j < c->joints) ? c->out.j[j].cmd : 0;
    }
}

int nctl_move(nctl_t *c, unsigned joint, uint32_t tick, int32_t target_q27, uint32_t duration,
              unsigned profile)
{
    if (!c->configured || joint >= c->joints ||
        ctl_move(&c->ctl, joint, target_q27, duration, (ctl_profile_t)profile, tick) != CTL_OK) {
        return PAR_ERANGE;
    }
    return PAR_OK;
}

int nctl_set_mode(nctl_t *c, unsigned joint, unsigned mode, uint32_t tick)
{
    if (!c->configured || joint >= c->joints || mode >= CTL_MODE_COUNT ||
        ctl_set_mode(&c->ctl, joint, (ctl_mode_t)mode, tick) != CTL_OK) {
        return PAR_ERANGE;
    }
    return PAR_OK;
}

void nctl_stop(nctl_t *c, unsigned joint, uint32_t tick)
{
    if (c->configured && joint < c->joints) {
        (void)ctl_stop(&c->ctl, joint, tick);
    }
}

void nctl_idle_all(nctl_t *c, uint32_t tick)
{
    for (unsigned j = 0; j < c->joints; j++) {
        (void)ctl_set_mode(&c->ctl, j, CTL_MODE_IDLE, tick);
    }
}

bool nctl_moving(const nctl_t *c, unsigned joint)
{
    if (!c->configured || joint >= c->joints) {
        return false;
    }
    unsigned m = nctl_mode(c, joint);
    bool shaped = m == CTL_MODE_SHAPED || m == CTL_MODE_COMPOSITE || m == CTL_MODE_SHAPED_FB;
    return ctl_moving(&c->ctl, joint) || (shaped && (c->out.j[joint].flags & CTL_OF_SHAPING) != 0u);
}

unsigned nctl_mode(const nctl_t *c, unsigned joint)
{
    return (unsigned)ctl_mode(&c->ctl, joint);
}

const ctl_joint_out_t *nctl_out(const nctl_t *c, unsigned joint)
{
    return &c->out.j[joint < NCTL_JOINTS ? joint : 0];
}
