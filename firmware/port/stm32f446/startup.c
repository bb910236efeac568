/*
 * Reset entry and vector table of the STM32F446 (RM0390 table 38): 16 Cortex-M4
 * exceptions and 97 peripheral interrupts. Unused entries go to port_fault_handler,
 * which parks the core until the independent watchdog resets it.
 */
#include <stdint.h>

#include "stm32f446_regs.h"

extern uint32_t _estack;
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss;
int main(void);

void Reset_Handler(void);
void port_fault_handler(void);

#define PORT_WEAK_ALIAS __attribute__((weak, alias("port_fault_handler")))
void NMI_Handler(void) PORT_WEAK_ALIAS;
void HardFault_Handler(void) PORT_WEAK_ALIAS;
void MemManage_Handler(void) PORT_WEAK_ALIAS;
void BusFault_Handler(void) PORT_WEAK_ALIAS;
void UsageFault_Handler(void) PORT_WEAK_ALIAS;
void SVC_Handler(void) PORT_WEAK_ALIAS;
void DebugMon_Handler(void) PORT_WEAK_ALIAS;
void PendSV_Handler(void) PORT_WEAK_ALIAS;
void SysTick_Handler(void) PORT_WEAK_ALIAS;
void CAN1_TX_IRQHandler(void) PORT_WEAK_ALIAS;
void CAN1_RX0_IRQHandler(void) PORT_WEAK_ALIAS;
void CAN1_RX1_IRQHandler(void) PORT_WEAK_ALIAS;
void CAN1_SCE_IRQHandler(void) PORT_WEAK_ALIAS;

typedef void (*port_vector_t)(void);

#define F port_fault_handler
#define F2 F, F
#define F4 F2, F2
#define F8 F4, F4
#define F16 F8, F8

/* Entry 0 is the initial stack pointer, entry 1 the reset handler (the linker sets the
 * Thumb bit), then the remaining exceptions and IRQ 0..96 in order. */
__attribute__((section(".isr_vector"), used))
const port_vector_t port_vectors[16 + STM32F446_IRQ_COUNT] = {
    (port_vector_t)(uintptr_t)&_estack,
    Reset_Handler,
    NMI_Handler,
    HardFault_Handler,
    MemManage_Handler,
    BusFault_Handler,
    UsageFault_Handler,
    0, 0, 0, 0,                                   /* reserved */
    SVC_Handler,
    DebugMon_Handler,
    0,                                            /* reserved */
    PendSV_Handler,
    SysTick_Handler,
    F16, F2, F,                                   /* IRQ 0..18 */
    CAN1_TX_IRQHandler,                           /* IRQ 19 */
    CAN1_RX0_IRQHandler,                          /* IRQ 20 */
    CAN1_RX1_IRQHandler,                          /* IRQ 21 */
    CAN1_SCE_IRQHandler,                          /* IRQ 22 */
    F16, F16, F16, F16, F8, F2,                   /* IRQ 23..96 */
};

#undef F
#undef F2
#undef F4
#undef F8
#undef F16

void port_fault_handler(void)
{
    for (;;) {
        /* the watchdog resets the MCU within 50 ms */
    }
}

void Reset_Handler(void)
{
    uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata; dst++) {
        *dst = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0u;
    }
    SCB_VTOR = (uint32_t)(uintptr_t)port_vectors;
    cm4_dsb();
    cm4_isb();
    (void)main();
    port_fault_handler();
}
