# Thin wrapper: every target does the whole set-up (dependencies, configure, build).
BUILD ?= build
JOBS ?= $(shell nproc)
DEMO_DIR ?= demo-out

.PHONY: all deps configure build test demo bench clean

all: build

deps:
	@sh scripts/setup-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release > $(BUILD).configure.log 2>&1 || (cat $(BUILD).configure.log; exit 1)

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 900

demo: build
	@sh scripts/demo.sh $(BUILD)/granprobe $(DEMO_DIR)

bench: build
	@cmake --build $(BUILD) --target benchmarks -j $(JOBS)

clean:
	rm -rf $(BUILD) $(BUILD).configure.log
