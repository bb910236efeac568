# Reliability tools that need no CAN.
#   build/host/flexarm-pstore-harness  the app's save path on the Linux port's storage
#                                      file (tests/python/sil/test_reset_during_save.py)
PSTORE_HARNESS := $(HOST_BUILD)/flexarm-pstore-harness

$(PSTORE_HARNESS): tests/reset/pstore_harness.c $(CORE_SRC) $(CORE_HDR) $(APP_SRC) $(APP_HDR) $(LINUX_SRC) $(LINUX_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -D_GNU_SOURCE -Ifirmware/port/linux -o $@ $< $(CORE_SRC) $(APP_SRC) firmware/port/linux/hal_linux.c

test-py: $(PSTORE_HARNESS)
build: $(PSTORE_HARNESS)
