/* Vector table and reset for the QEMU mps2-an386 harness; faults report and exit 1. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t _estack;
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss;
int main(void);
void Reset_Handler(void);
void mps2_fault(void);

typedef void (*mps2_vector_t)(void);

__attribute__((section(".isr_vector"), used))
const mps2_vector_t mps2_vectors[16] = {
    (mps2_vector_t)(uintptr_t)&_estack, Reset_Handler,
    mps2_fault, mps2_fault, mps2_fault, mps2_fault, mps2_fault,
    0, 0, 0, 0, mps2_fault, mps2_fault, 0, mps2_fault, mps2_fault,
};

void mps2_fault(void)
{
    semihost_puts("FAULT: exception in the replay harness\n");
    semihost_exit(1);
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
    semihost_exit(main());
}
