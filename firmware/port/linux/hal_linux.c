/* hal.h for Linux: SocketCAN raw socket, timerfd or lockstep ticks, storage file. */
#include "hal_linux.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "hal.h"

#define LX_RECORD_BYTES 1024u

static int lx_sock = -1;
static int lx_timer = -1;
static hal_linux_config_t lx_cfg;
static volatile sig_atomic_t lx_stop;
static uint32_t lx_deadline_us = 800;
static uint32_t lx_tick;
static uint32_t lx_ticks_started;
static struct timespec lx_t0;          /* real-time: time of tick 0 */
static struct timespec lx_tick_start;  /* start of the current tick */
static bool lx_deadline_passed;
static uint8_t lx_store[HAL_STORAGE_RECORDS][LX_RECORD_BYTES];
static hal_can_status_t lx_can_st;     /* folded from error frames; zeros on vcan */
static hal_tick_timing_t lx_timing;    /* real-time mode: lateness of each tick start */

static int64_t lx_ns(const struct timespec *t)
{
    return (int64_t)t->tv_sec * 1000000000 + t->tv_nsec;
}

static struct timespec lx_from_ns(int64_t ns)
{
    struct timespec t;
    t.tv_sec = (time_t)(ns / 1000000000);
    t.tv_nsec = (long)(ns % 1000000000);
    return t;
}

static int64_t lx_now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return lx_ns(&t);
}

static int lx_store_load(void)
{
    memset(lx_store, 0xFF, sizeof lx_store);
    if (lx_cfg.storage_path == NULL) {
        return 0;
    }
    FILE *f = fopen(lx_cfg.storage_path, "rb");
    if (f == NULL) {
        return errno == ENOENT ? 0 : -1;  /* no file yet = erased device */
    }
    size_t n = fread(lx_store, 1, sizeof lx_store, f);
    fclose(f);
    (void)n;  /* a short file is a partly erased device */
    return 0;
}

/* write temp, fsync, rename over the old file, fsync the directory */
static int lx_store_commit(void)
{
    if (lx_cfg.storage_path == NULL) {
        return HAL_OK;
    }
    char tmp[4096];
    int w = snprintf(tmp, sizeof tmp, "%s.tmp", lx_cfg.storage_path);
    if (w < 0 || (size_t)w >= sizeof tmp) {
        return HAL_EIO;
    }
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) {
        return HAL_EIO;
    }
    const uint8_t *p = &lx_store[0][0];
    size_t left = sizeof lx_store;
    while (left > 0) {
        ssize_t k = write(fd, p, left);
        if (k < 0) {
            if (errno == EINTR) {
                continue;
            }
            close(fd);
            unlink(tmp);
            return HAL_EIO;
        }
        p += k;
        left -= (size_t)k;
    }
    if (fsync(fd) != 0 || close(fd) != 0) {
        unlink(tmp);
        return HAL_EIO;
    }
    if (rename(tmp, lx_cfg.storage_path) != 0) {
        unlink(tmp);
        return HAL_EIO;
    }
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", lx_cfg.storage_path);
    char *slash = strrchr(dir, '/');
    if (slash != NULL) {
        *slash = '\0';
    } else {
        snprintf(dir, sizeof dir, ".");
    }
    int dfd = open(dir[0] ? dir : "/", O_RDONLY);
    if (dfd >= 0) {
        (void)fsync(dfd);
        close(dfd);
    }
    return HAL_OK;
}

int hal_linux_open(const hal_linux_config_t *cfg, char *why, unsigned long why_len)
{
    lx_cfg = *cfg;
    lx_stop = 0;
    lx_ticks_started = 0;
    memset(&lx_timing, 0, sizeof lx_timing);
    if (strlen(cfg->iface) >= IFNAMSIZ) {
        snprintf(why, why_len, "interface name '%s' too long", cfg->iface);
        return -1;
    }
    lx_sock = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (lx_sock < 0) {
        snprintf(why, why_len, "this kernel has no SocketCAN (socket(PF_CAN): %s); "
                 "run under the HIL VM (flexarm hil) or on a kernel with can/vcan",
                 strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, cfg->iface, strlen(cfg->iface));
    if (ioctl(lx_sock, SIOCGIFINDEX, &ifr) < 0) {
        snprintf(why, why_len, "CAN interface %s not found (%s)", cfg->iface, strerror(errno));
        close(lx_sock);
        lx_sock = -1;
        return -1;
    }
    int ifindex = ifr.ifr_ifindex;
    if (ioctl(lx_sock, SIOCGIFFLAGS, &ifr) < 0 || (ifr.ifr_flags & IFF_UP) == 0) {
        snprintf(why, why_len, "CAN interface %s is down (ip link set %s up)", cfg->iface, cfg->iface);
        close(lx_sock);
        lx_sock = -1;
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(lx_sock, (struct sockaddr *)&addr, sizeof addr) < 0) {
        snprintf(why, why_len, "bind to %s failed: %s", cfg->iface, strerror(errno));
        close(lx_sock);
        lx_sock = -1;
        return -1;
    }
    /* error frames carry the controller's state; without them the status stays zeros */
    can_err_mask_t err_mask = CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_ACK | CAN_ERR_BUSOFF
                            | CAN_ERR_RESTARTED | CAN_ERR_CNT;
    (void)setsockopt(lx_sock, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask);
    memset(&lx_can_st, 0, sizeof lx_can_st);
    if (lx_store_load() != 0) {
        snprintf(why, why_len, "cannot read storage file %s: %s", cfg->storage_path, strerror(errno));
        close(lx_sock);
        lx_sock = -1;
        return -1;
    }
    if (!cfg->lockstep) {
        lx_timer = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC);
        if (lx_timer < 0) {
            snprintf(why, why_len, "timerfd_create: %s", strerror(errno));
            close(lx_sock);
            lx_sock = -1;
            return -1;
        }
    }
    return 0;
}

int hal_linux_storage_open(const char *storage_path)
{
    lx_cfg.storage_path = storage_path;
    return lx_store_load();
}

void hal_linux_set_deadline_us(uint32_t us) { lx_deadline_us = us; }
void hal_linux_request_stop(void) { lx_stop = 1; }
uint32_t hal_linux_ticks(void) { return lx_ticks_started; }

void hal_linux_close(void)
{
    if (lx_sock >= 0) {
        close(lx_sock);
        lx_sock = -1;
    }
    if (lx_timer >= 0) {
        close(lx_timer);
        lx_timer = -1;
    }
}

/* ---- CAN ---- */

int hal_can_set_filters(const hal_can_filter_t *filters, size_t count)
{
    struct can_filter f[HAL_CAN_MAX_FILTERS];
    if (count > HAL_CAN_MAX_FILTERS) {
        return HAL_EINVAL;
    }
    for (size_t i = 0; i < count; i++) {
        /* standard data frames only: EFF and RTR bits must be 0 */
        f[i].can_id = filters[i].id & CAN_SFF_MASK;
        f[i].can_mask = (filters[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (setsockopt(lx_sock, SOL_CAN_RAW, CAN_RAW_FILTER, f, (socklen_t)(count * sizeof f[0])) != 0) {
        return HAL_EIO;
    }
    return HAL_OK;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = frame->id & CAN_SFF_MASK;
    cf.can_dlc = frame->len;
    memcpy(cf.data, frame->data, frame->len);
    for (;;) {
        ssize_t n = write(lx_sock, &cf, sizeof cf);
        if (n == (ssize_t)sizeof cf) {
            return HAL_OK;
        }
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n < 0 && (errno == EAGAIN || errno == ENOBUFS)) {
            /* queue full: wait briefly for room once (vcan drains at once) */
            struct pollfd p = {lx_sock, POLLOUT, 0};
            if (poll(&p, 1, 5) > 0) {
                n = write(lx_sock, &cf, sizeof cf);
                if (n == (ssize_t)sizeof cf) {
                    return HAL_OK;
                }
            }
            return HAL_EFULL;
        }
        return HAL_EIO;
    }
}

static int lx_read_frame(hal_can_frame_t *frame)
{
    struct can_frame cf;
    for (;;) {
        ssize_t n = read(lx_sock, &cf, sizeof cf);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return (errno == EAGAIN || errno == EWOULDBLOCK) ? 0 : HAL_EIO;
        }
        if (n == (ssize_t)sizeof cf && (cf.can_id & CAN_ERR_FLAG) != 0u) {
            uint8_t d[8] = {0};
            memcpy(d, cf.data, cf.can_dlc > 8 ? 8 : cf.can_dlc);
            hal_linux_can_error(&lx_can_st, cf.can_id, d);
            continue;
        }
        if (n != (ssize_t)sizeof cf || (cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))) {
            continue;
        }
        frame->id = (uint16_t)(cf.can_id & CAN_SFF_MASK);
        frame->len = cf.can_dlc > 8 ? 8 : cf.can_dlc;
        memset(frame->data, 0, sizeof frame->data);
        memcpy(frame->data, cf.data, frame->len);
        return 1;
    }
}

void hal_linux_can_error(hal_can_status_t *st, uint32_t can_id, const uint8_t data[8])
{
    uint32_t cls = can_id & CAN_ERR_MASK;
    if (cls & CAN_ERR_CRTL) {
        uint8_t c = data[1];
        if (c & CAN_ERR_CRTL_RX_OVERFLOW) {
            st->rx_overruns++;
        }
        if (c & CAN_ERR_CRTL_ACTIVE) {
            st->state = 0u;
        }
        if (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
            st->state = (uint8_t)(st->state | HAL_CAN_ST_WARNING);
        }
        if (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
            st->state = (uint8_t)(st->state | HAL_CAN_ST_WARNING | HAL_CAN_ST_PASSIVE);
        }
    }
    if (cls & CAN_ERR_PROT) {
        uint8_t type = data[2];
        uint8_t loc = data[3];
        uint8_t lec = HAL_CAN_LEC_OTHER;
        if (loc == CAN_ERR_PROT_LOC_CRC_SEQ || loc == CAN_ERR_PROT_LOC_CRC_DEL) {
            lec = HAL_CAN_LEC_CRC;
        } else if (type & CAN_ERR_PROT_STUFF) {
            lec = HAL_CAN_LEC_STUFF;
        } else if (type & CAN_ERR_PROT_FORM) {
            lec = HAL_CAN_LEC_FORM;
        } else if (type & CAN_ERR_PROT_BIT1) {
            lec = HAL_CAN_LEC_BIT_RECESSIVE;   /* could not send recessive: read dominant */
        } else if (type & CAN_ERR_PROT_BIT0) {
            lec = HAL_CAN_LEC_BIT_DOMINANT;
        }
        st->last_error = lec;
    }
    if (cls & CAN_ERR_ACK) {
        st->last_error = HAL_CAN_LEC_ACK;
    }
    if (cls & CAN_ERR_BUSOFF) {
        if ((st->state & HAL_CAN_ST_BUS_OFF) == 0u) {
            st->bus_off_count++;
        }
        st->state = HAL_CAN_ST_WARNING | HAL_CAN_ST_PASSIVE | HAL_CAN_ST_BUS_OFF;
    }
    if (cls & CAN_ERR_RESTARTED) {
        if (st->state & HAL_CAN_ST_BUS_OFF) {
            st->bus_off_recoveries++;
        }
        st->state = 0u;                     /* a restarted controller is error active */
        st->tx_errors = 0u;
        st->rx_errors = 0u;
    }
    if (cls & CAN_ERR_CNT) {
        st->tx_errors = data[6];
        st->rx_errors = data[7];
    }
}

int hal_can_status(hal_can_status_t *st)
{
    *st = lx_can_st;
    return lx_sock >= 0 ? HAL_OK : HAL_EIO;
}

int hal_can_receive(hal_can_frame_t *frame)
{
    return lx_read_frame(frame);
}

int hal_can_wait(hal_can_frame_t *frame)
{
    int64_t limit = lx_cfg.lockstep ? (int64_t)lx_cfg.lockstep_timeout_ms * 1000000
                                    : (int64_t)lx_deadline_us * 1000;
    int64_t deadline = lx_ns(&lx_tick_start) + limit;
    for (;;) {
        int r = lx_read_frame(frame);
        if (r != 0) {
            return r;
        }
        if (lx_deadline_passed || lx_stop) {
            return 0;
        }
        int64_t left = deadline - lx_now_ns();
        if (left <= 0) {
            lx_deadline_passed = true;
            return 0;
        }
        struct pollfd p = {lx_sock, POLLIN, 0};
        struct timespec ts = lx_from_ns(left);
        int pr = ppoll(&p, 1, &ts, NULL);
        if (pr < 0 && errno != EINTR) {
            return HAL_EIO;
        }
    }
}

/* ---- tick ---- */

void hal_linux_timing_count(hal_tick_timing_t *t, int64_t late_ns)
{
    static const uint32_t bound_us[HAL_LATE_BINS - 1u] = HAL_LATE_BIN_US;
    int64_t us64 = late_ns <= 0 ? 0 : late_ns / 1000;
    uint32_t us = us64 > 0xFFFFFFFF ? 0xFFFFFFFFu : (uint32_t)us64;
    unsigned b = 0;
    while (b < HAL_LATE_BINS - 1u && us >= bound_us[b]) {
        b++;
    }
    t->late[b]++;
    if (us > t->late_max_us) {
        t->late_max_us = us;
    }
}

int hal_tick_timing(hal_tick_timing_t *t)
{
    *t = lx_timing;
    return lx_cfg.lockstep ? HAL_ENODATA : HAL_OK;
}

bool hal_tick_wait(uint32_t *tick)
{
    if (lx_stop || (lx_cfg.max_ticks != 0u && lx_ticks_started >= lx_cfg.max_ticks)) {
        return false;
    }
    if (lx_cfg.lockstep) {
        lx_tick = lx_ticks_started == 0u ? 0u : lx_tick + 1u;
        clock_gettime(CLOCK_MONOTONIC, &lx_tick_start);
    } else {
        if (lx_ticks_started == 0u) {
            clock_gettime(CLOCK_MONOTONIC, &lx_t0);
            lx_tick = 0;
            hal_linux_timing_count(&lx_timing, 0);  /* tick 0 starts now: on time */
        } else {
            struct itimerspec its;
            memset(&its, 0, sizeof its);
            int64_t due = lx_ns(&lx_t0) + (int64_t)(lx_tick + 1u) * 1000000;
            if (lx_now_ns() > due) {
                lx_timing.deadline_miss++;  /* tick lx_tick's work ran into the next tick */
            }
            its.it_value = lx_from_ns(due);
            timerfd_settime(lx_timer, TFD_TIMER_ABSTIME, &its, NULL);
            uint64_t exp;
            while (read(lx_timer, &exp, sizeof exp) < 0) {
                if (errno != EINTR || lx_stop) {
                    return false;
                }
            }
            /* the tick now current (skips ticks after an overrun); lateness against the
             * deadline of the tick waited for, so a start >= 1 tick late is an overrun */
            int64_t now = lx_now_ns();
            hal_linux_timing_count(&lx_timing, now - due);
            int64_t k = (now - lx_ns(&lx_t0)) / 1000000;
            lx_tick = (uint32_t)k;
        }
        lx_tick_start = lx_from_ns(lx_ns(&lx_t0) + (int64_t)lx_tick * 1000000);
    }
    lx_deadline_passed = false;
    lx_ticks_started++;
    *tick = lx_tick;
    return true;
}

/* ---- storage ---- */

size_t hal_storage_size(void) { return LX_RECORD_BYTES; }

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    if (record >= HAL_STORAGE_RECORDS || offset + len > LX_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    memcpy(buf, &lx_store[record][offset], len);
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    if (record >= HAL_STORAGE_RECORDS || offset + len > LX_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    memcpy(&lx_store[record][offset], buf, len);
    return lx_store_commit();
}

int hal_storage_erase(uint32_t record)
{
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    memset(lx_store[record], 0xFF, LX_RECORD_BYTES);
    return lx_store_commit();
}
