/*
 * bxCAN1 driver: classical CAN 2.0A (11-bit identifiers), 1 Mbit/s.
 *
 * Pins (alternate function 9 on both choices):
 *   BXCAN_PINS_PB8_PB9   CAN1_RX = PB8 (Arduino D15, CN5 pin 10), CAN1_TX = PB9 (D14, CN5 pin 9)
 *   BXCAN_PINS_PA11_PA12 CAN1_RX = PA11 (morpho CN10 pin 14), CAN1_TX = PA12 (CN10 pin 12)
 * The MCU pins go to a 3.3 V transceiver (SN65HVD230 or TJA1051T/3), never to the bus.
 *
 * Bit timing from PCLK1: 45 MHz / BRP 3 = 15 time quanta per bit, sync 1 + BS1 12 + BS2 2,
 * sample point 86.7 % (CiA 301 recommends 87.5 %), SJW 2 (see bxcan_timing_compute).
 *
 * Reception: acceptance filters (16-bit mask mode, two id/mask pairs per bank, 14 banks:
 * up to 28 filters, standard data frames only) route frames to FIFO0; its interrupt moves them into a software ring read by
 * bxcan_receive. Transmission: the three mailboxes in request order (TXFP), a
 * software ring behind them refilled from the TX-complete interrupt.
 * Bus-off: automatic recovery by hardware (ABOM) after 128 x 11 recessive bits;
 * every bus-off entry and every recovery is counted. Error counters (TEC, REC), error-warning,
 * error-passive and bus-off state are read live by bxcan_get_status.
 */
#ifndef FLEXARM_BXCAN_H
#define FLEXARM_BXCAN_H

#include <stdbool.h>
#include <stdint.h>

#define BXCAN_FILTER_BANKS  14u   /* banks 0..13 belong to CAN1 (CAN2SB reset value 14) */
#define BXCAN_MAX_FILTERS   28u   /* two 16-bit id/mask filters per bank */
#define BXCAN_RX_RING       32u   /* frames; power of two */
#define BXCAN_TX_RING       16u   /* frames; power of two */

typedef struct {
    uint16_t id;                  /* 11-bit standard identifier, 0..0x7FF */
    uint8_t dlc;                  /* 0..8 */
    uint8_t data[8];
} bxcan_frame_t;

typedef enum { BXCAN_PINS_PB8_PB9 = 0, BXCAN_PINS_PA11_PA12 = 1 } bxcan_pins_t;

typedef struct {
    uint16_t id;                  /* identifier bits to compare */
    uint16_t mask;                /* 1 = bit must equal id; 0x7FF exact, 0 = accept all */
} bxcan_filter_t;

typedef struct {
    uint32_t pclk1_hz;            /* APB1 clock from clock_init */
    uint32_t bitrate;             /* bit/s, 1000000 on flexarm */
    bxcan_pins_t pins;
    bool loopback;                /* LBKM + SILM: self-test without a bus */
} bxcan_config_t;

typedef struct {
    uint16_t brp;                 /* prescaler, 1..1024 */
    uint8_t tseg1;                /* BS1 (prop + phase 1) in tq, 1..16 */
    uint8_t tseg2;                /* BS2 in tq, 1..8 */
    uint8_t sjw;                  /* 1..4 tq */
    uint16_t sample_permille;     /* sample point, 1/1000 of the bit */
} bxcan_timing_t;

typedef struct {
    uint8_t tec;                  /* transmit error counter (ESR.TEC) */
    uint8_t rec;                  /* receive error counter (ESR.REC) */
    bool error_warning;           /* a counter >= 96 */
    bool error_passive;           /* a counter >= 128 */
    bool bus_off;                 /* TEC > 255: off the bus until ABOM recovers */
    uint8_t last_error_code;      /* ESR.LEC: 0 none, 1 stuff, 2 form, 3 ack, 4 bit1, 5 bit0, 6 crc */
    uint32_t bus_off_count;       /* bus-off entries since init */
    uint32_t bus_off_recoveries;  /* bus off -> error active (ABOM) seen since init */
    uint32_t error_interrupts;    /* error-status-change interrupts since init */
    uint32_t rx_frames;           /* frames accepted into the ring */
    uint32_t rx_overruns;         /* frames lost: hardware FIFO overrun or full ring */
    uint32_t tx_frames;           /* frames handed to a mailbox */
    uint32_t tx_dropped;          /* frames refused: TX ring full */
} bxcan_status_t;

/* Bit timing for pclk_hz and bitrate: the largest number of time quanta (8..25) that
 * divides exactly with the sample point closest to 87.5 %. false if none exists. */
bool bxcan_timing_compute(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing_t *out);

/* Configures pins, timing and interrupts and joins the bus with no filter active
 * (nothing is received until bxcan_set_filters).
 * false when the timing is impossible or the controller does not leave init mode
 * (no transceiver, RX held dominant); the driver then stays off the bus. */
bool bxcan_init(const bxcan_config_t *cfg);

/* Replaces the acceptance filters: a standard data frame is received when
 * (id & mask) == (filter.id & mask) for one of them. count 0 = receive nothing.
 * false (filters unchanged) when count > BXCAN_MAX_FILTERS. */
bool bxcan_set_filters(const bxcan_filter_t *filters, uint32_t count);

/* Queues a frame (mailbox if one is free, else the TX ring). false if the ring is full
 * (counted in tx_dropped) or the driver is not running. Callable from thread mode. */
bool bxcan_send(const bxcan_frame_t *frame);

/* Pops the oldest received frame; false when none is waiting. */
bool bxcan_receive(bxcan_frame_t *frame);

/* Live error state and counters. A recovery from bus off raises no interrupt: it is
 * counted by the first bxcan_get_status (or error interrupt) that sees BOFF clear. */
void bxcan_get_status(bxcan_status_t *out);

/* The ESR fields of *out (tec, rec, error_warning, error_passive, bus_off,
 * last_error_code) from an ESR register value; the counters are left alone. */
void bxcan_esr_decode(uint32_t esr, bxcan_status_t *out);

/* Interrupt handlers (vector table). */
void CAN1_TX_IRQHandler(void);
void CAN1_RX0_IRQHandler(void);
void CAN1_SCE_IRQHandler(void);

#endif
