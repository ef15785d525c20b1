# uam: make build | make test | make demo | make bench  (see README.md)
SHELL := /bin/bash
.DEFAULT_GOAL := build
PYTEST_ARGS ?=

.PHONY: setup build test demo bench clean

setup:
	@scripts/setup.sh

build: setup
	@scripts/build.sh

test: build
	@scripts/test.sh $(PYTEST_ARGS)

demo: build
	@scripts/demo.sh

bench: build
	@scripts/bench.sh

clean:
	rm -rf build install log
