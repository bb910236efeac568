/*
 * crc.h - the two CRCs of the node.
 *   CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final XOR 0xFF, not reflected), as used by
 *   AUTOSAR E2E profile 1: protects every cyclic CAN frame (see e2e.h).
 *   CRC-32 IEEE 802.3 (poly 0x04C11DB7 reflected = 0xEDB88320, init/final XOR
 *   0xFFFFFFFF): protects saved parameter records (see pstore.h).
 * Check values: crc_8_j1850("123456789") = 0x4B, crc_32("123456789") = 0xCBF43926.
 */
#ifndef CRC_H
#define CRC_H

#include <stddef.h>
#include <stdint.h>

/* CRC-8 SAE J1850 of data[0..len-1]. */
uint8_t crc_8_j1850(const uint8_t *data, size_t len);

/* Incremental form: state = CRC_8_J1850_INIT; state = crc_8_j1850_update(state, ...)...;
 * result = state ^ CRC_8_J1850_XOROUT. */
#define CRC_8_J1850_INIT 0xFFu
#define CRC_8_J1850_XOROUT 0xFFu
uint8_t crc_8_j1850_update(uint8_t state, const uint8_t *data, size_t len);

/* CRC-32 IEEE of data[0..len-1]. */
uint32_t crc_32(const uint8_t *data, size_t len);

#endif /* CRC_H */
