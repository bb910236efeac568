/*
 * node_param.c - the parameter service (node_param: get, set, save, load, defaults,
 * meta values, identify) and the saved record read at start.
 */
#include "node.h"

#include "node_internal.h"

#define NODE_PROTOCOL_VERSION 1

/* the diag.late_* bins are consecutive table entries in hal_tick_timing_t's order */
typedef char node_late_bins_in_order[(PRM_DIAG_LATE_OVERRUN - PRM_DIAG_LATE_LT50US + 1u == HAL_LATE_BINS) ? 1 : -1];

/* Check a full value set before it replaces the RAM values. */
static bool node_values_ok(const int32_t value[PRM_COUNT])
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u && !par_in_range(i, value[i])) {
            return false;
        }
    }
    return par_consistent(value);
}

void node_load_boot_record(node_t *n)
{
    static int32_t loaded[PRM_COUNT];
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        loaded[i] = prm_table[i].def;
    }
    int r = pst_load(&n->pst, loaded);
    if (r == PST_OK) {
        static par_t trial;
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            trial.value[i] = loaded[i];
        }
        if (node_values_ok(loaded) && nctl_configure(&n->ctl, &trial, 0) == PAR_OK) {
            for (unsigned i = 0; i < PRM_COUNT; i++) {
                n->par.value[i] = loaded[i];
                n->saved[i] = loaded[i];
            }
            n->saved_valid = true;
        } else {
            sup_raise(&n->sup, SUP_F_PARAM_LOAD);
        }
    } else if (r == PST_EREFUSED) {
        sup_raise(&n->sup, SUP_F_PARAM_LOAD);  /* a record of another format/schema or torn: defaults */
    } else if (r == PST_EIO) {
        sup_raise(&n->sup, SUP_F_STORAGE);
    }
}

static void node_refresh_live(node_t *n)
{
    par_put(&n->par, PRM_NODE_SCHEMA_CRC, (int32_t)PRM_SCHEMA_CRC);
    par_put(&n->par, PRM_NODE_PROTOCOL_VERSION, NODE_PROTOCOL_VERSION);
    par_put(&n->par, PRM_DIAG_TICKS, (int32_t)n->ticks);
    par_put(&n->par, PRM_DIAG_E2E_OK, (int32_t)n->e2e.n[E2E_OK]);
    par_put(&n->par, PRM_DIAG_E2E_REPEATED, (int32_t)n->e2e.n[E2E_REPEATED]);
    par_put(&n->par, PRM_DIAG_E2E_LOST_SOME, (int32_t)n->e2e.n[E2E_LOST_SOME]);
    par_put(&n->par, PRM_DIAG_E2E_WRONG, (int32_t)n->e2e.n[E2E_WRONG]);
    par_put(&n->par, PRM_DIAG_BAD_CRC, (int32_t)n->e2e.bad_crc);
    par_put(&n->par, PRM_DIAG_BAD_LENGTH, (int32_t)(n->e2e.bad_length + n->bad_length));
    par_put(&n->par, PRM_DIAG_UNKNOWN_ID, (int32_t)n->unknown_id);
    par_put(&n->par, PRM_DIAG_DEADLINE_MISS, (int32_t)n->deadline_miss);
    par_put(&n->par, PRM_DIAG_OVERRUNS, (int32_t)n->overruns);
    par_put(&n->par, PRM_DIAG_BAD_REQUEST, (int32_t)n->bad_request);
    par_put(&n->par, PRM_DIAG_SAVES, (int32_t)n->pst.seq);
    par_put(&n->par, PRM_DIAG_TX_DROPPED, (int32_t)n->tx_dropped);
    par_put(&n->par, PRM_DIAG_PARAM_BUSY, (int32_t)n->param_busy);
    hal_tick_timing_t t = {{0}, 0, 0};
    (void)hal_tick_timing(&t);  /* a port without deadlines reports zeros */
    for (unsigned b = 0; b < HAL_LATE_BINS; b++) {
        par_put(&n->par, PRM_DIAG_LATE_LT50US + b, (int32_t)t.late[b]);
    }
    par_put(&n->par, PRM_DIAG_LATE_MAX_US, (int32_t)t.late_max_us);
    par_put(&n->par, PRM_DIAG_LATE_DEADLINE_MISS, (int32_t)t.deadline_miss);
}

/* Configure the controller from the RAM values; PAR_ERANGE (nothing changed) if refused. */
static int node_reconfigure(node_t *n)
{
    int st = nctl_configure(&n->ctl, &n->par, n->tick);
    if (st == PAR_OK && sup_safe_state(&n->sup)) {
        nctl_idle_all(&n->ctl, n->tick);  /* still faulted: idle until node_clear holds */
    }
    return st;
}

/* Replace all RAM values by value[] if they are acceptable to the table and the
 * controller; otherwise keep the old ones. */
static int node_replace_values(node_t *n, const int32_t value[PRM_COUNT])
{
    static int32_t old[PRM_COUNT];
    if (!node_values_ok(value)) {
        return PAR_ERANGE;
    }
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        old[i] = n->par.value[i];
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
            n->par.value[i] = value[i];
        }
    }
    int st = node_reconfigure(n);
    if (st != PAR_OK) {
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            n->par.value[i] = old[i];  /* the controller refused: it is unchanged too */
        }
    }
    return st;
}

/* GET and the meta reads (saved value, min, max, default) of table entry i (< 0: the id
 * is unknown). A GET refreshes the live values first. */
static int node_param_get(node_t *n, uint8_t op, int i, int32_t *result)
{
    if (i < 0) {
        return PAR_EUNKNOWN;
    }
    if (op == NODE_OP_GET) {
        node_refresh_live(n);
        *result = n->par.value[i];
    } else if (op == NODE_OP_GET_SAVED) {
        if (!n->saved_valid) {
            return PAR_ENOSAVED;
        }
        *result = n->saved[i];
    } else if (op == NODE_OP_GET_MIN) {
        *result = prm_table[i].min;
    } else if (op == NODE_OP_GET_MAX) {
        *result = prm_table[i].max;
    } else {
        *result = prm_table[i].def;
    }
    return PAR_OK;
}

/* SET of id (table entry i, < 0 when unknown) as par_write checks it; a changed value
 * of a PRM_F_RECONFIGURE entry reconfigures the controller, and is taken back when the
 * controller refuses it. *result: the value in effect. */
static int node_param_set(node_t *n, uint16_t id, int i, int32_t value, bool busy, int32_t *result)
{
    unsigned idx = 0;
    int32_t old = 0;
    if (i >= 0) {
        old = n->par.value[i];
    }
    int st = par_write(&n->par, id, value, busy, &idx);
    if (st == PAR_OK && (prm_table[idx].flags & PRM_F_RECONFIGURE) != 0u && old != value) {
        st = node_reconfigure(n);
        if (st != PAR_OK) {
            n->par.value[idx] = old;  /* refused by the controller, which is unchanged */
        }
    }
    if (i >= 0) {
        *result = n->par.value[i];
    }
    return st;
}

/* SAVE: the RAM values into a new record (live values stored as their defaults), which
 * then are the saved values. *result: the record's sequence number. */
static int node_param_save(node_t *n, bool busy, int32_t *result)
{
    if (busy) {
        return PAR_EBUSY;
    }
    if (pst_save(&n->pst, n->par.value) != PST_OK) {
        sup_raise(&n->sup, SUP_F_STORAGE);
        return PAR_ESTORAGE;
    }
    for (unsigned k = 0; k < PRM_COUNT; k++) {
        n->saved[k] = (prm_table[k].flags & PRM_F_LIVE) ? prm_table[k].def : n->par.value[k];
    }
    n->saved_valid = true;
    *result = (int32_t)n->pst.seq;
    return PAR_OK;
}

/* LOAD: the newest saved record replaces the RAM values when the table and the
 * controller accept it (node_replace_values). *result: its sequence number. */
static int node_param_load(node_t *n, bool busy, int32_t *result)
{
    static int32_t loaded[PRM_COUNT];
    if (busy) {
        return PAR_EBUSY;
    }
    for (unsigned k = 0; k < PRM_COUNT; k++) {
        loaded[k] = n->par.value[k];
    }
    int r = pst_load(&n->pst, loaded);
    if (r == PST_ENONE || r == PST_EREFUSED) {
        return PAR_ENOSAVED;
    }
    if (r != PST_OK) {
        return PAR_ESTORAGE;
    }
    int st = node_replace_values(n, loaded);
    if (st == PAR_OK) {
        for (unsigned k = 0; k < PRM_COUNT; k++) {
            n->saved[k] = loaded[k];
        }
        n->saved_valid = true;
        *result = (int32_t)n->pst.seq;
    }
    return st;
}

/* DEFAULTS: every RAM value back to its default (node_replace_values). */
static int node_param_defaults(node_t *n, bool busy)
{
    static int32_t def[PRM_COUNT];
    if (busy) {
        return PAR_EBUSY;
    }
    for (unsigned k = 0; k < PRM_COUNT; k++) {
        def[k] = prm_table[k].def;
    }
    return node_replace_values(n, def);
}

/* The coarse/fine design block (node_ctl.h NCTL_CF_BASE_ID..): RAM-only words outside the
 * table; set (not while a joint moves, as the idle parameters) and get. */
static int node_param_cf_word(node_t *n, uint8_t op, unsigned index, int32_t value, bool busy, int32_t *result)
{
    if (op == NODE_OP_SET) {
        if (busy) {
            return PAR_EBUSY;
        }
        (void)nctl_cf_word_set(&n->ctl, index, value);
        *result = value;
        return PAR_OK;
    }
    if (op == NODE_OP_GET) {
        (void)nctl_cf_word_get(&n->ctl, index, result);
        return PAR_OK;
    }
    return PAR_EBADREQ;
}

/* The request itself: node_param without the busy count. */
static int node_param_op(node_t *n, uint8_t op, uint16_t id, int32_t value, bool busy, int32_t *result)
{
    int i = prm_find(id);
    if (i < 0 && id >= NCTL_CF_BASE_ID && id < NCTL_CF_BASE_ID + NCTL_CF_WORDS) {
        return node_param_cf_word(n, op, id - NCTL_CF_BASE_ID, value, busy, result);
    }
    switch (op) {
    case NODE_OP_GET:
    case NODE_OP_GET_SAVED:
    case NODE_OP_GET_MIN:
    case NODE_OP_GET_MAX:
    case NODE_OP_GET_DEFAULT:
        return node_param_get(n, op, i, result);
    case NODE_OP_SET:
        return node_param_set(n, id, i, value, busy, result);
    case NODE_OP_SAVE:
        return node_param_save(n, busy, result);
    case NODE_OP_LOAD:
        return node_param_load(n, busy, result);
    case NODE_OP_DEFAULTS:
        return node_param_defaults(n, busy);
    case NODE_OP_IDENTIFY:
        *result = (int32_t)PRM_SCHEMA_CRC;
        return PAR_OK;
    default:
        return PAR_EBADREQ;
    }
}

int node_param(node_t *n, uint8_t op, uint16_t id, int32_t value, int32_t *result)
{
    /* Who may change what: while any joint moves, a PRM_F_IDLE entry (limits, supervisor
     * thresholds, amplifier and sensor edge, controller configuration), save, load and
     * defaults are refused with PAR_EBUSY, and each refusal is counted (diag.param_busy). */
    bool busy = node_moving(n);
    *result = 0;
    int st = node_param_op(n, op, id, value, busy, result);
    if (st == PAR_EBUSY) {
        n->param_busy++;
    }
    return st;
}
