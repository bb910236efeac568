#include "clock.h"
#include "stm32f446_regs.h"

/* Bounded waits: ~0.5 M polls is >30 ms at 16 MHz, far beyond HSE/PLL start-up. */
#define CLOCK_WAIT_POLLS 500000u

static clock_info_t clock_state = { CLOCK_SOURCE_HSI, 16000000u, 16000000u, 16000000u };
static uint32_t clock_reset_cause;

static int clock_wait(volatile uint32_t *reg, uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0; i < CLOCK_WAIT_POLLS; i++) {
        if ((*reg & mask) == want) {
            return 1;
        }
    }
    return 0;
}

static int clock_start_pll(uint32_t pllcfgr)
{
    RCC->CR &= ~RCC_CR_PLLON;
    if (!clock_wait(&RCC->CR, RCC_CR_PLLRDY, 0u)) {
        return 0;
    }
    RCC->PLLCFGR = pllcfgr;
    RCC->CR |= RCC_CR_PLLON;
    /* Over-drive may be enabled while the PLL locks (RM0390 5.1.4). */
    PWR->CR |= PWR_CR_ODEN;
    if (!clock_wait(&PWR->CSR, PWR_CSR_ODRDY, PWR_CSR_ODRDY)) {
        return 0;
    }
    PWR->CR |= PWR_CR_ODSWEN;
    if (!clock_wait(&PWR->CSR, PWR_CSR_ODSWRDY, PWR_CSR_ODSWRDY)) {
        return 0;
    }
    return clock_wait(&RCC->CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY);
}

static int clock_switch_to_pll(void)
{
    /* Wait states before the frequency rises (RM0390 table 5: 5 WS at 180 MHz, 2.7-3.6 V). */
    FLASH->ACR = FLASH_ACR_LATENCY(5) | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    if ((FLASH->ACR & FLASH_ACR_LATENCY_MASK) != FLASH_ACR_LATENCY(5)) {
        return 0;
    }
    RCC->CFGR = (RCC->CFGR & ~(RCC_CFGR_PPRE1_MASK | RCC_CFGR_PPRE2_MASK))
              | RCC_CFGR_HPRE_DIV1 | RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2;
    RCC->CFGR = (RCC->CFGR & ~RCC_CFGR_SW_MASK) | RCC_CFGR_SW_PLLP;
    return clock_wait(&RCC->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLLP);
}

static void clock_back_to_hsi(void)
{
    RCC->CR |= RCC_CR_HSION;
    (void)clock_wait(&RCC->CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY);
    RCC->CFGR &= ~(RCC_CFGR_SW_MASK | RCC_CFGR_PPRE1_MASK | RCC_CFGR_PPRE2_MASK);
    (void)clock_wait(&RCC->CFGR, RCC_CFGR_SWS_MASK, 0u);
    RCC->CR &= ~RCC_CR_PLLON;
    FLASH->ACR = FLASH_ACR_LATENCY(0) | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
}

clock_info_t clock_init(void)
{
    clock_reset_cause = RCC->CSR & 0xFE000000u;
    RCC->CSR |= RCC_CSR_RMVF;

    RCC->APB1ENR |= RCC_APB1ENR_PWREN;
    (void)RCC->APB1ENR;
    PWR->CR |= PWR_CR_VOS_SCALE1;

    const uint32_t pll_common = RCC_PLLCFGR_N(180) | RCC_PLLCFGR_P_DIV2
                              | RCC_PLLCFGR_Q(8) | RCC_PLLCFGR_R(2);
    clock_source_t source = CLOCK_SOURCE_HSI;

    RCC->CR |= RCC_CR_HSEBYP;
    RCC->CR |= RCC_CR_HSEON;
    if (clock_wait(&RCC->CR, RCC_CR_HSERDY, RCC_CR_HSERDY)
        && clock_start_pll(pll_common | RCC_PLLCFGR_M(4) | RCC_PLLCFGR_SRC_HSE)
        && clock_switch_to_pll()) {
        source = CLOCK_SOURCE_HSE_PLL;
    } else {
        clock_back_to_hsi();
        RCC->CR &= ~(RCC_CR_HSEON);
        RCC->CR &= ~(RCC_CR_HSEBYP);
        if (clock_start_pll(pll_common | RCC_PLLCFGR_M(8)) && clock_switch_to_pll()) {
            source = CLOCK_SOURCE_HSI_PLL;
        } else {
            clock_back_to_hsi();
        }
    }

    clock_state.source = source;
    if (source == CLOCK_SOURCE_HSI) {
        clock_state.hclk_hz = 16000000u;
        clock_state.pclk1_hz = 16000000u;
        clock_state.pclk2_hz = 16000000u;
    } else {
        clock_state.hclk_hz = 180000000u;
        clock_state.pclk1_hz = 45000000u;
        clock_state.pclk2_hz = 90000000u;
    }
    return clock_state;
}

clock_info_t clock_get(void)
{
    return clock_state;
}

uint32_t clock_reset_flags(void)
{
    return clock_reset_cause;
}
