#include "systick.h"
#include "stm32f446_regs.h"

static volatile uint32_t systick_ticks;
static uint32_t systick_reload;

uint32_t systick_reload_for(uint32_t hclk_hz, uint32_t tick_hz)
{
    if (tick_hz == 0u || hclk_hz % tick_hz != 0u) {
        return 0u;
    }
    uint32_t counts = hclk_hz / tick_hz;
    if (counts < 2u || counts - 1u > SYSTICK_MAX_RELOAD) {
        return 0u;
    }
    return counts - 1u;
}

bool systick_init(uint32_t hclk_hz, uint32_t tick_hz)
{
    uint32_t reload = systick_reload_for(hclk_hz, tick_hz);
    if (reload == 0u) {
        return false;
    }
    systick_reload = reload;
    systick_ticks = 0u;
    SYSTICK->CSR = 0u;
    SYSTICK->RVR = reload;
    SYSTICK->CVR = 0u;
    /* Lowest priority but above nothing else: CAN receive may preempt it. */
    SCB_SHPR3 = (SCB_SHPR3 & 0x00FFFFFFu) | ((uint32_t)NVIC_PRIO(3) << 24);
    SYSTICK->CSR = SYSTICK_CSR_CLKSOURCE | SYSTICK_CSR_TICKINT | SYSTICK_CSR_ENABLE;
    return true;
}

uint32_t systick_count(void)
{
    return systick_ticks;
}

uint32_t systick_phase(void)
{
    return systick_reload - (SYSTICK->CVR & SYSTICK_MAX_RELOAD);
}

void SysTick_Handler(void)
{
    systick_ticks = systick_ticks + 1u;
}
