/*
 * params.h - the node's parameter values in RAM and the checks of a write.
 *
 * The table (ids, types, ranges, defaults, flags) is protocol/params.toml, generated
 * into protocol/gen/c/prm_table.h; values are raw int32 (SI = raw / 2^q, u32 as bit
 * pattern). This module owns only the RAM copy; saving is pstore.h, serving frames
 * is node.h.
 */
#ifndef PARAMS_H
#define PARAMS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "flexarm.h"
#include "prm_table.h"

/* Status codes of the parameter service and of node commands (PARAM_RSP.Status,
 * CMD_RSP.Status: the DBC's value table, cantools' *_CHOICE in flexarm.h). */
#define PAR_OK        ((int)FLEXARM_PARAM_RSP_STATUS_OK_CHOICE)
#define PAR_EUNKNOWN  ((int)FLEXARM_PARAM_RSP_STATUS_UNKNOWN_ID_CHOICE)  /* no parameter with this id / no such joint */
#define PAR_ERANGE    ((int)FLEXARM_PARAM_RSP_STATUS_OUT_OF_RANGE_CHOICE)  /* value outside [min, max] or inconsistent with other values */
#define PAR_ERO       ((int)FLEXARM_PARAM_RSP_STATUS_READ_ONLY_CHOICE)  /* parameter is read-only */
#define PAR_EBUSY     ((int)FLEXARM_PARAM_RSP_STATUS_BUSY_CHOICE)  /* not now: a joint moves, or the node is in the safe state */
#define PAR_EBADREQ   ((int)FLEXARM_PARAM_RSP_STATUS_BAD_REQUEST_CHOICE)  /* malformed request: length, op code */
#define PAR_ESTORAGE  ((int)FLEXARM_PARAM_RSP_STATUS_STORAGE_ERROR_CHOICE)  /* storage read/write failed */
#define PAR_ENOSAVED  ((int)FLEXARM_PARAM_RSP_STATUS_NO_SAVED_RECORD_CHOICE)  /* no valid saved record */
#define PAR_ELATE     ((int)FLEXARM_PARAM_RSP_STATUS_LATE_CHOICE)  /* node commands: the requested start tick has passed */

typedef struct {
    int32_t value[PRM_COUNT];  /* raw, index = prm_table index */
} par_t;

/* All values to their defaults. */
void par_defaults(par_t *p);

/* Is raw inside the [min, max] of table entry idx (compared as the entry's type)? */
bool par_in_range(unsigned idx, int32_t raw);

/* Check the relations between parameters of a whole value set (e.g.
 * trace.pretrigger < trace.length, even filter.order). Returns true when consistent. */
bool par_consistent(const int32_t value[PRM_COUNT]);

/* Write one value by wire id as the service does: PAR_EUNKNOWN, PAR_ERO, PAR_EBUSY
 * (entry has PRM_F_IDLE and busy is true), PAR_ERANGE (range or consistency), or
 * PAR_OK. A refused write changes nothing. *idx (may be NULL) gets the table index. */
int par_write(par_t *p, uint16_t id, int32_t raw, bool busy, unsigned *idx);

/* Read one value by wire id: PAR_OK or PAR_EUNKNOWN. */
int par_read(const par_t *p, uint16_t id, int32_t *raw);

/* Value by table index (PRM_<NAME> from prm_table.h). */
int32_t par_get(const par_t *p, unsigned idx);

/* Unchecked write by table index, for live diagnostics maintained by the node. */
void par_put(par_t *p, unsigned idx, int32_t raw);

#endif /* PARAMS_H */
