# EFGCN Vivado flow for the ZCU104: batch, non-project (vivado/README.md).
#   make -C vivado bitstream CONFIG=b-128-100ms [BUNDLE=<bundle dir>] [VIVADO=vivado]
#   make -C vivado ooc MODULE=u_async_conv CONFIG=b-128-100ms
#   make -C vivado prepare CONFIG=...        # generated sources, file list, config.tcl only
#   make -C vivado stub-bitstream CONFIG=... # the same flow under tclsh with recording stubs
#   make -C vivado stub-ooc MODULE=... CONFIG=...
#   make -C vivado clean
# Variables: BUILD_ROOT (default vivado/build), BOARD_PART, SEED (random parameters),
# TOP_STUB=1 (efgcn_top port stub; only while rtl/sv has no efgcn_top), PYTHON.
# Outputs: $(BUILD_ROOT)/<CONFIG>/out/efgcn_<CONFIG>.{bit,hwh,xsa}, .../reports/summary.json.
# The Vivado version is pinned in VIVADO_VERSION; build.tcl aborts on any other.

ROOT       := $(abspath $(CURDIR)/..)
PYTHON     ?= $(if $(wildcard $(ROOT)/.venv/bin/python),$(ROOT)/.venv/bin/python,python3)
PY         := $(if $(findstring /,$(PYTHON)),$(abspath $(PYTHON)),$(PYTHON))
CONFIG     ?= b-128-100ms
BUILD_ROOT ?= $(CURDIR)/build
BUILD      := $(abspath $(BUILD_ROOT))/$(CONFIG)
VIVADO     ?= vivado
STUB       := $(CURDIR)/stubs/vivado
VIVADO_PIN := $(shell cat $(CURDIR)/VIVADO_VERSION)
HAVE_TOP   := $(wildcard $(ROOT)/rtl/sv/efgcn_top.sv)

PREP_ARGS = --config $(CONFIG) --out $(BUILD) $(if $(BUNDLE),--bundle $(abspath $(BUNDLE))) \
            $(if $(filter 1 yes true,$(TOP_STUB)),--top-stub) \
            $(if $(BOARD_PART),--board-part $(BOARD_PART)) $(if $(SEED),--seed $(SEED))
VIVADO_RUN = $(VIVADO) -mode batch -notrace -nojournal

unexport MODULE

.PHONY: help check-vivado prepare bitstream ooc stub-bitstream stub-ooc clean

help:
	@sed -n '2,12p' Makefile

prepare:
	$(PY) $(CURDIR)/prepare.py $(PREP_ARGS)

check-vivado:
	@command -v $(VIVADO) >/dev/null 2>&1 || { echo "error: '$(VIVADO)' not found: this flow needs \
	Vivado $(VIVADO_PIN) on PATH (or VIVADO=/path/to/vivado); see vivado/README.md" >&2; exit 127; }

bitstream: check-vivado prepare
	@echo "EFGCN: Vivado $(VIVADO_PIN) bitstream of $(CONFIG) in $(BUILD)"
	cd $(BUILD) && $(VIVADO_RUN) -log vivado_bitstream.log -source $(CURDIR)/build.tcl \
	  -tclargs -config_tcl $(BUILD)/config.tcl
	$(PY) $(CURDIR)/parse_reports.py --reports $(BUILD)/reports --out $(BUILD)/reports/summary.json \
	  --check-timing --build-info $(BUILD)/out/build_info.json --ensure-hwh $(BUILD)/out
	@echo "EFGCN: $(BUILD)/out:" && ls $(BUILD)/out

ooc: check-vivado
ifndef MODULE
	$(error MODULE is not set: make -C vivado ooc MODULE=<rtl module> CONFIG=<preset>)
endif
	$(PY) $(CURDIR)/prepare.py $(PREP_ARGS) --mode ooc --module $(MODULE)
	cd $(BUILD) && $(VIVADO_RUN) -log vivado_ooc_$(MODULE).log -source $(CURDIR)/ooc_synth.tcl \
	  -tclargs -config_tcl $(BUILD)/config_$(MODULE).tcl
	$(PY) $(CURDIR)/parse_reports.py --reports $(BUILD)/ooc/$(MODULE) \
	  --out $(BUILD)/ooc/$(MODULE)/summary.json

stub-bitstream:
	$(MAKE) bitstream VIVADO=$(STUB) TOP_STUB=$(if $(HAVE_TOP),0,1)

stub-ooc:
	$(MAKE) ooc VIVADO=$(STUB)

clean:
	rm -rf $(abspath $(BUILD_ROOT))
