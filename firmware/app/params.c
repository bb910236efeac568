#include "params.h"

void par_defaults(par_t *p)
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        p->value[i] = prm_table[i].def;
    }
}

bool par_in_range(unsigned idx, int32_t raw)
{
    const prm_desc_t *d = &prm_table[idx];
    if (d->type == PRM_T_U32) {
        return (uint32_t)raw >= (uint32_t)d->min && (uint32_t)raw <= (uint32_t)d->max;
    }
    return raw >= d->min && raw <= d->max;
}

bool par_consistent(const int32_t value[PRM_COUNT])
{
    if (value[PRM_TRACE_PRETRIGGER] >= value[PRM_TRACE_LENGTH]) {
        return false;
    }
    if ((value[PRM_FILTER_ORDER] & 1) != 0) {
        return false;
    }
    for (unsigned j = 0; j < PRM_JOINTS; j++) {
        if (value[PRM_CTL_POS_MIN_J1 + j] >= value[PRM_CTL_POS_MAX_J1 + j]) {
            return false;
        }
    }
    return true;
}

int par_write(par_t *p, uint16_t id, int32_t raw, bool busy, unsigned *idx)
{
    int i = prm_find(id);
    if (i < 0) {
        return PAR_EUNKNOWN;
    }
    unsigned u = (unsigned)i;
    if (idx != NULL) {
        *idx = u;
    }
    if ((prm_table[u].flags & PRM_F_RO) != 0u) {
        return PAR_ERO;
    }
    if (busy && (prm_table[u].flags & PRM_F_IDLE) != 0u) {
        return PAR_EBUSY;
    }
    if (!par_in_range(u, raw)) {
        return PAR_ERANGE;
    }
    int32_t old = p->value[u];
    p->value[u] = raw;
    if (!par_consistent(p->value)) {
        p->value[u] = old;
        return PAR_ERANGE;
    }
    return PAR_OK;
}

int par_read(const par_t *p, uint16_t id, int32_t *raw)
{
    int i = prm_find(id);
    if (i < 0) {
        return PAR_EUNKNOWN;
    }
    *raw = p->value[(unsigned)i];
    return PAR_OK;
}

int32_t par_get(const par_t *p, unsigned idx)
{
    return p->value[idx];
}

void par_put(par_t *p, unsigned idx, int32_t raw)
{
    p->value[idx] = raw;
}
