#include "flash_stm32.h"
#include "stm32f446_regs.h"

extern const uint8_t __param_record0_start[];   /* linker script: sector 6 */
extern const uint8_t __param_record1_start[];   /* linker script: sector 7 */

/* Everything that runs while the flash is busy lives in SRAM. */
#define FLASH_STM32_RAMFUNC __attribute__((section(".ramfunc"), noinline))

const volatile uint8_t *flash_stm32_record(uint32_t record)
{
    if (record == 0u) {
        return __param_record0_start;
    }
    if (record == 1u) {
        return __param_record1_start;
    }
    return 0;
}

static FLASH_STM32_RAMFUNC bool flash_stm32_wait(void)
{
    while ((FLASH->SR & FLASH_SR_BSY) != 0u) {
        IWDG->KR = IWDG_KEY_RELOAD;
    }
    uint32_t sr = FLASH->SR;
    FLASH->SR = sr & (FLASH_SR_ERRORS | FLASH_SR_EOP);   /* write 1 to clear */
    return (sr & FLASH_SR_ERRORS) == 0u;
}

static FLASH_STM32_RAMFUNC void flash_stm32_lock_and_flush(void)
{
    FLASH->CR = FLASH_CR_LOCK;
    /* The ART caches may hold the old contents: reset them (only while disabled). */
    uint32_t acr = FLASH->ACR;
    FLASH->ACR = acr & ~(FLASH_ACR_DCEN | FLASH_ACR_ICEN);
    FLASH->ACR = (acr & ~(FLASH_ACR_DCEN | FLASH_ACR_ICEN)) | FLASH_ACR_DCRST | FLASH_ACR_ICRST;
    FLASH->ACR = acr & ~(FLASH_ACR_DCRST | FLASH_ACR_ICRST);
}

static FLASH_STM32_RAMFUNC bool flash_stm32_unlock(void)
{
    if ((FLASH->CR & FLASH_CR_LOCK) != 0u) {
        FLASH->KEYR = FLASH_KEY1;
        FLASH->KEYR = FLASH_KEY2;
    }
    if ((FLASH->CR & FLASH_CR_LOCK) != 0u) {
        return false;
    }
    FLASH->SR = FLASH_SR_ERRORS | FLASH_SR_EOP;
    return flash_stm32_wait();
}

static FLASH_STM32_RAMFUNC bool flash_stm32_erase_sector(uint32_t sector)
{
    uint32_t primask = cm4_irq_save();
    bool ok = flash_stm32_unlock();
    if (ok) {
        FLASH->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_SER | FLASH_CR_SNB(sector);
        FLASH->CR |= FLASH_CR_STRT;
        ok = flash_stm32_wait();
    }
    flash_stm32_lock_and_flush();
    cm4_irq_restore(primask);
    return ok;
}

static FLASH_STM32_RAMFUNC bool flash_stm32_program(volatile uint8_t *dst, const uint8_t *src, size_t len)
{
    uint32_t primask = cm4_irq_save();
    bool ok = flash_stm32_unlock();
    size_t i = 0;
    while (ok && i < len) {
        uintptr_t a = (uintptr_t)(dst + i);
        if ((a & 3u) == 0u && len - i >= 4u) {
            uint32_t w = (uint32_t)src[i] | ((uint32_t)src[i + 1u] << 8)
                       | ((uint32_t)src[i + 2u] << 16) | ((uint32_t)src[i + 3u] << 24);
            FLASH->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_PG;
            *(volatile uint32_t *)a = w;
            i += 4u;
        } else {
            FLASH->CR = FLASH_CR_PG;    /* PSIZE x8 */
            *(volatile uint8_t *)a = src[i];
            i += 1u;
        }
        cm4_dsb();
        ok = flash_stm32_wait();
    }
    flash_stm32_lock_and_flush();
    cm4_irq_restore(primask);
    return ok;
}

bool flash_stm32_erase(uint32_t record)
{
    const volatile uint8_t *base = flash_stm32_record(record);
    if (base == 0 || !flash_stm32_erase_sector(FLASH_STM32_SECTOR_FIRST + record)) {
        return false;
    }
    const volatile uint32_t *w = (const volatile uint32_t *)(uintptr_t)base;
    for (uint32_t i = 0; i < FLASH_STM32_RECORD_SIZE / 4u; i++) {
        if (w[i] != 0xFFFFFFFFu) {
            return false;
        }
    }
    return true;
}

bool flash_stm32_write(uint32_t record, size_t offset, const uint8_t *buf, size_t len)
{
    const volatile uint8_t *base = flash_stm32_record(record);
    if (base == 0 || offset > FLASH_STM32_RECORD_SIZE || len > FLASH_STM32_RECORD_SIZE - offset) {
        return false;
    }
    for (size_t i = 0; i < len; i++) {
        if (base[offset + i] != 0xFFu) {
            return false;                /* not erased: flash can only clear bits */
        }
    }
    if (!flash_stm32_program((volatile uint8_t *)(uintptr_t)(base + offset), buf, len)) {
        return false;
    }
    for (size_t i = 0; i < len; i++) {
        if (base[offset + i] != buf[i]) {
            return false;
        }
    }
    return true;
}
