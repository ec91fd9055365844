# Thin wrapper over CMake presets. `make demo` and `make test` work on a fresh
# Debian 12 machine: both install what is missing first.
PRESET ?= release
BUILD := build/$(PRESET)
JOBS ?= $(shell nproc)

.PHONY: deps configure build demo test bench asan fuzz clean

deps:
	bash scripts/install-deps.sh

configure: deps
	cmake --preset $(PRESET)

build: configure
	cmake --build --preset $(PRESET) -j $(JOBS)

demo: build
	$(BUILD)/apps/storesep demo --out demo-out

test: build
	ctest --preset $(PRESET) -j $(JOBS)

bench: build
	$(BUILD)/bench/storesep_bench_core

asan:
	$(MAKE) test PRESET=debug-asan

# Each libFuzzer harness for FUZZ_SECONDS (default 600), growing its corpus
# under tests/fuzz/corpus; a finding is written to tests/fuzz/crashes/NAME/.
# Every harness runs; those with findings are listed at the end, and the
# target fails then. LeakSanitizer ignores libhdf5's own allocations
# (tests/fuzz/lsan.supp; docs/hardening.md).
FUZZ_SECONDS ?= 600
FUZZ_TARGETS := deck study protocol grid_csv record_h5 grid_h5 model_h5 sweep_h5 h5_edit
fuzz:
	bash scripts/install-deps.sh --fuzz
	cmake --preset fuzz
	cmake --build build/fuzz -j $(JOBS) $(addprefix --target storesep_fuzz_,$(FUZZ_TARGETS))
	@failed=""; for t in $(FUZZ_TARGETS); do \
	  mkdir -p tests/fuzz/crashes/$$t && \
	  case $$t in *_h5) len=262144;; *) len=65536;; esac && \
	  (cd data/studies && LSAN_OPTIONS=suppressions=../../tests/fuzz/lsan.supp \
	    ../../build/fuzz/tests/storesep_fuzz_$$t \
	    -max_total_time=$(FUZZ_SECONDS) -max_len=$$len -timeout=10 -rss_limit_mb=2048 \
	    -artifact_prefix=../../tests/fuzz/crashes/$$t/ ../../tests/fuzz/corpus/$$t) \
	  || failed="$$failed $$t"; \
	done; \
	if [ -n "$$failed" ]; then echo "fuzz: findings in:$$failed (tests/fuzz/crashes/)"; exit 1; fi; \
	echo "fuzz: no findings"

clean:
	rm -rf build
