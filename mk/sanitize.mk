# Every cmocka unit test also built and run under AddressSanitizer and
# UndefinedBehaviorSanitizer (any finding aborts the test: -fno-sanitize-recover=all).
#   make test-unit-asan   build/unit-asan/test_* (clang, same sources and strict flags)
TEST_TIERS += test-unit-asan

ASAN_CC      ?= clang
ASAN_BUILD   := $(BUILD)/unit-asan
SAN_FLAGS    := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
ASAN_CFLAGS  := $(CSTD) -O1 -g $(WARN) $(INCS) $(SAN_FLAGS)
ASAN_BINS    := $(patsubst tests/unit/%.c,$(ASAN_BUILD)/%,$(UNIT_SRC))
# leak checks on, findings fatal, UBSan prints the stack of what it found
SAN_ENV      := ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1 \
                UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

.PHONY: test-unit-asan

# the shared sources are compiled once (objects), each test binary only links them; the
# static pattern rule names the objects, so make keeps them (not intermediate files)
ASAN_OBJS := $(patsubst %.c,$(ASAN_BUILD)/obj/%.o,$(UNIT_SUPPORT) $(CORE_SRC) $(APP_SRC))

$(ASAN_BUILD)/obj/%.o: %.c $(CORE_HDR) $(APP_HDR) $(wildcard tests/unit/support/*.h) | $(SETUP)
	@mkdir -p $(@D)
	$(ASAN_CC) $(ASAN_CFLAGS) -Itests/unit/support -c -o $@ $<

$(ASAN_BINS): $(ASAN_BUILD)/%: tests/unit/%.c $(ASAN_OBJS) $(CORE_HDR) $(APP_HDR) $(wildcard tests/unit/support/*.h) | $(SETUP)
	@mkdir -p $(@D)
	$(ASAN_CC) $(ASAN_CFLAGS) -Itests/unit/support -o $@ $< $(ASAN_OBJS) -lcmocka -lm

test-unit-asan: $(ASAN_BINS)
	@n=0; fail=0; for t in $(ASAN_BINS); do n=$$((n+1)); echo "== $$t (asan+ubsan)"; \
	   $(SAN_ENV) $$t || fail=$$((fail+1)); done; \
	 if [ $$n -eq 0 ]; then echo "test-unit-asan: no unit tests found" >&2; exit 1; fi; \
	 echo "test-unit-asan: $$((n-fail)) passed, $$fail failed"; [ $$fail -eq 0 ]
