#include "crc.h"

uint8_t crc_8_j1850_update(uint8_t state, const uint8_t *data, size_t len)
{
    uint32_t crc = state;
    for (size_t i = 0; i < len; i++) {
        crc ^= data[i];
        for (int b = 0; b < 8; b++) {
            crc = (crc & 0x80u) ? ((crc << 1) ^ 0x1Du) : (crc << 1);
            crc &= 0xFFu;
        }
    }
    return (uint8_t)crc;
}

uint8_t crc_8_j1850(const uint8_t *data, size_t len)
{
    return (uint8_t)(crc_8_j1850_update(CRC_8_J1850_INIT, data, len) ^ CRC_8_J1850_XOROUT);
}

uint32_t crc_32(const uint8_t *data, size_t len)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc ^= data[i];
        for (int b = 0; b < 8; b++) {
            crc = (crc & 1u) ? ((crc >> 1) ^ 0xEDB88320u) : (crc >> 1);
        }
    }
    return crc ^ 0xFFFFFFFFu;
}
