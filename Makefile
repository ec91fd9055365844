# Thin wrapper over CMake presets. `make demo` and `make test` work on a fresh
# Debian 12 machine: both install what is missing first.
PRESET ?= release
BUILD := build/$(PRESET)
JOBS ?= $(shell nproc)

.PHONY: deps configure build demo test bench asan clean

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

clean:
	rm -rf build
