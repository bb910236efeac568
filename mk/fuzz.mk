# libFuzzer targets (Debian clang, -fsanitize=fuzzer,address,undefined).
#   make fuzz            each tests/fuzz/fuzz_*.c for FUZZ_SECONDS (default 60) from its
#                        seed corpus; prints executions, crashes and coverage per target
#   make test-fuzz       the smoke run in `make test`: FUZZ_SMOKE_SECONDS (default 5) each
# Seeds come from a real capture: tools/fuzz_seeds.py runs the SIL firmware, the plant
# node and the client on a python-can virtual bus and turns every frame seen into the
# targets' record formats (build/fuzz/seeds/<target>/). The working corpus grows in
# build/fuzz/corpus/<target>/; crash inputs land in build/fuzz/crash/<target>/.
TEST_TIERS += test-fuzz

FUZZ_CC       ?= clang
FUZZ_BUILD    := $(BUILD)/fuzz
FUZZ_SECONDS  ?= 60
FUZZ_SMOKE_SECONDS ?= 5
FUZZ_SRC      := $(wildcard tests/fuzz/fuzz_*.c)
FUZZ_NAMES    := $(patsubst tests/fuzz/%.c,%,$(FUZZ_SRC))
FUZZ_BINS     := $(addprefix $(FUZZ_BUILD)/bin/,$(FUZZ_NAMES))
FUZZ_SUPPORT  := tests/unit/support/fake_hal.c tests/unit/support/test_frames.c
FUZZ_CFLAGS   := $(CSTD) -O1 -g $(WARN) $(INCS) -Itests/unit/support -Itests/fuzz \
                 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
FUZZ_SEEDS    := $(FUZZ_BUILD)/seeds/.stamp

.PHONY: fuzz test-fuzz fuzz-bins fuzz-seeds

$(FUZZ_BUILD)/bin/%: tests/fuzz/%.c tests/fuzz/fuzz_common.h $(FUZZ_SUPPORT) $(CORE_SRC) $(APP_SRC) $(CORE_HDR) $(APP_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -o $@ $< $(FUZZ_SUPPORT) $(CORE_SRC) $(APP_SRC)

fuzz-bins: $(FUZZ_BINS)

$(FUZZ_SEEDS): tools/fuzz_seeds.py $(NODE_LIB) protocol/flexarm.dbc protocol/params.toml | $(SETUP)
	$(PY) tools/fuzz_seeds.py $(FUZZ_BUILD)/seeds
	@touch $@

fuzz-seeds: $(FUZZ_SEEDS)

fuzz: $(FUZZ_BINS) $(FUZZ_SEEDS)
	$(PY) tools/fuzz_run.py --build $(FUZZ_BUILD) --seconds $(FUZZ_SECONDS) $(FUZZ_NAMES)

test-fuzz: $(FUZZ_BINS) $(FUZZ_SEEDS)
	$(PY) tools/fuzz_run.py --build $(FUZZ_BUILD) --seconds $(FUZZ_SMOKE_SECONDS) $(FUZZ_NAMES)
