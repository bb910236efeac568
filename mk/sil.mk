# `make bench` part for the in-process scenario runner (flexarm.sil.runner).
.PHONY: bench-sil
BENCH_PARTS += bench-sil

bench-sil: lib | $(SETUP)
	$(PY) -m flexarm.sil.bench

# make demo runs the firmware binary and the plant node over vcan (flexarm hil): build them.
demo: $(FW_BIN) $(NODE_LIB)
