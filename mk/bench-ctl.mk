# Controller benchmark: callgrind instructions per ctl_step tick.
BENCH_PARTS += bench-ctl

BENCH_CTL_DRIVER := $(BUILD)/bench/bench_ctl_driver

$(BENCH_CTL_DRIVER): tests/bench/bench_ctl_driver.c $(CORE_SRC) $(CORE_HDR) | $(SETUP)
	@mkdir -p $(@D)
	$(CC) $(HOST_CFLAGS) -o $@ $< $(CORE_SRC) -lm

# Ir per tick = (Ir(N2) - Ir(N1)) / (N2 - N1): configuration cancels out.
define callgrind_per_tick
	n1=1000; n2=6000; \
	for n in $$n1 $$n2; do \
	  valgrind --tool=callgrind --callgrind-out-file=$(BUILD)/bench/cgctl.$(1).$$n.out $(BENCH_CTL_DRIVER) $(1) $$n >/dev/null 2>$(BUILD)/bench/cgctl.$(1).$$n.log || exit 1; \
	done; \
	i1=$$(grep -m1 '^summary:' $(BUILD)/bench/cgctl.$(1).$$n1.out | awk '{print $$2}'); \
	i2=$$(grep -m1 '^summary:' $(BUILD)/bench/cgctl.$(1).$$n2.out | awk '{print $$2}'); \
	echo "ctl_step $(1): $$(( (i2 - i1) / (n2 - n1) )) instructions per tick ($(2), callgrind, host -O2)"
endef

.PHONY: bench-ctl
bench-ctl: $(BENCH_CTL_DRIVER)
	@echo "== bench-ctl: controller step"
	@$(call callgrind_per_tick,pd,one joint PD on a cycloid move)
	@$(call callgrind_per_tick,composite,two joints composite: shaper + Butterworth + traj)
	@$(call callgrind_per_tick,shaped_fb,two joints shaped reference + feedback)
	@$(call callgrind_per_tick,inv_ol,one-link inversion u_OL + internal dynamics)
	@$(call callgrind_per_tick,inv_cl_obs,one-link inversion u_CL on a 6-state observer)
