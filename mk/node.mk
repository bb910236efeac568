# Protocol generation, the node library for SIL (ctypes) and the Linux firmware.
#   make gen            regenerate protocol/gen/c/*, protocol/flexarm_protocol/generated.py
#   make node-lib       build/host/libflexarm_node.so (core + app + codec + SIL HAL)
#   make fw             build/host/flexarm-fw (core + app + codec + SocketCAN port)
#   make busload        worst-case bus load of the cyclic set, from the DBC: the two-link set, the
#                       NBS link's (two joints + SENSOR_TRACKER at 100 Hz), the NBS set as the
#                       Fig. 6 scenario runs it (tracker every 1 ms tick), and that with the
#                       trace `flexarm hil` streams (4 TRACE_DATA frames per tick)
# `make test` builds both (test-py needs them).
.PHONY: gen gen-check node-lib fw busload

NODE_LIB := $(HOST_BUILD)/libflexarm_node.so
FW_BIN   := $(HOST_BUILD)/flexarm-fw
SIL_SRC  := $(wildcard firmware/port/sil/*.c)
LINUX_SRC := $(wildcard firmware/port/linux/*.c)
LINUX_HDR := $(wildcard firmware/port/linux/*.h)

gen: | $(SETUP)
	$(PY) tools/gen_protocol.py

gen-check: | $(SETUP)
	$(PY) tools/gen_protocol.py --check

node-lib: $(NODE_LIB)
$(NODE_LIB): $(CORE_SRC) $(CORE_HDR) $(APP_SRC) $(APP_HDR) $(SIL_SRC) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -fPIC -shared -o $@ $(CORE_SRC) $(APP_SRC) $(SIL_SRC)

fw: $(FW_BIN)
$(FW_BIN): $(CORE_SRC) $(CORE_HDR) $(APP_SRC) $(APP_HDR) $(LINUX_SRC) $(LINUX_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -D_GNU_SOURCE -Ifirmware/port/linux -o $@ $(CORE_SRC) $(APP_SRC) $(LINUX_SRC)

busload: | $(SETUP)
	$(PY) tools/busload.py
	$(PY) tools/busload.py --tracker
	$(PY) tools/busload.py --tracker --tracker-period-ms 1
	$(PY) tools/busload.py --tracker --tracker-period-ms 1 --trace-frames-per-tick 4

test-py: $(NODE_LIB) $(FW_BIN)
build: $(NODE_LIB) $(FW_BIN)
# the HIL suite (tests/hil/test_node_vcan.py) runs the firmware binary and the SIL library
test-hil: $(NODE_LIB) $(FW_BIN)
