/*
 * The two persistent records of hal.h on the STM32F446 flash:
 *   record 0 = sector 6 at 0x08040000, record 1 = sector 7 at 0x08060000, 128 KB each,
 * reserved by the linker script (code and constants end below 0x08040000).
 * The app keeps its alternating records (sequence number + CRC) in them; this module
 * only erases, programs and reads.
 *
 * Erase and program run from SRAM with interrupts masked and feed the watchdog while
 * the flash is busy: a 128 KB sector erase takes 1..2 s (datasheet t_ERASE128KB), during
 * which no control tick runs and CAN frames beyond the 3-deep hardware FIFO are lost
 * (counted). The app erases only in its safe state. Aligned words are programmed with
 * 32-bit parallelism (needs VDD 2.7..3.6 V, as on a Nucleo at 3.3 V), the unaligned head
 * and tail bytes with 8-bit parallelism.
 */
#ifndef FLEXARM_FLASH_STM32_H
#define FLEXARM_FLASH_STM32_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define FLASH_STM32_RECORDS      2u
#define FLASH_STM32_SECTOR_FIRST 6u
#define FLASH_STM32_RECORD_SIZE  (128u * 1024u)

/* Read address of a record (NULL when record is out of range). */
const volatile uint8_t *flash_stm32_record(uint32_t record);

/* Erases the record's sector to 0xFF and checks it reads back erased. Blocks 1..2 s. */
bool flash_stm32_erase(uint32_t record);

/* Programs len bytes at offset of an erased record and checks the read-back.
 * false on a range error, a controller error, or bits that were not erased. */
bool flash_stm32_write(uint32_t record, size_t offset, const uint8_t *buf, size_t len);

#endif
