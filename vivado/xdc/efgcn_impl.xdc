# SPDX-License-Identifier: MIT
#
# Implementation constraints of the ZCU104 bitstream (vivado/build.tcl).
#
# Clock: the core clock is clk_wiz_0/clk_out1, made by an MMCM from the PS's pl_clk0. The
# zynq_ultra_ps_e IP constrains pl_clk0 at its actual frequency and the clocking wizard's
# generated XDC derives clk_out1 from it, so no create_clock here.
# I/O: every PL interface goes through the PS (AXI DMA, AXI-Lite): no package pins.
# Reset: aresetn comes from proc_sys_reset in the clk_out1 domain, so the wrapper's two-stage
# synchroniser needs no false path.

set_property BITSTREAM.GENERAL.COMPRESS TRUE [current_design]
