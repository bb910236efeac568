#include "iwdg.h"
#include "stm32f446_regs.h"

uint32_t iwdg_start(void)
{
    DBGMCU_APB1_FZ |= DBGMCU_APB1_IWDG_STOP | DBGMCU_APB1_CAN1_STOP;
    IWDG->KR = IWDG_KEY_START;
    IWDG->KR = IWDG_KEY_UNLOCK;
    IWDG->PR = IWDG_PRESCALER_CODE;
    IWDG->RLR = IWDG_RELOAD;
    for (uint32_t i = 0; i < 100000u && (IWDG->SR & (IWDG_SR_PVU | IWDG_SR_RVU)) != 0u; i++) {
    }
    IWDG->KR = IWDG_KEY_RELOAD;
    return IWDG_RELOAD * 8u / 32u;
}

__attribute__((section(".ramfunc"), noinline)) void iwdg_feed(void)
{
    IWDG->KR = IWDG_KEY_RELOAD;
}
