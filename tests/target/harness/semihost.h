/*
 * ARM semihosting (bkpt 0xAB on M-profile) as QEMU implements it with
 * -semihosting-config enable=on,target=native: console output, host files
 * relative to QEMU's working directory, and exit with a status.
 */
#ifndef FLEXARM_SEMIHOST_H
#define FLEXARM_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* Writes a NUL-terminated string to QEMU's stdout. */
void semihost_puts(const char *s);

/* Writes "label value\n" with value in decimal. */
void semihost_put_u32(const char *label, uint32_t value);

/* Opens a host file; write != 0 creates/truncates it. Returns a handle, -1 on error. */
int32_t semihost_open(const char *path, int write);

/* Reads up to len bytes; returns the number of bytes read (0 at end of file). */
size_t semihost_read(int32_t fd, void *buf, size_t len);

/* Writes len bytes; returns 0 on success, -1 when not everything was written. */
int semihost_write(int32_t fd, const void *buf, size_t len);

void semihost_close(int32_t fd);

/* Ends QEMU: status 0 exits 0 (ADP_Stopped_ApplicationExit), anything else exits 1. */
void semihost_exit(int status) __attribute__((noreturn));

#endif
