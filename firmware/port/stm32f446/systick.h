/*
 * 1 kHz control tick from the Cortex-M4 SysTick (processor clock source).
 *
 * The interrupt only counts; the main loop runs one control step per count and
 * detects overruns (the counter moving by more than one between steps).
 */
#ifndef FLEXARM_SYSTICK_H
#define FLEXARM_SYSTICK_H

#include <stdbool.h>
#include <stdint.h>

/* Reload value for a tick of hclk_hz / tick_hz counts; 0 when it does not fit in 24 bits
 * or does not divide exactly (a non-integer tick would drift against the plant). */
uint32_t systick_reload_for(uint32_t hclk_hz, uint32_t tick_hz);

/* Starts the tick at tick_hz from hclk_hz; returns false if no exact reload exists. */
bool systick_init(uint32_t hclk_hz, uint32_t tick_hz);

/* Ticks elapsed since systick_init (wraps after 49.7 days at 1 kHz). */
uint32_t systick_count(void);

/* Position within the current tick: SysTick counts elapsed since the last reload. */
uint32_t systick_phase(void);

/* The SysTick exception handler (in the vector table). */
void SysTick_Handler(void);

#endif
