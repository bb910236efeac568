#include "bxcan.h"
#include "stm32f446_regs.h"

#define BXCAN_INIT_POLLS 2000000u

static bxcan_frame_t bxcan_rx_ring[BXCAN_RX_RING];
static volatile uint32_t bxcan_rx_head;   /* written by the RX interrupt */
static volatile uint32_t bxcan_rx_tail;   /* written by thread mode */
static bxcan_frame_t bxcan_tx_ring[BXCAN_TX_RING];
static volatile uint32_t bxcan_tx_head;   /* written by bxcan_send (interrupts masked) */
static volatile uint32_t bxcan_tx_tail;   /* written with interrupts masked */
static volatile bxcan_status_t bxcan_counters;
static bool bxcan_running;
static volatile bool bxcan_in_bus_off;    /* last bus-off state seen, so each entry counts once */

static void bxcan_pin_af9(stm32_gpio_t *port, uint32_t pin, bool pull_up)
{
    port->MODER = (port->MODER & ~(3u << (2u * pin))) | (GPIO_MODE_AF << (2u * pin));
    port->OSPEEDR = (port->OSPEEDR & ~(3u << (2u * pin))) | (GPIO_SPEED_HIGH << (2u * pin));
    port->PUPDR = (port->PUPDR & ~(3u << (2u * pin))) | ((pull_up ? GPIO_PULL_UP : 0u) << (2u * pin));
    port->OTYPER &= ~(1u << pin);
    uint32_t reg = pin >> 3;
    uint32_t shift = 4u * (pin & 7u);
    port->AFR[reg] = (port->AFR[reg] & ~(0xFu << shift)) | (9u << shift);
}

static bool bxcan_wait_msr(uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0; i < BXCAN_INIT_POLLS; i++) {
        if ((CAN1->MSR & mask) == want) {
            return true;
        }
    }
    return false;
}

/* 16-bit filter word: STID[10:0] at bits 15:5, RTR bit 4, IDE bit 3, EXID[17:15] bits 2:0. */
#define BXCAN_F16_RTR_IDE 0x18u

bool bxcan_set_filters(const bxcan_filter_t *filters, uint32_t count)
{
    if (count > BXCAN_MAX_FILTERS) {
        return false;
    }
    CAN1->FMR |= CAN_FMR_FINIT;
    CAN1->FA1R = 0u;
    CAN1->FM1R = 0u;                  /* mask mode */
    CAN1->FS1R = 0u;                  /* dual 16-bit scale */
    CAN1->FFA1R = 0u;                 /* all to FIFO0 */
    for (uint32_t b = 0; b < (count + 1u) / 2u; b++) {
        const bxcan_filter_t *f0 = &filters[2u * b];
        const bxcan_filter_t *f1 = 2u * b + 1u < count ? &filters[2u * b + 1u] : f0;
        /* RTR and IDE are compared (must be 0): only standard data frames pass. */
        CAN1->FB[b].FR1 = ((uint32_t)(f0->id & 0x7FFu) << 5)
                        | ((((uint32_t)(f0->mask & 0x7FFu) << 5) | BXCAN_F16_RTR_IDE) << 16);
        CAN1->FB[b].FR2 = ((uint32_t)(f1->id & 0x7FFu) << 5)
                        | ((((uint32_t)(f1->mask & 0x7FFu) << 5) | BXCAN_F16_RTR_IDE) << 16);
        CAN1->FA1R |= 1u << b;
    }
    CAN1->FMR &= ~CAN_FMR_FINIT;
    return true;
}

bool bxcan_init(const bxcan_config_t *cfg)
{
    bxcan_timing_t t;
    bxcan_running = false;
    if (!bxcan_timing_compute(cfg->pclk1_hz, cfg->bitrate, &t)) {
        return false;
    }
    if (cfg->pins == BXCAN_PINS_PA11_PA12) {
        RCC->AHB1ENR |= RCC_AHB1ENR_GPIOAEN;
        (void)RCC->AHB1ENR;
        bxcan_pin_af9(GPIOA, 11u, true);
        bxcan_pin_af9(GPIOA, 12u, false);
    } else {
        RCC->AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
        (void)RCC->AHB1ENR;
        bxcan_pin_af9(GPIOB, 8u, true);
        bxcan_pin_af9(GPIOB, 9u, false);
    }
    RCC->APB1ENR |= RCC_APB1ENR_CAN1EN;
    RCC->APB1RSTR |= RCC_APB1RSTR_CAN1RST;
    RCC->APB1RSTR &= ~RCC_APB1RSTR_CAN1RST;
    (void)RCC->APB1ENR;

    CAN1->MCR = CAN_MCR_INRQ;        /* leaves sleep, requests init */
    if (!bxcan_wait_msr(CAN_MSR_INAK | CAN_MSR_SLAK, CAN_MSR_INAK)) {
        return false;
    }
    /* ABOM: hardware recovery from bus-off; TXFP: mailboxes leave in request order;
     * automatic retransmission stays on (NART = 0); FIFO overrun keeps old frames (RFLM = 0). */
    CAN1->MCR = CAN_MCR_INRQ | CAN_MCR_ABOM | CAN_MCR_TXFP;
    CAN1->BTR = CAN_BTR_BRP(t.brp - 1u) | CAN_BTR_TS1(t.tseg1 - 1u) | CAN_BTR_TS2(t.tseg2 - 1u)
              | CAN_BTR_SJW(t.sjw - 1u) | (cfg->loopback ? ((1u << 30) | (1u << 31)) : 0u);
    (void)bxcan_set_filters(0, 0u);

    bxcan_rx_head = bxcan_rx_tail = 0u;
    bxcan_tx_head = bxcan_tx_tail = 0u;
    CAN1->IER = CAN_IER_TMEIE | CAN_IER_FMPIE0 | CAN_IER_FOVIE0
              | CAN_IER_EWGIE | CAN_IER_EPVIE | CAN_IER_BOFIE | CAN_IER_ERRIE;
    NVIC_IPR_BYTE(IRQ_CAN1_RX0) = NVIC_PRIO(1);
    NVIC_IPR_BYTE(IRQ_CAN1_TX) = NVIC_PRIO(2);
    NVIC_IPR_BYTE(IRQ_CAN1_SCE) = NVIC_PRIO(2);
    cm4_irq_enable(IRQ_CAN1_RX0);
    cm4_irq_enable(IRQ_CAN1_TX);
    cm4_irq_enable(IRQ_CAN1_SCE);

    CAN1->MCR &= ~CAN_MCR_INRQ;      /* joins after 11 recessive bits */
    if (!bxcan_wait_msr(CAN_MSR_INAK, 0u)) {
        return false;
    }
    bxcan_running = true;
    return true;
}

/* Caller masks interrupts. Returns false when all three mailboxes are busy. */
static bool bxcan_load_mailbox(const bxcan_frame_t *f)
{
    uint32_t tsr = CAN1->TSR;
    if ((tsr & CAN_TSR_TME_ANY) == 0u) {
        return false;
    }
    uint32_t mb = (tsr & CAN_TSR_CODE_MASK) >> CAN_TSR_CODE_SHIFT;
    uint32_t lo = (uint32_t)f->data[0] | ((uint32_t)f->data[1] << 8)
                | ((uint32_t)f->data[2] << 16) | ((uint32_t)f->data[3] << 24);
    uint32_t hi = (uint32_t)f->data[4] | ((uint32_t)f->data[5] << 8)
                | ((uint32_t)f->data[6] << 16) | ((uint32_t)f->data[7] << 24);
    CAN1->TX[mb].TDTR = (uint32_t)(f->dlc > 8u ? 8u : f->dlc);
    CAN1->TX[mb].TDLR = lo;
    CAN1->TX[mb].TDHR = hi;
    CAN1->TX[mb].TIR = ((uint32_t)(f->id & 0x7FFu) << CAN_TIR_STID_SHIFT) | CAN_TIR_TXRQ;
    bxcan_counters.tx_frames = bxcan_counters.tx_frames + 1u;
    return true;
}

bool bxcan_send(const bxcan_frame_t *frame)
{
    bool ok = true;
    if (!bxcan_running) {
        return false;
    }
    uint32_t primask = cm4_irq_save();
    /* Ring first when it holds frames, so order is kept. */
    if (bxcan_tx_head == bxcan_tx_tail && bxcan_load_mailbox(frame)) {
        ok = true;
    } else if (bxcan_tx_head - bxcan_tx_tail < BXCAN_TX_RING) {
        bxcan_tx_ring[bxcan_tx_head & (BXCAN_TX_RING - 1u)] = *frame;
        bxcan_tx_head = bxcan_tx_head + 1u;
    } else {
        bxcan_counters.tx_dropped = bxcan_counters.tx_dropped + 1u;
        ok = false;
    }
    cm4_irq_restore(primask);
    return ok;
}

bool bxcan_receive(bxcan_frame_t *frame)
{
    uint32_t tail = bxcan_rx_tail;
    if (tail == bxcan_rx_head) {
        return false;
    }
    *frame = bxcan_rx_ring[tail & (BXCAN_RX_RING - 1u)];
    __asm__ volatile("" : : : "memory");
    bxcan_rx_tail = tail + 1u;
    return true;
}

/* Caller masks interrupts (or runs in the SCE handler). */
static void bxcan_track_bus_off(bool bus_off)
{
    if (bus_off && !bxcan_in_bus_off) {
        bxcan_counters.bus_off_count = bxcan_counters.bus_off_count + 1u;
    } else if (!bus_off && bxcan_in_bus_off) {
        bxcan_counters.bus_off_recoveries = bxcan_counters.bus_off_recoveries + 1u;
    }
    bxcan_in_bus_off = bus_off;
}

void bxcan_get_status(bxcan_status_t *out)
{
    uint32_t primask = cm4_irq_save();
    bxcan_esr_decode(CAN1->ESR, out);
    bxcan_track_bus_off(out->bus_off);  /* ABOM recovers without an interrupt */
    out->bus_off_count = bxcan_counters.bus_off_count;
    out->bus_off_recoveries = bxcan_counters.bus_off_recoveries;
    out->error_interrupts = bxcan_counters.error_interrupts;
    out->rx_frames = bxcan_counters.rx_frames;
    out->rx_overruns = bxcan_counters.rx_overruns;
    out->tx_frames = bxcan_counters.tx_frames;
    out->tx_dropped = bxcan_counters.tx_dropped;
    cm4_irq_restore(primask);
}

void CAN1_TX_IRQHandler(void)
{
    CAN1->TSR = CAN_TSR_RQCP0 | CAN_TSR_RQCP1 | CAN_TSR_RQCP2;   /* write 1 to clear */
    while (bxcan_tx_tail != bxcan_tx_head) {
        if (!bxcan_load_mailbox(&bxcan_tx_ring[bxcan_tx_tail & (BXCAN_TX_RING - 1u)])) {
            break;
        }
        bxcan_tx_tail = bxcan_tx_tail + 1u;
    }
}

void CAN1_RX0_IRQHandler(void)
{
    while ((CAN1->RF0R & CAN_RFR_FMP_MASK) != 0u) {
        uint32_t rir = CAN1->RX[0].RIR;
        uint32_t rdtr = CAN1->RX[0].RDTR;
        uint32_t lo = CAN1->RX[0].RDLR;
        uint32_t hi = CAN1->RX[0].RDHR;
        CAN1->RF0R = CAN_RFR_RFOM;    /* release the FIFO slot */
        if ((rir & (CAN_RIR_IDE | CAN_RIR_RTR)) != 0u) {
            continue;                 /* filters already exclude these; belt and braces */
        }
        uint32_t head = bxcan_rx_head;
        if (head - bxcan_rx_tail >= BXCAN_RX_RING) {
            bxcan_counters.rx_overruns = bxcan_counters.rx_overruns + 1u;
            continue;
        }
        bxcan_frame_t *f = &bxcan_rx_ring[head & (BXCAN_RX_RING - 1u)];
        f->id = (uint16_t)(rir >> CAN_TIR_STID_SHIFT);
        uint32_t dlc = rdtr & CAN_RDTR_DLC_MASK;
        f->dlc = (uint8_t)(dlc > 8u ? 8u : dlc);
        for (uint32_t i = 0; i < 4u; i++) {
            f->data[i] = (uint8_t)(lo >> (8u * i));
            f->data[4u + i] = (uint8_t)(hi >> (8u * i));
        }
        __asm__ volatile("" : : : "memory");
        bxcan_rx_head = head + 1u;
        bxcan_counters.rx_frames = bxcan_counters.rx_frames + 1u;
    }
    if ((CAN1->RF0R & CAN_RFR_FOVR) != 0u) {
        CAN1->RF0R = CAN_RFR_FOVR;
        bxcan_counters.rx_overruns = bxcan_counters.rx_overruns + 1u;
    }
}

void CAN1_SCE_IRQHandler(void)
{
    bxcan_track_bus_off((CAN1->ESR & CAN_ESR_BOFF) != 0u);
    bxcan_counters.error_interrupts = bxcan_counters.error_interrupts + 1u;
    CAN1->MSR = CAN_MSR_ERRI;         /* write 1 to clear */
}
