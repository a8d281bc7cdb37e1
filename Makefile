# Top-level convenience targets. The README's Quick start is `make demo` and `make test`.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: deps deps-demo configure build test demo bench clean

deps:
	@scripts/install-deps.sh

deps-demo:
	@scripts/install-deps.sh --demo

configure: deps
	@cmake -S . -B $(BUILD) $(CMAKE_FLAGS) > /dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo: configure
	@cmake --build $(BUILD) -j $(JOBS) --target pvm
	@scripts/demo.sh $(BUILD)/pvm

bench: build
	@$(BUILD)/bench_step --benchmark_min_time=2

clean:
	rm -rf $(BUILD)
