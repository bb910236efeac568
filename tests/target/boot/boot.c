/* Smallest possible mps2-an386 image: two-entry vector table, one semihosting write, exit 0. */
#include <stdint.h>

static int32_t boot_semihost(int32_t op, const void *arg)
{
    register int32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void boot_reset(void);
void boot_reset(void)
{
    (void)boot_semihost(0x04, "flexarm-boot: vector table ok, semihosting ok\n");
    (void)boot_semihost(0x18, (const void *)(uintptr_t)0x20026u);
    for (;;) {
    }
}

__attribute__((section(".isr_vector"), used))
const uintptr_t boot_vectors[2] = { 0x20001000u, (uintptr_t)boot_reset };
