/*
 * STM32F446 register definitions for just the peripherals the flexarm port
 * uses: RCC, PWR, FLASH, GPIO, bxCAN1, IWDG, DBGMCU and the Cortex-M4 system
 * registers (SysTick, NVIC, SCB). Written from the STM32F446 reference manual
 * (RM0390) and the ARMv7-M architecture reference; addresses and bit positions
 * are stated once here and nowhere else.
 */
#ifndef STM32F446_REGS_H
#define STM32F446_REGS_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* ---- memory map ------------------------------------------------------- */
#define STM32_FLASH_BASE  0x08000000u
#define STM32_FLASH_SIZE  (512u * 1024u)
#define STM32_SRAM_BASE   0x20000000u
#define STM32_SRAM_SIZE   (128u * 1024u)   /* SRAM1 112 KB + SRAM2 16 KB, contiguous */

/* ---- RCC (reset and clock control), RM0390 section 6 ----------------- */
typedef struct {
    volatile uint32_t CR;         /* 0x00 */
    volatile uint32_t PLLCFGR;    /* 0x04 */
    volatile uint32_t CFGR;       /* 0x08 */
    volatile uint32_t CIR;        /* 0x0C */
    volatile uint32_t AHB1RSTR;   /* 0x10 */
    volatile uint32_t AHB2RSTR;   /* 0x14 */
    volatile uint32_t AHB3RSTR;   /* 0x18 */
    uint32_t reserved0;           /* 0x1C */
    volatile uint32_t APB1RSTR;   /* 0x20 */
    volatile uint32_t APB2RSTR;   /* 0x24 */
    uint32_t reserved1[2];        /* 0x28 */
    volatile uint32_t AHB1ENR;    /* 0x30 */
    volatile uint32_t AHB2ENR;    /* 0x34 */
    volatile uint32_t AHB3ENR;    /* 0x38 */
    uint32_t reserved2;           /* 0x3C */
    volatile uint32_t APB1ENR;    /* 0x40 */
    volatile uint32_t APB2ENR;    /* 0x44 */
    uint32_t reserved3[10];       /* 0x48 .. 0x6C */
    volatile uint32_t BDCR;       /* 0x70 */
    volatile uint32_t CSR;        /* 0x74 */
} stm32_rcc_t;
#define RCC ((stm32_rcc_t *)(uintptr_t)0x40023800u)

#define RCC_CR_HSION      (1u << 0)
#define RCC_CR_HSIRDY     (1u << 1)
#define RCC_CR_HSEON      (1u << 16)
#define RCC_CR_HSERDY     (1u << 17)
#define RCC_CR_HSEBYP     (1u << 18)
#define RCC_CR_CSSON      (1u << 19)
#define RCC_CR_PLLON      (1u << 24)
#define RCC_CR_PLLRDY     (1u << 25)

#define RCC_PLLCFGR_M(m)      ((uint32_t)(m) << 0)    /* 2..63, VCO input = src/M */
#define RCC_PLLCFGR_N(n)      ((uint32_t)(n) << 6)    /* 50..432, VCO = in*N */
#define RCC_PLLCFGR_P_DIV2    (0u << 16)              /* PLLP: 00 = /2 */
#define RCC_PLLCFGR_SRC_HSE   (1u << 22)
#define RCC_PLLCFGR_Q(q)      ((uint32_t)(q) << 24)   /* 2..15 */
#define RCC_PLLCFGR_R(r)      ((uint32_t)(r) << 28)   /* 2..7 */

#define RCC_CFGR_SW_MASK      (3u << 0)
#define RCC_CFGR_SW_HSI       (0u << 0)
#define RCC_CFGR_SW_HSE       (1u << 0)
#define RCC_CFGR_SW_PLLP      (2u << 0)
#define RCC_CFGR_SWS_MASK     (3u << 2)
#define RCC_CFGR_SWS_PLLP     (2u << 2)
#define RCC_CFGR_HPRE_DIV1    (0u << 4)
#define RCC_CFGR_PPRE1_MASK   (7u << 10)
#define RCC_CFGR_PPRE1_DIV4   (5u << 10)
#define RCC_CFGR_PPRE2_MASK   (7u << 13)
#define RCC_CFGR_PPRE2_DIV2   (4u << 13)

#define RCC_AHB1ENR_GPIOAEN   (1u << 0)
#define RCC_AHB1ENR_GPIOBEN   (1u << 1)
#define RCC_APB1ENR_CAN1EN    (1u << 25)
#define RCC_APB1ENR_PWREN     (1u << 28)
#define RCC_APB1RSTR_CAN1RST  (1u << 25)

#define RCC_CSR_LSION         (1u << 0)
#define RCC_CSR_LSIRDY        (1u << 1)
#define RCC_CSR_RMVF          (1u << 24)
#define RCC_CSR_BORRSTF       (1u << 25)
#define RCC_CSR_PINRSTF       (1u << 26)
#define RCC_CSR_PORRSTF       (1u << 27)
#define RCC_CSR_SFTRSTF       (1u << 28)
#define RCC_CSR_IWDGRSTF      (1u << 29)
#define RCC_CSR_WWDGRSTF      (1u << 30)
#define RCC_CSR_LPWRRSTF      (1u << 31)

/* ---- PWR, RM0390 section 5 -------------------------------------------- */
typedef struct {
    volatile uint32_t CR;         /* 0x00 */
    volatile uint32_t CSR;        /* 0x04 */
} stm32_pwr_t;
#define PWR ((stm32_pwr_t *)(uintptr_t)0x40007000u)

#define PWR_CR_VOS_SCALE1     (3u << 14)
#define PWR_CR_ODEN           (1u << 16)
#define PWR_CR_ODSWEN         (1u << 17)
#define PWR_CSR_VOSRDY        (1u << 14)
#define PWR_CSR_ODRDY         (1u << 16)
#define PWR_CSR_ODSWRDY       (1u << 17)

/* ---- FLASH interface, RM0390 section 3 -------------------------------- */
typedef struct {
    volatile uint32_t ACR;        /* 0x00 */
    volatile uint32_t KEYR;       /* 0x04 */
    volatile uint32_t OPTKEYR;    /* 0x08 */
    volatile uint32_t SR;         /* 0x0C */
    volatile uint32_t CR;         /* 0x10 */
    volatile uint32_t OPTCR;      /* 0x14 */
} stm32_flash_t;
#define FLASH ((stm32_flash_t *)(uintptr_t)0x40023C00u)

#define FLASH_ACR_LATENCY(ws) ((uint32_t)(ws) << 0)
#define FLASH_ACR_LATENCY_MASK (0xFu << 0)
#define FLASH_ACR_PRFTEN      (1u << 8)
#define FLASH_ACR_ICEN        (1u << 9)
#define FLASH_ACR_DCEN        (1u << 10)
#define FLASH_ACR_ICRST       (1u << 11)
#define FLASH_ACR_DCRST       (1u << 12)
#define FLASH_KEY1            0x45670123u
#define FLASH_KEY2            0xCDEF89ABu
#define FLASH_SR_EOP          (1u << 0)
#define FLASH_SR_OPERR        (1u << 1)
#define FLASH_SR_WRPERR       (1u << 4)
#define FLASH_SR_PGAERR       (1u << 5)
#define FLASH_SR_PGPERR       (1u << 6)
#define FLASH_SR_PGSERR       (1u << 7)
#define FLASH_SR_RDERR        (1u << 8)
#define FLASH_SR_ERRORS       (FLASH_SR_OPERR | FLASH_SR_WRPERR | FLASH_SR_PGAERR | \
                               FLASH_SR_PGPERR | FLASH_SR_PGSERR | FLASH_SR_RDERR)
#define FLASH_SR_BSY          (1u << 16)
#define FLASH_CR_PG           (1u << 0)
#define FLASH_CR_SER          (1u << 1)
#define FLASH_CR_SNB(n)       ((uint32_t)(n) << 3)
#define FLASH_CR_SNB_MASK     (0xFu << 3)
#define FLASH_CR_PSIZE_X32    (2u << 8)       /* 32-bit parallelism: VDD 2.7-3.6 V */
#define FLASH_CR_PSIZE_MASK   (3u << 8)
#define FLASH_CR_STRT         (1u << 16)
#define FLASH_CR_LOCK         (1u << 31)

/* ---- GPIO, RM0390 section 7 ------------------------------------------- */
typedef struct {
    volatile uint32_t MODER;      /* 0x00: 2 bits per pin, 10 = alternate function */
    volatile uint32_t OTYPER;     /* 0x04 */
    volatile uint32_t OSPEEDR;    /* 0x08 */
    volatile uint32_t PUPDR;      /* 0x0C */
    volatile uint32_t IDR;        /* 0x10 */
    volatile uint32_t ODR;        /* 0x14 */
    volatile uint32_t BSRR;       /* 0x18 */
    volatile uint32_t LCKR;       /* 0x1C */
    volatile uint32_t AFR[2];     /* 0x20, 0x24: 4 bits per pin */
} stm32_gpio_t;
#define GPIOA ((stm32_gpio_t *)(uintptr_t)0x40020000u)
#define GPIOB ((stm32_gpio_t *)(uintptr_t)0x40020400u)
#define GPIO_MODE_AF          2u
#define GPIO_SPEED_HIGH       2u
#define GPIO_PULL_UP          1u

/* ---- bxCAN1, RM0390 section 30 ---------------------------------------- */
typedef struct {
    volatile uint32_t TIR;        /* identifier and TX request */
    volatile uint32_t TDTR;       /* DLC */
    volatile uint32_t TDLR;       /* data bytes 0..3 */
    volatile uint32_t TDHR;       /* data bytes 4..7 */
} stm32_can_txmb_t;
typedef struct {
    volatile uint32_t RIR;
    volatile uint32_t RDTR;
    volatile uint32_t RDLR;
    volatile uint32_t RDHR;
} stm32_can_rxfifo_t;
typedef struct {
    volatile uint32_t FR1;
    volatile uint32_t FR2;
} stm32_can_filter_t;
typedef struct {
    volatile uint32_t MCR;        /* 0x000 */
    volatile uint32_t MSR;        /* 0x004 */
    volatile uint32_t TSR;        /* 0x008 */
    volatile uint32_t RF0R;       /* 0x00C */
    volatile uint32_t RF1R;       /* 0x010 */
    volatile uint32_t IER;        /* 0x014 */
    volatile uint32_t ESR;        /* 0x018 */
    volatile uint32_t BTR;        /* 0x01C */
    uint32_t reserved0[88];       /* 0x020 .. 0x17C */
    stm32_can_txmb_t TX[3];       /* 0x180 */
    stm32_can_rxfifo_t RX[2];     /* 0x1B0 */
    uint32_t reserved1[12];       /* 0x1D0 .. 0x1FC */
    volatile uint32_t FMR;        /* 0x200 */
    volatile uint32_t FM1R;       /* 0x204: 0 = mask mode, 1 = list mode */
    uint32_t reserved2;           /* 0x208 */
    volatile uint32_t FS1R;       /* 0x20C: 1 = single 32-bit scale */
    uint32_t reserved3;           /* 0x210 */
    volatile uint32_t FFA1R;      /* 0x214: 0 = FIFO0 */
    uint32_t reserved4;           /* 0x218 */
    volatile uint32_t FA1R;       /* 0x21C: 1 = active */
    uint32_t reserved5[8];        /* 0x220 .. 0x23C */
    stm32_can_filter_t FB[28];    /* 0x240 */
} stm32_can_t;
#define CAN1 ((stm32_can_t *)(uintptr_t)0x40006400u)

#define CAN_MCR_INRQ          (1u << 0)
#define CAN_MCR_SLEEP         (1u << 1)
#define CAN_MCR_TXFP          (1u << 2)   /* TX order = request order, not ID */
#define CAN_MCR_RFLM          (1u << 3)
#define CAN_MCR_NART          (1u << 4)
#define CAN_MCR_AWUM          (1u << 5)
#define CAN_MCR_ABOM          (1u << 6)   /* automatic bus-off management */
#define CAN_MCR_TTCM          (1u << 7)
#define CAN_MCR_RESET         (1u << 15)
#define CAN_MCR_DBF           (1u << 16)
#define CAN_MSR_INAK          (1u << 0)
#define CAN_MSR_SLAK          (1u << 1)
#define CAN_MSR_ERRI          (1u << 2)
#define CAN_TSR_RQCP0         (1u << 0)
#define CAN_TSR_RQCP1         (1u << 8)
#define CAN_TSR_RQCP2         (1u << 16)
#define CAN_TSR_TME0          (1u << 26)
#define CAN_TSR_CODE_SHIFT    24u
#define CAN_TSR_CODE_MASK     (3u << 24)
#define CAN_TSR_TME_ANY       (7u << 26)
#define CAN_RFR_FMP_MASK      (3u << 0)
#define CAN_RFR_FULL          (1u << 3)
#define CAN_RFR_FOVR          (1u << 4)
#define CAN_RFR_RFOM          (1u << 5)
#define CAN_IER_TMEIE         (1u << 0)
#define CAN_IER_FMPIE0        (1u << 1)
#define CAN_IER_FOVIE0        (1u << 3)
#define CAN_IER_EWGIE         (1u << 8)
#define CAN_IER_EPVIE         (1u << 9)
#define CAN_IER_BOFIE         (1u << 10)
#define CAN_IER_ERRIE         (1u << 15)
#define CAN_ESR_EWGF          (1u << 0)
#define CAN_ESR_EPVF          (1u << 1)
#define CAN_ESR_BOFF          (1u << 2)
#define CAN_ESR_LEC_SHIFT     4u
#define CAN_ESR_LEC_MASK      (7u << 4)
#define CAN_ESR_TEC_SHIFT     16u
#define CAN_ESR_REC_SHIFT     24u
#define CAN_BTR_BRP(x)        ((uint32_t)(x) << 0)    /* prescaler - 1 */
#define CAN_BTR_TS1(x)        ((uint32_t)(x) << 16)   /* BS1 tq - 1 */
#define CAN_BTR_TS2(x)        ((uint32_t)(x) << 20)   /* BS2 tq - 1 */
#define CAN_BTR_SJW(x)        ((uint32_t)(x) << 24)   /* SJW tq - 1 */
#define CAN_TIR_TXRQ          (1u << 0)
#define CAN_TIR_RTR           (1u << 1)
#define CAN_TIR_IDE           (1u << 2)
#define CAN_TIR_STID_SHIFT    21u
#define CAN_RIR_RTR           (1u << 1)
#define CAN_RIR_IDE           (1u << 2)
#define CAN_RDTR_DLC_MASK     0xFu
#define CAN_FMR_FINIT         (1u << 0)

/* ---- IWDG, RM0390 section 19 ------------------------------------------ */
typedef struct {
    volatile uint32_t KR;         /* 0x00 */
    volatile uint32_t PR;         /* 0x04 */
    volatile uint32_t RLR;        /* 0x08 */
    volatile uint32_t SR;         /* 0x0C */
} stm32_iwdg_t;
#define IWDG ((stm32_iwdg_t *)(uintptr_t)0x40003000u)
#define IWDG_KEY_RELOAD       0xAAAAu
#define IWDG_KEY_UNLOCK       0x5555u
#define IWDG_KEY_START        0xCCCCu
#define IWDG_SR_PVU           (1u << 0)
#define IWDG_SR_RVU           (1u << 1)

/* ---- DBGMCU: freeze the watchdog and CAN while the core is halted ----- */
#define DBGMCU_APB1_FZ        REG32(0xE0042008u)
#define DBGMCU_APB1_IWDG_STOP (1u << 12)
#define DBGMCU_APB1_CAN1_STOP (1u << 25)

/* ---- Cortex-M4 system control space (ARMv7-M ARM, chapter B3) -------- */
typedef struct {
    volatile uint32_t CSR;        /* 0xE000E010 */
    volatile uint32_t RVR;        /* reload, 24 bits */
    volatile uint32_t CVR;        /* current, counts down */
    volatile uint32_t CALIB;
} cm4_systick_t;
#define SYSTICK ((cm4_systick_t *)(uintptr_t)0xE000E010u)
#define SYSTICK_CSR_ENABLE    (1u << 0)
#define SYSTICK_CSR_TICKINT   (1u << 1)
#define SYSTICK_CSR_CLKSOURCE (1u << 2)   /* 1 = processor clock */
#define SYSTICK_CSR_COUNTFLAG (1u << 16)
#define SYSTICK_MAX_RELOAD    0x00FFFFFFu

#define NVIC_ISER(n)          REG32(0xE000E100u + 4u * (uint32_t)(n))
#define NVIC_ICER(n)          REG32(0xE000E180u + 4u * (uint32_t)(n))
#define NVIC_ICPR(n)          REG32(0xE000E280u + 4u * (uint32_t)(n))
#define NVIC_IPR_BYTE(irq)    (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (uint32_t)(irq)))
#define SCB_VTOR              REG32(0xE000ED08u)
#define SCB_AIRCR             REG32(0xE000ED0Cu)
#define SCB_AIRCR_VECTKEY     (0x05FAu << 16)
#define SCB_AIRCR_SYSRESETREQ (1u << 2)
#define SCB_SHPR3             REG32(0xE000ED20u)   /* byte 3 = SysTick priority */

/* STM32F446 interrupt numbers (position in the vector table minus 16). */
#define IRQ_CAN1_TX           19
#define IRQ_CAN1_RX0          20
#define IRQ_CAN1_RX1          21
#define IRQ_CAN1_SCE          22
#define STM32F446_IRQ_COUNT   97

/* STM32F4 implements 4 priority bits in the top of each byte. */
#define NVIC_PRIO(p)          ((uint8_t)((p) << 4))

static inline __attribute__((always_inline)) void cm4_irq_enable(int irq)
{
    NVIC_ISER((uint32_t)irq >> 5) = 1u << ((uint32_t)irq & 31u);
}

static inline __attribute__((always_inline)) void cm4_irq_disable(int irq)
{
    NVIC_ICER((uint32_t)irq >> 5) = 1u << ((uint32_t)irq & 31u);
}

/* Critical section: save PRIMASK, mask interrupts; restore the saved state. */
static inline __attribute__((always_inline)) uint32_t cm4_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask) : : "memory");
    return primask;
}

static inline __attribute__((always_inline)) void cm4_irq_restore(uint32_t primask)
{
    __asm__ volatile("msr primask, %0" : : "r"(primask) : "memory");
}

static inline __attribute__((always_inline)) void cm4_dsb(void) { __asm__ volatile("dsb" : : : "memory"); }
static inline __attribute__((always_inline)) void cm4_isb(void) { __asm__ volatile("isb" : : : "memory"); }
static inline __attribute__((always_inline)) void cm4_wfi(void) { __asm__ volatile("wfi" : : : "memory"); }

#endif /* STM32F446_REGS_H */
