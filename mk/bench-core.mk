# Signal core benchmarks: callgrind instructions per sample and filter SNR.
BENCH_PARTS += bench-core

BENCH_BUILD := $(BUILD)/bench
BENCH_DRIVER := $(BENCH_BUILD)/bench_core_driver

$(BENCH_DRIVER): tests/bench/bench_core_driver.c $(CORE_SRC) $(CORE_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -o $@ $< $(CORE_SRC)

# Ir per sample = (Ir(N2) - Ir(N1)) / (N2 - N1): start-up and design cancel out.
define callgrind_per_sample
	n1=2000; n2=22000; \
	for n in $$n1 $$n2; do \
	  valgrind --tool=callgrind --callgrind-out-file=$(BENCH_BUILD)/cg.$(1).$$n.out $(BENCH_DRIVER) $(1) $$n >/dev/null 2>$(BENCH_BUILD)/cg.$(1).$$n.log || exit 1; \
	done; \
	i1=$$(grep -m1 '^summary:' $(BENCH_BUILD)/cg.$(1).$$n1.out | awk '{print $$2}'); \
	i2=$$(grep -m1 '^summary:' $(BENCH_BUILD)/cg.$(1).$$n2.out | awk '{print $$2}'); \
	echo "$(1): $$(( (i2 - i1) / (n2 - n1) )) instructions per sample ($(2), callgrind, host -O2)"
endef

.PHONY: bench-core
bench-core: $(BENCH_DRIVER) lib
	@echo "== bench-core: signal core"
	@$(call callgrind_per_sample,butter,8th-order 7 Hz / 1 kHz Butterworth)
	@$(call callgrind_per_sample,q31trunc,same coefficients in the truncating Q31 DF-I kernel)
	@$(call callgrind_per_sample,shaper,ZVD x ZVD two-link shaper / 9 impulses)
	@$(call callgrind_per_sample,traj,cycloid trajectory evaluation in W56)
	@$(PY) tests/bench/bench_filter_snr.py
