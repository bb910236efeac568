/*
 * pstore.h - saved parameter records in HAL storage (hal.h), two alternating records.
 *
 * Record layout (little-endian), RECORD_BYTES = 20 + 4 * PRM_COUNT:
 *   u32 magic 'FXP1' (0x31505846) | u32 schema CRC (PRM_SCHEMA_CRC) | u32 sequence (>= 1)
 *   | u32 value count (PRM_COUNT) | int32 value[PRM_COUNT] in table order | u32 CRC-32 of
 *   all preceding bytes.
 * Save writes sequence n+1 into the record NOT holding the newest good one (erase, then
 * write), so a reset during a save leaves the previous record intact. Load takes the
 * valid record with the highest sequence (wrapping compare). A record with another
 * schema CRC is not valid (the table changed): the node then starts from defaults.
 * Live (PRM_F_LIVE) values are stored as their defaults and never loaded.
 */
#ifndef PSTORE_H
#define PSTORE_H

#include <stdint.h>

#include "prm_table.h"

#define PST_MAGIC 0x31505846u
#define PST_RECORD_BYTES (20u + 4u * PRM_COUNT)

#define PST_OK      0
#define PST_ENONE  (-1)  /* no valid record */
#define PST_EIO    (-2)  /* HAL storage error */

typedef struct {
    uint32_t seq;     /* sequence of the newest valid record, 0 = none */
    int32_t newest;   /* record index holding it, -1 = none */
} pst_t;

/* Find the newest valid record; on PST_OK copy its values into value[] (live entries
 * untouched) and remember it. Records that fail magic/schema/CRC are ignored. */
int pst_load(pst_t *ps, int32_t value[PRM_COUNT]);

/* Save value[] as the next record (into the other slot). PST_OK or PST_EIO (on error
 * the previous newest record stays the newest). */
int pst_save(pst_t *ps, const int32_t value[PRM_COUNT]);

/* Serialize / check a record (exposed for tests and host tools).
 * pst_encode writes PST_RECORD_BYTES into buf; pst_decode returns PST_OK and fills
 * *seq and value[] (if non-NULL) when buf holds a valid record, else PST_ENONE. */
void pst_encode(uint8_t buf[PST_RECORD_BYTES], uint32_t seq, const int32_t value[PRM_COUNT]);
int pst_decode(const uint8_t buf[PST_RECORD_BYTES], uint32_t *seq, int32_t value[PRM_COUNT]);

#endif /* PSTORE_H */
