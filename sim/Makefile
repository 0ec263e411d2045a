# EFGCN simulation flow.
#   make -C sim sim MODULE=efgcn_fifo [SIM=verilator|icarus] [WAVES=1] [CONFIG=<preset>]
#                   [TESTCASE=<cocotb test>] [SEED=<n>]
#   make -C sim test    # the whole pytest suite under tb/cocotb (both simulators)
#   make -C sim lint    # verilator --lint-only -Wall on every module in rtl/sv
#   make -C sim clean
# MODULE is the RTL module; its tests are tb/cocotb/test_$(MODULE).py, whose sim_args()
# says what to compile. Results are checked by efgcn_tb.runner: a failing test exits non-zero.

PYTHON ?= $(if $(wildcard ../.venv/bin/python),../.venv/bin/python,python3)
SIM    ?= verilator
ROOT   := $(abspath ..)
# An absolute interpreter path survives the recipes' cd.
PY     := $(if $(findstring /,$(PYTHON)),$(abspath $(PYTHON)),$(PYTHON))

# cocotb still knows MODULE/TOPLEVEL/TESTCASE as legacy names of its own settings: keep our
# meaning of them out of the simulator's environment and pass them as arguments instead.
unexport MODULE TOPLEVEL TESTCASE WAVES CONFIG SEED SIM

SIM_FLAGS := --sim $(SIM) $(if $(filter 1 yes true on,$(WAVES)),--waves) \
             $(if $(CONFIG),--config $(CONFIG)) $(if $(TESTCASE),--testcase $(TESTCASE)) \
             $(if $(SEED),--seed $(SEED))

.PHONY: help sim test lint clean

help:
	@sed -n '2,8p' Makefile

sim:
ifndef MODULE
	$(error MODULE is not set: make -C sim sim MODULE=<rtl module>, e.g. MODULE=efgcn_fifo)
endif
	cd $(ROOT)/tb/cocotb && $(PY) -m efgcn_tb.cli $(MODULE) $(SIM_FLAGS)

test:
	$(PY) -m pytest $(ROOT)/tb/cocotb -q

lint:
	PYTHON=$(PY) $(ROOT)/scripts/lint.sh

clean:
	rm -rf $(ROOT)/sim_build
