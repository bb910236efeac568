/* Pure error-state arithmetic (ESR decoding, bxCAN -> hal.h status), kept apart from the
 * register code so the host tests it (tests/target/test_target.py). */
#include "hal.h"
#include "hal_stm32.h"
#include "stm32f446_regs.h"

void bxcan_esr_decode(uint32_t esr, bxcan_status_t *out)
{
    out->tec = (uint8_t)((esr >> CAN_ESR_TEC_SHIFT) & 0xFFu);
    out->rec = (uint8_t)((esr >> CAN_ESR_REC_SHIFT) & 0xFFu);
    out->error_warning = (esr & CAN_ESR_EWGF) != 0u;
    out->error_passive = (esr & CAN_ESR_EPVF) != 0u;
    out->bus_off = (esr & CAN_ESR_BOFF) != 0u;
    out->last_error_code = (uint8_t)((esr & CAN_ESR_LEC_MASK) >> CAN_ESR_LEC_SHIFT);
}

void hal_stm32_can_convert(const bxcan_status_t *b, hal_can_status_t *st)
{
    st->tx_errors = b->tec;
    st->rx_errors = b->rec;
    /* the flags are the hardware's; bus off implies passive, whatever TEC reads then */
    st->state = (uint8_t)((b->error_warning ? HAL_CAN_ST_WARNING : 0u)
                        | (b->error_passive || b->bus_off ? HAL_CAN_ST_PASSIVE : 0u)
                        | (b->bus_off ? HAL_CAN_ST_BUS_OFF : 0u));
    st->last_error = (uint8_t)(b->last_error_code & 7u);   /* same numbering as HAL_CAN_LEC_* */
    st->bus_off_count = b->bus_off_count;
    st->bus_off_recoveries = b->bus_off_recoveries;
    st->rx_overruns = b->rx_overruns;
}
