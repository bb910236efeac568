# STM32F446 flash image (make target, make flash) and the QEMU target tier (make test-target,
# make bench-target). See firmware/port/stm32f446/ and tests/target/.
.PHONY: target flash test-target bench-target target-harness

TEST_TIERS  += test-target
BENCH_PARTS += bench-target

TGT_CC      := arm-none-eabi-gcc
TGT_OBJCOPY := arm-none-eabi-objcopy
TGT_BUILD   := $(BUILD)/target
TGT_PORT    := firmware/port/stm32f446
# The core is integers only: soft-float ABI, and the link is checked for float helpers.
TGT_ARCH    := -mcpu=cortex-m4 -mthumb -mfloat-abi=soft
TGT_CFLAGS  := $(CSTD) -O2 -g $(WARN) $(TGT_ARCH) -ffunction-sections -fdata-sections \
               -ffreestanding -fno-common -fstack-usage $(INCS)
TGT_LDFLAGS := $(TGT_ARCH) -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,--no-warn-rwx-segments
TGT_LIBS    := -Wl,--start-group -lc -lgcc -Wl,--end-group

# Image: port + core + app + generated codec, all with the target flags.
TGT_IMAGE_SRC := $(wildcard $(TGT_PORT)/*.c) $(CORE_SRC) $(APP_SRC)
TGT_IMAGE_OBJ := $(patsubst %.c,$(TGT_BUILD)/obj/%.o,$(TGT_IMAGE_SRC))
TGT_IMAGE_HDR := $(wildcard $(TGT_PORT)/*.h) $(CORE_HDR) $(APP_HDR)
TGT_ELF       := $(TGT_BUILD)/flexarm.elf
# CAN node id of the image (1..15): make target TGT_NODE_ID=2
TGT_NODE_ID   ?= 1

$(TGT_BUILD)/obj/%.o: %.c $(TGT_IMAGE_HDR) mk/target.mk | $(SETUP)
	@mkdir -p $(@D)
	$(TGT_CC) $(TGT_CFLAGS) -I$(TGT_PORT) -DFLEXARM_NODE_ID=$(TGT_NODE_ID) -fcallgraph-info=su -c $< -o $@

$(TGT_ELF): $(TGT_IMAGE_OBJ) $(TGT_PORT)/stm32f446.ld tools/target/elfcheck.py
	$(TGT_CC) $(TGT_LDFLAGS) -T $(TGT_PORT)/stm32f446.ld -Wl,-Map=$(TGT_BUILD)/flexarm.map \
	  -o $@ $(TGT_IMAGE_OBJ) $(TGT_LIBS)
	@$(PY) tools/target/elfcheck.py float $@ || { rm -f $@; exit 1; }

$(TGT_BUILD)/flexarm.bin: $(TGT_ELF)
	$(TGT_OBJCOPY) -O binary $< $@
$(TGT_BUILD)/flexarm.hex: $(TGT_ELF)
	$(TGT_OBJCOPY) -O ihex $< $@
$(TGT_BUILD)/size.txt: $(TGT_ELF) tools/target/elfcheck.py | $(SETUP)
	$(PY) tools/target/elfcheck.py size $< | tee $@

target: $(TGT_ELF) $(TGT_BUILD)/flexarm.bin $(TGT_BUILD)/flexarm.hex $(TGT_BUILD)/size.txt

# Programs a Nucleo-F446RE through its ST-LINK; one-line reason when no probe answers.
flash: target
	@bash tools/target/flash.sh $(TGT_ELF)

# ---- QEMU harness (mps2-an386, Cortex-M4): core and app with the target flags ----
TGT_QEMU      := qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
                 -semihosting-config enable=on,target=native -icount shift=0
TGT_HARNESS   := tests/target/harness
TGT_HBUILD    := $(TGT_BUILD)/harness
TGT_H_HDR     := $(wildcard $(TGT_HARNESS)/*.h)
TGT_H_COMMON  := $(filter-out $(TGT_HARNESS)/main_%.c $(TGT_HARNESS)/mps2_%.c,$(wildcard $(TGT_HARNESS)/*.c))
TGT_H_OBJ     := $(patsubst %.c,$(TGT_HBUILD)/obj/%.o,$(TGT_H_COMMON) $(TGT_HARNESS)/main_target.c \
                   $(wildcard $(TGT_HARNESS)/mps2_*.c) $(CORE_SRC) $(APP_SRC))

$(TGT_HBUILD)/obj/%.o: %.c $(TGT_IMAGE_HDR) $(TGT_H_HDR) mk/target.mk | $(SETUP)
	@mkdir -p $(@D)
	$(TGT_CC) $(TGT_CFLAGS) -I$(TGT_HARNESS) -fcallgraph-info=su -c $< -o $@

$(TGT_HBUILD)/replay.elf: $(TGT_H_OBJ) $(TGT_HARNESS)/mps2.ld tools/target/elfcheck.py
	$(TGT_CC) $(TGT_LDFLAGS) -T $(TGT_HARNESS)/mps2.ld -Wl,-Map=$(TGT_HBUILD)/replay.map \
	  -o $@ $(TGT_H_OBJ) $(TGT_LIBS)
	@$(PY) tools/target/elfcheck.py float $@ || { rm -f $@; exit 1; }

# The same replay code built for the host: it computes the expected outputs.
$(TGT_HBUILD)/replay-host: $(TGT_H_COMMON) $(TGT_HARNESS)/main_host.c $(CORE_SRC) $(APP_SRC) $(TGT_IMAGE_HDR) $(TGT_H_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -I$(TGT_HARNESS) -o $@ $(TGT_H_COMMON) $(TGT_HARNESS)/main_host.c $(CORE_SRC) $(APP_SRC)

# The scenarios as a host shared library: Python records closed-loop runs with it.
$(TGT_HBUILD)/libreplay.so: $(TGT_H_COMMON) $(TGT_HARNESS)/main_lib.c $(CORE_SRC) $(APP_SRC) $(TGT_IMAGE_HDR) $(TGT_H_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -fPIC -shared -I$(TGT_HARNESS) -o $@ $(TGT_H_COMMON) $(TGT_HARNESS)/main_lib.c $(CORE_SRC) $(APP_SRC)

# A minimal vector table that only prints over semihosting: proves the QEMU machine boots.
$(TGT_HBUILD)/boot.elf: tests/target/boot/boot.c $(TGT_HARNESS)/mps2.ld | $(SETUP)
	@mkdir -p $(@D)
	$(TGT_CC) $(TGT_CFLAGS) $(TGT_LDFLAGS) -nostdlib -T $(TGT_HARNESS)/mps2.ld -o $@ $<

target-harness: $(TGT_HBUILD)/replay.elf $(TGT_HBUILD)/replay-host $(TGT_HBUILD)/libreplay.so $(TGT_HBUILD)/boot.elf

# node scenarios record their inputs with the host node library (flexarm.binding.node)
test-target: target target-harness $(NODE_LIB) | $(SETUP)
	TGT_QEMU="$(TGT_QEMU)" $(PY) -m pytest tests/target -q

bench-target: target-harness $(NODE_LIB) | $(SETUP)
	TGT_QEMU="$(TGT_QEMU)" $(PY) tools/target/bench_target.py
