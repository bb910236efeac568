/*
 * The STM32 port's error-state path on the host: ESR register values (argv, hex) through
 * bxcan_esr_decode and hal_stm32_can_convert (firmware/port/stm32f446/bxcan_status.c),
 * with driver counters bus_off_count = 3, bus_off_recoveries = 2, rx_overruns = 7.
 * One line per value: tec rec warning passive bus_off lec | hal: tx rx state lec boc rec ovr
 */
#include <stdio.h>
#include <stdlib.h>

#include "bxcan.h"
#include "hal.h"
#include "hal_stm32.h"

int main(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        uint32_t esr = (uint32_t)strtoul(argv[i], 0, 16);
        bxcan_status_t b = {0};
        b.bus_off_count = 3u;
        b.bus_off_recoveries = 2u;
        b.rx_overruns = 7u;
        b.tx_frames = 99u;
        bxcan_esr_decode(esr, &b);
        hal_can_status_t st;
        hal_stm32_can_convert(&b, &st);
        printf("%u %u %d %d %d %u | %u %u %u %u %lu %lu %lu\n", b.tec, b.rec, b.error_warning,
               b.error_passive, b.bus_off, b.last_error_code, st.tx_errors, st.rx_errors, st.state,
               st.last_error, (unsigned long)st.bus_off_count, (unsigned long)st.bus_off_recoveries,
               (unsigned long)st.rx_overruns);
    }
    return 0;
}
