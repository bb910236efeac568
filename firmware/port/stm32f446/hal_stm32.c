#include "hal.h"
#include "hal_stm32.h"

#include "flash_stm32.h"
#include "iwdg.h"
#include "stm32f446_regs.h"
#include "systick.h"

static hal_stm32_info_t hal_stm32_state;
static bool hal_stm32_started;            /* first hal_tick_wait seen */
static uint32_t hal_stm32_origin;         /* SysTick count of tick index 0 */
static uint32_t hal_stm32_current;        /* SysTick count of the tick in progress */
static uint32_t hal_stm32_deadline_counts;
static bool hal_stm32_deadline_passed;
static uint32_t hal_stm32_lost_ticks;
static hal_tick_timing_t hal_stm32_timing;  /* lateness of each tick start (hal.h) */
static uint32_t hal_stm32_counts_per_us;

hal_stm32_info_t hal_stm32_init(void)
{
    hal_stm32_info_t *s = &hal_stm32_state;
    s->clock = clock_init();
    s->reset_flags = clock_reset_flags();
    s->tick_ok = systick_init(s->clock.hclk_hz, HAL_STM32_TICK_HZ);
    hal_stm32_counts_per_us = s->clock.hclk_hz / 1000000u;
    hal_stm32_deadline_counts = hal_stm32_counts_per_us * HAL_STM32_SENSOR_DEADLINE_US;
    bxcan_config_t cfg = { s->clock.pclk1_hz, HAL_STM32_CAN_BITRATE, BXCAN_PINS_PB8_PB9, false };
    s->can_ok = bxcan_init(&cfg);
    s->watchdog_ms = iwdg_start();
    __asm__ volatile("cpsie i" : : : "memory");
    return *s;
}

void hal_stm32_can_status(bxcan_status_t *out)
{
    bxcan_get_status(out);
}

int hal_can_status(hal_can_status_t *st)
{
    bxcan_status_t b = {0};
    if (!hal_stm32_state.can_ok) {
        /* never joined the bus: nothing to count, and the controller is not touched */
        hal_stm32_can_convert(&b, st);
        return HAL_EIO;
    }
    bxcan_get_status(&b);
    hal_stm32_can_convert(&b, st);
    return HAL_OK;
}

uint32_t hal_stm32_overruns(void)
{
    return hal_stm32_lost_ticks;
}

/* ---- CAN ---------------------------------------------------------------- */

int hal_can_set_filters(const hal_can_filter_t *filters, size_t count)
{
    bxcan_filter_t f[BXCAN_MAX_FILTERS];
    if (count > HAL_CAN_MAX_FILTERS || count > BXCAN_MAX_FILTERS || (count > 0u && filters == 0)) {
        return HAL_EINVAL;
    }
    for (size_t i = 0; i < count; i++) {
        f[i].id = filters[i].id;
        f[i].mask = filters[i].mask;
    }
    return bxcan_set_filters(f, (uint32_t)count) ? HAL_OK : HAL_EINVAL;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    bxcan_status_t st;
    if (!hal_stm32_state.can_ok) {
        return HAL_EIO;
    }
    bxcan_get_status(&st);
    if (st.bus_off) {
        return HAL_EIO;
    }
    bxcan_frame_t f;
    f.id = frame->id;
    f.dlc = frame->len > HAL_CAN_MAX_DLC ? (uint8_t)HAL_CAN_MAX_DLC : frame->len;
    for (uint32_t i = 0; i < 8u; i++) {
        f.data[i] = frame->data[i];
    }
    return bxcan_send(&f) ? HAL_OK : HAL_EFULL;
}

int hal_can_receive(hal_can_frame_t *frame)
{
    bxcan_frame_t f;
    if (!hal_stm32_state.can_ok) {
        return HAL_EIO;
    }
    if (!bxcan_receive(&f)) {
        return 0;
    }
    frame->id = f.id;
    frame->len = f.dlc;
    for (uint32_t i = 0; i < 8u; i++) {
        frame->data[i] = f.data[i];
    }
    return 1;
}

int hal_can_wait(hal_can_frame_t *frame)
{
    for (;;) {
        int r = hal_can_receive(frame);
        if (r != 0) {
            return r;
        }
        if (hal_stm32_deadline_passed) {
            return 0;
        }
        /* the tick moved on, or the deadline inside this tick passed */
        if (systick_count() != hal_stm32_current || systick_phase() >= hal_stm32_deadline_counts) {
            hal_stm32_deadline_passed = true;
            return 0;
        }
    }
}

/* ---- tick ----------------------------------------------------------------- */

/* Count a tick start `late_us` after its deadline into the lateness histogram. */
static void hal_stm32_count_late(uint32_t late_us)
{
    static const uint32_t bound_us[HAL_LATE_BINS - 1u] = HAL_LATE_BIN_US;
    unsigned b = 0;
    while (b < HAL_LATE_BINS - 1u && late_us >= bound_us[b]) {
        b++;
    }
    hal_stm32_timing.late[b]++;
    if (late_us > hal_stm32_timing.late_max_us) {
        hal_stm32_timing.late_max_us = late_us;
    }
}

int hal_tick_timing(hal_tick_timing_t *t)
{
    *t = hal_stm32_timing;
    return HAL_OK;
}

bool hal_tick_wait(uint32_t *tick)
{
    uint32_t now = systick_count();
    if (!hal_stm32_state.tick_ok) {
        return false;
    }
    if (!hal_stm32_started) {
        while (systick_count() == now) {
            cm4_wfi();
        }
        hal_stm32_started = true;
        hal_stm32_origin = systick_count();
        hal_stm32_current = hal_stm32_origin;
        hal_stm32_count_late(0u);
    } else {
        if (systick_count() != hal_stm32_current) {
            hal_stm32_timing.deadline_miss++;  /* this tick's work ran into the next one */
        }
        while (systick_count() == hal_stm32_current) {
            cm4_wfi();
        }
        /* the count and the phase inside it, read consistently around a reload */
        uint32_t phase;
        do {
            now = systick_count();
            phase = systick_phase();
        } while (systick_count() != now);
        uint32_t whole = now - hal_stm32_current - 1u;  /* ticks past the one waited for */
        uint32_t late_us = hal_stm32_counts_per_us ? phase / hal_stm32_counts_per_us : 0u;
        late_us = whole >= 4294966u ? 0xFFFFFFFFu : late_us + whole * 1000u;
        hal_stm32_count_late(late_us);
        hal_stm32_lost_ticks += now - hal_stm32_current - 1u;
        hal_stm32_current = now;
    }
    hal_stm32_deadline_passed = false;
    iwdg_feed();                          /* the previous tick completed */
    *tick = hal_stm32_current - hal_stm32_origin;
    return true;
}

/* ---- storage -------------------------------------------------------------- */

size_t hal_storage_size(void)
{
    return FLASH_STM32_RECORD_SIZE;
}

static bool hal_storage_range(uint32_t record, size_t offset, size_t len)
{
    return record < HAL_STORAGE_RECORDS && offset <= FLASH_STM32_RECORD_SIZE
        && len <= FLASH_STM32_RECORD_SIZE - offset;
}

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    if (!hal_storage_range(record, offset, len) || (len > 0u && buf == 0)) {
        return HAL_EINVAL;
    }
    const volatile uint8_t *src = flash_stm32_record(record) + offset;
    uint8_t *dst = buf;
    for (size_t i = 0; i < len; i++) {
        dst[i] = src[i];
    }
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    if (!hal_storage_range(record, offset, len) || (len > 0u && buf == 0)) {
        return HAL_EINVAL;
    }
    return flash_stm32_write(record, offset, buf, len) ? HAL_OK : HAL_EIO;
}

int hal_storage_erase(uint32_t record)
{
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    return flash_stm32_erase(record) ? HAL_OK : HAL_EIO;
}
