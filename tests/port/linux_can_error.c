/*
 * The Linux port's CAN error state on the host: SocketCAN error frames (argv pairs:
 * can_id hex, 8 data bytes hex) folded one after another by hal_linux_can_error
 * (firmware/port/linux/hal_linux.c). After each frame one line:
 *   tx_errors rx_errors state last_error bus_off_count bus_off_recoveries rx_overruns
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hal.h"
#include "hal_linux.h"

int main(int argc, char **argv)
{
    hal_can_status_t st;
    memset(&st, 0, sizeof st);
    for (int i = 1; i + 1 < argc; i += 2) {
        uint32_t id = (uint32_t)strtoul(argv[i], 0, 16);
        uint8_t d[8] = {0};
        const char *hex = argv[i + 1];
        for (size_t b = 0; b < 8 && hex[2 * b] != '\0' && hex[2 * b + 1] != '\0'; b++) {
            char byte[3] = {hex[2 * b], hex[2 * b + 1], '\0'};
            d[b] = (uint8_t)strtoul(byte, 0, 16);
        }
        hal_linux_can_error(&st, id, d);
        printf("%u %u %u %u %lu %lu %lu\n", st.tx_errors, st.rx_errors, st.state, st.last_error,
               (unsigned long)st.bus_off_count, (unsigned long)st.bus_off_recoveries,
               (unsigned long)st.rx_overruns);
    }
    return 0;
}
