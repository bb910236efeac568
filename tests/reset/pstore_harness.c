/*
 * pstore_harness.c - the node's parameter save path on the Linux port's storage file,
 * without CAN, for the reset-during-save test (tests/python/sil/test_reset_during_save.py).
 *
 * Links the real app (node_init, node_param SET/SAVE: pstore.c two-record scheme) with
 * the real Linux HAL storage backend (hal_linux.c: records in a file replaced by write
 * temp + fsync + rename + fsync dir, one commit per erase and per write).
 *
 *   pstore_harness FILE save [COUNT]  boot from FILE, then for g = loaded gen + 1, ...:
 *                                     write parameter set g (node_param SET of every
 *                                     parameter in HARNESS_SET), SAVE, print "saved g"
 *                                     (flushed); COUNT saves (0 = until killed)
 *   pstore_harness FILE check         boot from FILE and print
 *                                     "gen G faults 0xFFFF saved_valid V seq S"
 *                                     G = the generation every HARNESS_SET value belongs
 *                                     to, 0 = all defaults, -1 = a mix of generations
 *   pstore_harness FILE layout        print "format F record_bytes B stored S of N magic 0xM"
 *                                     (pstore.h record format, what tools must write)
 * Exit 0, 2 bad usage, 3 the node refused a write or a save (message on stderr).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hal_linux.h"
#include "node.h"

static node_t h_node;

static const unsigned h_set[] = {PRM_NODE_HB_PERIOD_MS, PRM_NODE_DEADLINE_US, PRM_SUP_MISS_LIMIT,
                                 PRM_SUP_ENC_STEP_MAX,  PRM_CTL_MOVE_MS_J1,   PRM_CTL_MOVE_MS_J2,
                                 PRM_CTL_MOVE_MS_J3,    PRM_TRACE_UPLOAD_PER_TICK};
#define H_N (sizeof h_set / sizeof h_set[0])

/* Value of entry k of the set in generation g >= 1: distinct between neighbouring
 * generations, never the default, inside [min, max]. */
static int32_t h_value(unsigned k, int32_t g)
{
    const prm_desc_t *d = &prm_table[h_set[k]];
    int64_t span = (int64_t)d->max - d->min + 1;
    int64_t v = d->min + ((int64_t)g * 7 + k * 3) % span;
    if (v == d->def) {
        v = v + 1 <= d->max ? v + 1 : d->min;
    }
    return (int32_t)v;
}

static int32_t h_generation(void)
{
    bool all_def = true;
    for (unsigned k = 0; k < H_N; k++) {
        if (h_node.par.value[h_set[k]] != prm_table[h_set[k]].def) {
            all_def = false;
        }
    }
    if (all_def) {
        return 0;
    }
    for (int32_t g = 1; g < 100000; g++) {
        bool match = true;
        for (unsigned k = 0; k < H_N && match; k++) {
            match = h_node.par.value[h_set[k]] == h_value(k, g);
        }
        if (match) {
            return g;
        }
    }
    return -1;
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: pstore_harness FILE save [COUNT] | FILE check\n");
        return 2;
    }
    if (strcmp(argv[2], "layout") == 0) {
        printf("format 2 record_bytes %u stored %u of %u magic 0x%08x\n", (unsigned)PST_RECORD_BYTES,
               (unsigned)PRM_STORED_COUNT, (unsigned)PRM_COUNT, (unsigned)PST_MAGIC);
        return 0;
    }
    if (hal_linux_storage_open(argv[1]) != 0) {
        perror("pstore_harness: storage");
        return 3;
    }
    node_init(&h_node, 1);
    if (strcmp(argv[2], "check") == 0) {
        printf("gen %d faults 0x%04x saved_valid %d seq %u\n", (int)h_generation(),
               (unsigned)node_faults(&h_node), h_node.saved_valid ? 1 : 0, (unsigned)h_node.pst.seq);
        return 0;
    }
    if (strcmp(argv[2], "save") != 0) {
        fprintf(stderr, "pstore_harness: unknown command '%s'\n", argv[2]);
        return 2;
    }
    long count = argc > 3 ? strtol(argv[3], NULL, 10) : 0;
    int32_t g = h_generation();
    if (g < 0) {
        fprintf(stderr, "pstore_harness: booted with a mixed parameter set\n");
        return 3;
    }
    for (long i = 0; count == 0 || i < count; i++) {
        g++;
        for (unsigned k = 0; k < H_N; k++) {
            int32_t res;
            if (node_param(&h_node, NODE_OP_SET, prm_table[h_set[k]].id, h_value(k, g), &res) != PAR_OK) {
                fprintf(stderr, "pstore_harness: set of id 0x%04x refused\n", (unsigned)prm_table[h_set[k]].id);
                return 3;
            }
        }
        int32_t seq;
        if (node_param(&h_node, NODE_OP_SAVE, 0, 0, &seq) != PAR_OK) {
            fprintf(stderr, "pstore_harness: save failed\n");
            return 3;
        }
        printf("saved %d\n", (int)g);
        fflush(stdout);
    }
    return 0;
}
