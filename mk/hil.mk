# HIL tier: the test suite against a live SocketCAN vcan0 (tools/with-vcan, flexarm.hil.env).
# Native where this kernel has vcan, else ONE QEMU VM boot (Debian stock kernel, fetched
# and cached under build/hil/ on first use) for the whole pytest session.
# Fails, never skips, when no vcan environment can be set up (exit 125 with the reason).
TEST_TIERS  += test-hil
BENCH_PARTS += bench-hil

WITH_VCAN        := tools/with-vcan
HIL_TEST_TIMEOUT ?= 4200
# pytest-xdist workers, each on its own vcan bus (tests/hil/conftest.py), in a VM of as many
# vCPUs (TCG: a host thread each); 1 runs the tier in one process. The host's cores, at most 2.
HIL_WORKERS      ?= $(if $(filter 1,$(NPROC)),1,2)
# What the suite runs against (firmware binary, core library), built before the VM boots.
HIL_DEPS         += $(HOST_BUILD)/flexarm-fw

.PHONY: test-hil bench-hil hil-kernel hil-reference

test-hil: $(HIL_DEPS) hil-reference | $(SETUP)
	$(WITH_VCAN) --cpus $(HIL_WORKERS) --timeout $(HIL_TEST_TIMEOUT) \
	  $(PY) -m pytest tests/hil -q $(call pytest_workers,$(HIL_WORKERS))

# SIL traces on this machine's own CPU, outside the VM, for the HIL tier's whole-run comparison
# (flexarm.hil.reference: build/hil/reference/NAME.csv + the digest of the inputs it depends on).
hil-reference: $(NODE_LIB) | $(SETUP)
	$(PY) -m flexarm.hil.reference

# Fetch (once) and show the VM kernel; `make test-hil` does this by itself when needed.
hil-kernel: | $(SETUP)
	$(PY) -c 'from flexarm import hil_kernel as k; v = k.ensure_kernel(print); print(v.package, v.version, v.vmlinuz)'

# VM boot time (median of 3), python-can and raw-socket round trips on vcan0 (medians).
bench-hil: $(HIL_DEPS) | $(SETUP)
	$(PY) -m flexarm.hil.bench
