# issue6 (SIL half): `make bench` part for the in-process scenario runner (flexarm.silrun).
.PHONY: bench-sil
BENCH_PARTS += bench-sil

bench-sil: lib | $(SETUP)
	$(PY) -m flexarm.bench_sil

# make demo runs the firmware binary and the plant node over vcan (flexarm hil): build them.
demo: $(FW_BIN) $(NODE_LIB)
