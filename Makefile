# flexarm: the one entry point. `make setup`, `make test`, `make demo`, `make bench`,
# later `make target` and `make flash`. Every target depends on setup, so a fresh
# clone needs nothing else. Areas add their own rules in mk/*.mk.
SHELL := /bin/bash
.DEFAULT_GOAL := help
.DELETE_ON_ERROR:

BUILD      := build
HOST_BUILD := $(BUILD)/host
UNIT_BUILD := $(BUILD)/unit
VENV       := .venv
PY         := $(VENV)/bin/python
SETUP      := $(BUILD)/.setup-stamp

CC      ?= gcc
WARN    := -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Werror
INCS    := -Ifirmware/core -Ifirmware/hal -Ifirmware/app -Iprotocol/gen/c
CSTD    := -std=c99
HOST_CFLAGS := $(CSTD) -O2 -g $(WARN) $(INCS)

CORE_SRC := $(wildcard firmware/core/*.c)
CORE_HDR := $(wildcard firmware/core/*.h)
APP_SRC  := $(wildcard firmware/app/*.c) $(wildcard protocol/gen/c/*.c)
APP_HDR  := $(wildcard firmware/app/*.h) $(wildcard firmware/hal/*.h) $(wildcard protocol/gen/c/*.h)

# Unit tier: every tests/unit/test_*.c is one cmocka binary linked with the core,
# the app, the generated codec and the shared test support (fake HAL, double
# references). Those are compiled once, into $(UNIT_OBJ_DIR), for every binary.
UNIT_SRC     := $(wildcard tests/unit/test_*.c)
UNIT_SUPPORT := $(wildcard tests/unit/support/*.c)
UNIT_SUPPORT_HDR := $(wildcard tests/unit/support/*.h)
UNIT_BINS    := $(patsubst tests/unit/%.c,$(UNIT_BUILD)/%,$(UNIT_SRC))
UNIT_OBJ_DIR := $(UNIT_BUILD)/obj
UNIT_OBJS    := $(patsubst %.c,$(UNIT_OBJ_DIR)/%.o,$(CORE_SRC) $(APP_SRC) $(UNIT_SUPPORT))

# pytest-xdist: $(call pytest_workers,N) is the pytest options for N worker processes
# (none for 1). The python tier uses every core (PY_WORKERS=1: one process).
pytest_workers = $(if $(filter-out 1,$(1)),-n $(1) --dist worksteal)
NPROC          := $(shell nproc 2>/dev/null || echo 1)
PY_WORKERS     ?= $(NPROC)

# Test tiers, in the order `make test` runs them; mk/*.mk append theirs.
TEST_TIERS  := check-layout test-unit test-py
BENCH_PARTS :=

# Area fragments (protocol, hil, target, fuzz, ...) append tiers, bench parts and rules.
-include $(sort $(wildcard mk/*.mk))

.PHONY: help setup build lib test check-layout test-unit test-py bench demo clean

help:
	@echo "make demo    the main job (see README)"
	@echo "make test    every test tier: $(TEST_TIERS)"
	@echo "make setup | build | bench | clean"

setup: $(SETUP)
$(SETUP): tools/setup.sh requirements.lock pyproject.toml
	bash tools/setup.sh
	@mkdir -p $(BUILD) && touch $@

build: lib $(UNIT_BINS)

# The same C sources the firmware runs, as a shared library for flexarm.binding.core (ctypes).
lib: $(HOST_BUILD)/libflexarm_core.so
$(HOST_BUILD)/libflexarm_core.so: $(CORE_SRC) $(CORE_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -fPIC -shared -o $@ $(CORE_SRC)

# any header may reach any source: a header change recompiles every object
$(UNIT_OBJ_DIR)/%.o: %.c $(CORE_HDR) $(APP_HDR) $(UNIT_SUPPORT_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -Itests/unit/support -c -o $@ $<

$(UNIT_BINS): $(UNIT_BUILD)/%: tests/unit/%.c $(UNIT_OBJS) $(CORE_HDR) $(APP_HDR) $(UNIT_SUPPORT_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -Itests/unit/support -o $@ $< $(UNIT_OBJS) -lcmocka -lm

test: $(TEST_TIERS)

# The layout's dependency rules (tools/check_layout.py): sim_plant never imports flexarm, the core
# includes only its own and freestanding headers, the app no port header.
check-layout: | $(SETUP)
	$(PY) tools/check_layout.py

# Fails when a binary fails or when there is none: an empty tier is not green.
test-unit: $(UNIT_BINS)
	@n=0; fail=0; for t in $(UNIT_BINS); do n=$$((n+1)); echo "== $$t"; $$t || fail=$$((fail+1)); done; \
	 if [ $$n -eq 0 ]; then echo "test-unit: no unit tests found" >&2; exit 1; fi; \
	 echo "test-unit: $$((n-fail)) passed, $$fail failed"; [ $$fail -eq 0 ]

# pytest exits 5 when it collects nothing, which fails this target as it should.
test-py: lib | $(SETUP)
	$(PY) -m pytest tests/python -q $(call pytest_workers,$(PY_WORKERS))

bench: $(BENCH_PARTS)

demo: lib | $(SETUP)
	$(PY) -m flexarm.experiments.demo

clean:
	rm -rf $(BUILD)

