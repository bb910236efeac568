/*
 * STM32F446 implementation of firmware/hal/hal.h, plus what only this port has.
 *
 * Tick: SysTick at 1 kHz; hal_tick_wait sleeps (WFI) until the next SysTick, feeds the
 * independent watchdog and returns the current tick index (overruns skip indices).
 * Sensor deadline: hal_can_wait gives up HAL_STM32_SENSOR_DEADLINE_US into the tick.
 * CAN: bxcan.c (bxCAN1, 1 Mbit/s). Storage: flash_stm32.c (sectors 6 and 7).
 */
#ifndef FLEXARM_HAL_STM32_H
#define FLEXARM_HAL_STM32_H

#include <stdbool.h>
#include <stdint.h>

#include "bxcan.h"
#include "clock.h"
#include "hal.h"

#define HAL_STM32_TICK_HZ            1000u
#define HAL_STM32_SENSOR_DEADLINE_US 800u   /* of the 1000 us tick; the rest is compute + TX */
#define HAL_STM32_CAN_BITRATE        1000000u

typedef struct {
    clock_info_t clock;
    bool can_ok;                 /* bxCAN joined the bus */
    bool tick_ok;                /* SysTick runs at exactly 1 kHz */
    uint32_t watchdog_ms;        /* nominal IWDG timeout, 0 before start */
    uint32_t reset_flags;        /* RCC_CSR reset cause at boot (RCC_CSR_*RSTF) */
} hal_stm32_info_t;

/* Clock tree, SysTick, bxCAN (pins: PB8/PB9 AF9), then the watchdog. Call once from main. */
hal_stm32_info_t hal_stm32_init(void);

/* CAN controller error state with every driver counter (see bxcan_status_t); the node's
 * CAN_STATUS frame gets the hal.h subset through hal_can_status. */
void hal_stm32_can_status(bxcan_status_t *out);

/* The hal.h view of a bxCAN status: TEC, REC, state bits (HAL_CAN_ST_*), ESR.LEC as
 * HAL_CAN_LEC_* (same numbering), bus-off entries, recoveries and RX overruns.
 * Pure (bxcan_status.c), so the host tests it. */
void hal_stm32_can_convert(const bxcan_status_t *b, hal_can_status_t *st);

/* Ticks lost to overruns so far (index gaps returned by hal_tick_wait). */
uint32_t hal_stm32_overruns(void);

#endif
