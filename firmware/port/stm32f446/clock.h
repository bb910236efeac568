/*
 * Clock tree of the STM32F446 for flexarm.
 *
 *   HSE bypass, 8 MHz (the ST-LINK MCO on PH0 of a Nucleo-F446RE, the board default)
 *     -> PLL M=4 (2 MHz VCO input) N=180 (360 MHz VCO) P=2 -> SYSCLK = HCLK = 180 MHz
 *   fallback when HSE does not become ready: HSI 16 MHz, PLL M=8 N=180 P=2 -> 180 MHz
 *   last resort when the PLL does not lock: HSI 16 MHz direct, prescalers 1.
 *   APB1 = HCLK/4 = 45 MHz (bxCAN, IWDG bus), APB2 = HCLK/2 = 90 MHz.
 *   180 MHz needs voltage scale 1 with over-drive and 5 flash wait states.
 *
 * Every wait on a ready flag is bounded, so a missing clock never hangs boot.
 */
#ifndef FLEXARM_CLOCK_H
#define FLEXARM_CLOCK_H

#include <stdint.h>

typedef enum {
    CLOCK_SOURCE_HSE_PLL = 0,   /* nominal: 8 MHz ST-LINK clock through the PLL */
    CLOCK_SOURCE_HSI_PLL = 1,   /* HSE missing: internal RC (1 % accuracy) through the PLL */
    CLOCK_SOURCE_HSI     = 2    /* PLL failed: 16 MHz internal RC */
} clock_source_t;

typedef struct {
    clock_source_t source;
    uint32_t hclk_hz;           /* core and SysTick clock */
    uint32_t pclk1_hz;          /* APB1: bxCAN time quanta derive from it */
    uint32_t pclk2_hz;
} clock_info_t;

/* Brings the clock tree up as described above. Call once, first thing in main,
 * with interrupts disabled. Returns what was achieved (never fails). */
clock_info_t clock_init(void);

/* What clock_init achieved (valid after clock_init). */
clock_info_t clock_get(void);

/* Reset cause captured by clock_init from RCC_CSR (then cleared): RCC_CSR_* bits. */
uint32_t clock_reset_flags(void);

#endif
