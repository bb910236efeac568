# Plant emulator benchmark: host CPU per 1 ms advance() for both arms.
.PHONY: bench-plant
BENCH_PARTS += bench-plant

bench-plant: | $(SETUP)
	$(PY) -m sim_plant.bench
