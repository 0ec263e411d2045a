# SPDX-License-Identifier: MIT
#
# Out-of-context synthesis of one RTL module (vivado/ooc_synth.tcl). The clock is not here:
# ooc_synth.tcl writes ooc_clock.xdc with the configuration's own period (EFGCN(clk_mhz)),
# so the constraint follows the preset's clock_hz. Modules take clk_i, the Vivado wrapper aclk.
