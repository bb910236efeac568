# issue6 (SIL half): `make bench` part for the in-process scenario runner (flexarm.silrun).
.PHONY: bench-sil
BENCH_PARTS += bench-sil

bench-sil: lib | $(SETUP)
	$(PY) -m flexarm.bench_sil
