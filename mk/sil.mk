# `make bench` part for the in-process scenario runner (flexarm.sil.runner).
.PHONY: bench-sil
BENCH_PARTS += bench-sil

bench-sil: lib | $(SETUP)
	$(PY) -m flexarm.sil.bench

# make demo runs the firmware binary and the plant node over vcan (flexarm hil): build them.
demo: $(FW_BIN) $(NODE_LIB)

# The plant's compiled tick (sim_plant.kernels, numba): compiled once into numba's on-disk
# cache (sim_plant/__pycache__) before the tiers and benchmarks run, so that no test process
# and no HIL VM (TCG: minutes) compiles it; a process finds it there in ~0.1 s.
PLANT_KERNELS := $(BUILD)/.plant-kernels-stamp
$(PLANT_KERNELS): sim_plant/dynamics.py sim_plant/detmath.py sim_plant/kernels.py | $(SETUP)
	$(PY) -c 'import sys, sim_plant.kernels as k; sys.exit(k.main())'
	@touch $@
test-py test-hil bench-sil bench-plant demo build: $(PLANT_KERNELS)
