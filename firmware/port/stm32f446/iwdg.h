/*
 * Independent watchdog (LSI, 32 kHz nominal, 17..47 kHz over temperature).
 * Prescaler /8 and a reload of 200 give 50 ms nominal (34..94 ms): fifty missed
 * control ticks reset the MCU. Fed by the main loop after each completed control
 * step, never from an interrupt, so a hung step or a stuck loop resets.
 * Once started it cannot be stopped; it is frozen while a debugger halts the core.
 */
#ifndef FLEXARM_IWDG_H
#define FLEXARM_IWDG_H

#include <stdint.h>

#define IWDG_PRESCALER_CODE 1u     /* PR = 1: LSI / 8 */
#define IWDG_RELOAD         200u   /* 200 * 8 / 32 kHz = 50 ms */

/* Starts the watchdog; returns the nominal timeout in milliseconds. */
uint32_t iwdg_start(void);

/* Reloads the counter (safe to call from RAM-resident code during flash erase). */
void iwdg_feed(void);

#endif
