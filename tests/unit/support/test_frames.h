/*
 * test_frames.h - frame builders/decoders for the app unit tests, on top of the
 * generated codec (protocol/gen/c/flexarm.h) and e2e.h.
 */
#ifndef TEST_FRAMES_H
#define TEST_FRAMES_H

#include <stdint.h>

#include "hal.h"
#include "node.h"

hal_can_frame_t tf_sensor(unsigned joint, uint32_t counter, int32_t enc, int16_t acc, uint8_t status);
hal_can_frame_t tf_aux(unsigned joint, uint32_t counter, int16_t tach, int16_t strain);
/* SENSOR_MODAL_M<mode>: delta m Q27, rate m/s Q24 (24-bit fields), status bit0 saturated. */
hal_can_frame_t tf_modal(unsigned mode, uint32_t counter, int32_t delta, int32_t rate, uint8_t status);
/* SENSOR_TRACKER of SYNC counter `counter`: X, Y, Z counts of 2^-11 m, Status (bit0 clipped). */
hal_can_frame_t tf_tracker(uint32_t counter, int16_t x, int16_t y, int16_t z, uint8_t status);
hal_can_frame_t tf_param_req(const node_t *n, uint8_t op, uint8_t seq, uint16_t id, int32_t value);
hal_can_frame_t tf_move_req(const node_t *n, uint8_t joint, uint8_t seq, int32_t target_q27, uint16_t ms);
hal_can_frame_t tf_mode_req(const node_t *n, uint8_t joint, uint8_t seq, uint8_t mode);
hal_can_frame_t tf_clear_req(const node_t *n, uint16_t mask, uint8_t seq);
hal_can_frame_t tf_stop_req(const node_t *n, uint8_t mask, uint8_t seq);
hal_can_frame_t tf_trace_req(const node_t *n, uint8_t op, uint8_t seq, uint16_t arg);

typedef struct { uint8_t op, status, seq; uint16_t id; int32_t value; } tf_param_rsp_t;
typedef struct { uint8_t req, status, seq, joint; int32_t value; } tf_cmd_rsp_t;
typedef struct { uint8_t counter, flags; int16_t dac[3]; int crc_ok; } tf_command_t;

/* Decode the newest frame of that kind sent by the node; returns 0 when there is none. */
int tf_last_param_rsp(const node_t *n, tf_param_rsp_t *r);
int tf_last_cmd_rsp(const node_t *n, tf_cmd_rsp_t *r);
int tf_last_command(tf_command_t *c);

/* Send a request frame to the node (through the filters and node_on_frame). */
void tf_deliver(node_t *n, const hal_can_frame_t *f);

/* Run one full tick k on the CAN path: begin, sensor frames of joints in send_mask
 * (encoder enc[j], accel acc[j]), end. */
void tf_tick(node_t *n, uint32_t k, uint32_t send_mask, const int32_t enc[3], const int16_t acc[3]);

/* A parameter request answered: returns the status, *value the answered value. */
int tf_param(node_t *n, uint8_t op, uint16_t id, int32_t value, int32_t *answered);

#endif /* TEST_FRAMES_H */
