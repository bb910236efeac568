# Soak. Not part of `make test` (a 30-minute simulated run takes ~7 min wall, 4600 ticks/s);
# tests/python/sil/test_soak_short.py runs 20 simulated seconds of it in test-py.
#   make soak [SOAK_MINUTES=30] [SOAK_SEED=1]   prints ticks, faults injected/detected,
#                                                undetected, false alarms, RSS; log CSV in
#                                                build/soak/faults.csv
.PHONY: soak
SOAK_MINUTES ?= 30
SOAK_SEED    ?= 1

soak: $(NODE_LIB) | $(SETUP)
	@mkdir -p $(BUILD)/soak
	$(PY) tools/soak.py --minutes $(SOAK_MINUTES) --seed $(SOAK_SEED) --log $(BUILD)/soak/faults.csv
