/*
 * fuzz_cmds.c - libFuzzer target: the move / mode / stop / clear / trace command
 * handlers, interleaved with ticks whose sensor values come from the input.
 *
 * Input: 8-byte records [kind][joint][a0 a1 a2 a3][b0 b1]; a = int32 LE, b = uint16 LE.
 *   kind % 8: 0 move(joint, target a, duration b, profile kind >> 3)
 *             1 mode(joint, a & 0xFF)
 *             2 stop(joint mask)                     3 clear(mask b)
 *             4 trace(op joint, arg b)               5 tick: every joint's sensor frame,
 *               encoder = a + j * b, accel = (int16)b (so moves, rails and jumps occur)
 *             6 tick with joint mask (joint) missing  7 set a parameter (table entry
 *               joint % PRM_COUNT) to a, as the service would
 * Checked: status codes defined, RAM values in range and consistent, COMMAND frames
 * within the DAC limit and zero with the SAFE flag in the safe state, a move is refused
 * in the safe state.
 */
#include <string.h>

#include "fuzz_common.h"
#include "test_frames.h"

static node_t fz_node;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_boot(&fz_node);
    uint32_t tick = 0;
    for (size_t off = 0; off + 8u <= size; off += 8u) {
        const uint8_t *r = data + off;
        uint8_t joint = r[1];
        int32_t a = (int32_t)((uint32_t)r[2] | ((uint32_t)r[3] << 8) | ((uint32_t)r[4] << 16) |
                              ((uint32_t)r[5] << 24));
        uint16_t b = (uint16_t)(r[6] | (r[7] << 8));
        int st = PAR_OK;
        int32_t result = 0;
        switch (r[0] % 8u) {
        case 0: {
            bool safe = sup_safe_state(&fz_node.sup);
            st = node_move(&fz_node, joint, a, b, (uint8_t)(r[0] >> 3));
            if (safe) {
                FZ_REQUIRE(st != PAR_OK, "move accepted in the safe state");
            }
            break;
        }
        case 1:
            st = node_set_mode(&fz_node, joint, (uint8_t)a);
            break;
        case 2:
            st = node_stop(&fz_node, joint);
            break;
        case 3:
            st = node_clear(&fz_node, b);
            break;
        case 4:
            st = node_trace(&fz_node, joint, b, &result);
            break;
        case 5:
        case 6: {
            int32_t enc[3];
            int16_t acc[3];
            for (unsigned j = 0; j < 3u; j++) {
                enc[j] = (int32_t)((uint32_t)a + (uint32_t)j * b);
                acc[j] = (int16_t)b;
            }
            uint32_t mask = (r[0] % 8u) == 5u ? 0x7u : (uint32_t)(~joint & 0x7u);
            tf_tick(&fz_node, tick++, mask, enc, acc);
            fz_check_command(&fz_node);
            fake_hal_tx_clear();
            break;
        }
        default:
            st = node_param(&fz_node, NODE_OP_SET, prm_table[joint % PRM_COUNT].id, a, &result);
            break;
        }
        FZ_REQUIRE(st >= PAR_OK && st <= PAR_ENOSAVED, "status code");
        fz_check_params(&fz_node);
    }
    return 0;
}
