/*
 * pstore.h - saved parameter records in HAL storage (hal.h), two alternating records.
 *
 * Record layout, format 2 (little-endian), PST_RECORD_BYTES = 20 + 4 * PRM_STORED_COUNT:
 *   u32 magic 'FXP2' (0x32505846, the format) | u32 schema CRC (PRM_SCHEMA_CRC)
 *   | u32 sequence (>= 1) | u32 value count (PRM_STORED_COUNT)
 *   | int32 value[PRM_STORED_COUNT]: the stored entries, prm_table[prm_stored[k]] (every
 *     entry without PRM_F_LIVE: the diagnostics and other values the node maintains are
 *     not in the record) | u32 CRC-32 of all preceding bytes.
 * Format 1 ('FXP1', every entry of the table) is not read: such a record, one of another
 * schema CRC (the table changed) and one that fails its CRC are refused alike.
 * Save writes sequence n+1 into the record NOT holding the newest good one (erase, then
 * write), so a reset during a save leaves the previous record intact. Load takes the
 * valid record with the highest sequence (wrapping compare).
 */
#ifndef PSTORE_H
#define PSTORE_H

#include <stdint.h>

#include "prm_table.h"

#define PST_MAGIC 0x32505846u     /* 'FXP2': record format 2 */
#define PST_MAGIC_V1 0x31505846u  /* 'FXP1': format 1, every table entry; refused */
#define PST_RECORD_BYTES (20u + 4u * PRM_STORED_COUNT)

#define PST_OK        0
#define PST_ENONE    (-1)  /* no valid record: both records erased */
#define PST_EIO      (-2)  /* HAL storage error */
#define PST_EREFUSED (-3)  /* no valid record, and one holds something else (another format,
                            * another schema, a torn or corrupt write) */

typedef struct {
    uint32_t seq;     /* sequence of the newest valid record, 0 = none */
    int32_t newest;   /* record index holding it, -1 = none */
} pst_t;

/* Find the newest valid record; on PST_OK copy its values into value[] (live entries
 * untouched) and remember it. Records that fail magic/schema/count/CRC are ignored; when
 * none is valid, PST_EREFUSED if a record was not erased, else PST_ENONE (or PST_EIO when
 * a record could not be read). */
int pst_load(pst_t *ps, int32_t value[PRM_COUNT]);

/* Save the stored entries of value[] (table order, PRM_COUNT entries) as the next record
 * (into the other slot). PST_OK or PST_EIO (on error the previous newest record stays
 * the newest). */
int pst_save(pst_t *ps, const int32_t value[PRM_COUNT]);

/* Serialize / check a record (exposed for tests and host tools).
 * pst_encode writes PST_RECORD_BYTES into buf from the stored entries of value[]
 * (PRM_COUNT entries, table order); pst_decode returns PST_OK and fills *seq and the
 * stored entries of value[] (if non-NULL; live entries untouched) when buf holds a valid
 * record, else PST_ENONE. */
void pst_encode(uint8_t buf[PST_RECORD_BYTES], uint32_t seq, const int32_t value[PRM_COUNT]);
int pst_decode(const uint8_t buf[PST_RECORD_BYTES], uint32_t *seq, int32_t value[PRM_COUNT]);

#endif /* PSTORE_H */
