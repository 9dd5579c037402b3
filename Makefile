# Thin aliases for the scripts (the scripts are the source of truth and need no make).
.PHONY: demo test bench setup
setup:
	scripts/setup test
demo:
	scripts/demo
test:
	scripts/test
bench:
	scripts/bench
