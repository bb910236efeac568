#!/bin/busybox sh
# The HIL VM's /init (flexarm.hil.vm.build_initramfs fills in the @NAMES@): loads the CAN
# modules, mounts the job directory and the host root over 9p, creates @CHANNEL@, runs the job's
# run.sh in a chroot of the host, writes its exit status and powers off. Everything else it
# reads from the kernel command line (flexarm.job = job directory on the host, flexarm.mode).
/bin/busybox mkdir -p /bin /proc /sys /dev /host /job
/bin/busybox --install -s /bin
export PATH=/bin
hostname flexarm-hil
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null
JOB=; MODE=batch
for arg in $(cat /proc/cmdline); do
  case "$arg" in
    flexarm.job=*) JOB="${arg#flexarm.job=}" ;;
    flexarm.mode=*) MODE="${arg#flexarm.mode=}" ;;
  esac
done
die() {
  echo "flexarm-hil-guest: $*" > /dev/console
  [ -d /job/. ] && echo "$*" > /job/error
  sync; reboot -f; sleep 5
}
for m in @MODULES@; do
  insmod "/modules/$m.ko" || die "insmod $m failed"
done
# The job directory uncached (live output, markers), the host root cached (speed).
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 @JOBTAG@ /job || die "9p mount of the job directory failed"
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000@ROOTOPTS@ @TAG@ /host || die "9p mount of the host root failed"
[ -n "$JOB" ] && [ -f "/host$JOB/run.sh" ] || die "no job script /host$JOB/run.sh"
mount -t proc proc /host/proc || die "mount proc in the chroot failed"
mount -t sysfs sysfs /host/sys || die "mount sysfs in the chroot failed"
mount -t devtmpfs devtmpfs /host/dev || die "mount devtmpfs in the chroot failed"
mkdir -p /host/dev/pts /host/dev/shm
mount -t devpts -o newinstance,ptmxmode=0666 devpts /host/dev/pts
mount -t tmpfs tmpfs /host/dev/shm
chroot /host /bin/sh -c 'ip link set lo up && ip link add dev @CHANNEL@ type vcan && ip link set up @CHANNEL@' \
  > /job/setup.log 2>&1 || die "creating @CHANNEL@ failed: $(cat /job/setup.log)"
cut -d' ' -f1 /proc/uptime > /job/booted.tmp && mv /job/booted.tmp /job/booted
if [ "$MODE" = shell ]; then
  setsid -c chroot /host /usr/bin/env -i /bin/sh "$JOB/run.sh" < /dev/ttyS0 > /dev/ttyS0 2>&1
else
  chroot /host /usr/bin/env -i /bin/sh "$JOB/run.sh" < /dev/null > /job/stdout 2> /job/stderr
fi
echo $? > /job/status.tmp && mv /job/status.tmp /job/status
sync
reboot -f
sleep 5
