#include "semihost.h"

#define SH_SYS_OPEN   0x01
#define SH_SYS_CLOSE  0x02
#define SH_SYS_WRITE0 0x04
#define SH_SYS_WRITE  0x05
#define SH_SYS_READ   0x06
#define SH_SYS_EXIT   0x18
#define SH_ADP_APPLICATION_EXIT 0x20026u
#define SH_ADP_RUNTIME_ERROR    0x20023u

static int32_t semihost_call(int32_t op, const void *arg)
{
    register int32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static size_t semihost_strlen(const char *s)
{
    size_t n = 0;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

void semihost_puts(const char *s)
{
    (void)semihost_call(SH_SYS_WRITE0, s);
}

void semihost_put_u32(const char *label, uint32_t value)
{
    char buf[16];
    int n = 0;
    char digits[12];
    do {
        digits[n++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value != 0u);
    int k = 0;
    buf[k++] = ' ';
    while (n > 0) {
        buf[k++] = digits[--n];
    }
    buf[k++] = '\n';
    buf[k] = '\0';
    semihost_puts(label);
    semihost_puts(buf);
}

int32_t semihost_open(const char *path, int write)
{
    uint32_t args[3] = { (uint32_t)(uintptr_t)path, write ? 5u : 1u, (uint32_t)semihost_strlen(path) };
    return semihost_call(SH_SYS_OPEN, args);
}

size_t semihost_read(int32_t fd, void *buf, size_t len)
{
    uint32_t args[3] = { (uint32_t)fd, (uint32_t)(uintptr_t)buf, (uint32_t)len };
    int32_t not_read = semihost_call(SH_SYS_READ, args);
    if (not_read < 0 || (size_t)not_read > len) {
        return 0;
    }
    return len - (size_t)not_read;
}

int semihost_write(int32_t fd, const void *buf, size_t len)
{
    uint32_t args[3] = { (uint32_t)fd, (uint32_t)(uintptr_t)buf, (uint32_t)len };
    return semihost_call(SH_SYS_WRITE, args) == 0 ? 0 : -1;
}

void semihost_close(int32_t fd)
{
    uint32_t args[1] = { (uint32_t)fd };
    (void)semihost_call(SH_SYS_CLOSE, args);
}

void semihost_exit(int status)
{
    (void)semihost_call(SH_SYS_EXIT, (const void *)(uintptr_t)(status == 0 ? SH_ADP_APPLICATION_EXIT
                                                                          : SH_ADP_RUNTIME_ERROR));
    for (;;) {
    }
}
