# SPDX-License-Identifier: MIT
#
# The ZCU104 block design, generated from TCL (no .bd in the repository):
#
#   zynq_ultra_ps_e_0 (board preset; pl_clk0 = 100 MHz from the IOPLL, /15; M_AXI_HPM0_FPD;
#                      S_AXI_HP0_FPD; pl_ps_irq0)
#   clk_wiz_0 (MMCM): pl_clk0 -> clk_out1 = EFGCN(clk_mhz), the one clock of everything
#     below; pl_resetn0 resets it, its `locked` holds proc_sys_reset (dcm_locked)
#   proc_sys_reset_0 (clk_out1; ext_reset_in = pl_resetn0, dcm_locked = locked)
#     -> peripheral_aresetn: DMA, accelerator, interrupt controller
#     -> interconnect_aresetn: both SmartConnects
#   M_AXI_HPM0_FPD -> smartconnect_ctrl -> axi_dma_0/S_AXI_LITE
#                                       -> efgcn_ip_wrap_0/s_axil
#                                       -> axi_intc_0/s_axi
#   axi_dma_0 (simple mode: c_include_sg 0; MM2S and S2MM streams 64-bit)
#     M_AXIS_MM2S -> efgcn_ip_wrap_0/s_axis (events)
#     efgcn_ip_wrap_0/m_axis -> S_AXIS_S2MM (grids)
#     M_AXI_MM2S, M_AXI_S2MM -> smartconnect_hp -> S_AXI_HP0_FPD
#   mm2s_introut, s2mm_introut -> xlconcat_irq -> axi_intc_0/intr; axi_intc_0/irq ->
#     pl_ps_irq0 (PYNQ's convention: an AXI interrupt controller on PL-PS interrupt line 0;
#     the runtime polls today, so nothing depends on it)
#
# Why a clocking wizard: the PS makes pl_clk0 from a PS PLL over integer dividers. With the
# ZCU104 preset's IOPLL (1499.985 MHz) 200 MHz would need /7.5; /7 and /8 give 214.3 and
# 187.5 MHz. The MMCM makes clk_mhz from the 100 MHz pl_clk0 (x2 overall for 200 MHz). Both
# frequencies are read back and checked (efgcn_check_clock); the core runs at what the MMCM
# really makes from the PS's actual pl_clk0 (~99.999 MHz -> ~199.998 MHz, 10 ppm low:
# PSS_REF_CLK is 33.333 MHz), which build_info.json records as core_clock_mhz. Timing: the
# PS IP constrains pl_clk0 at its actual frequency and the wizard's own XDC derives
# clk_out1 from it, so the routed timing is checked at the real clock.
#
# The accelerator is a module reference: create_bd_cell -type module -reference efgcn_ip_wrap
# (the Verilog-2001 wrapper rtl/wrap/efgcn_ip_wrap.v, read before this script runs).
# Cell names axi_dma_0 and efgcn_ip_wrap_0 are what the PYNQ driver looks up in the .hwh
# (efgcn/runtime.py PynqBackend). IP versions and property names: vivado/stubs/ip_catalog.txt
# (from the product guides), the same list the stubbed test run checks them against.

# The PL clock the PS is asked for: 100 MHz is IOPLL / 15 on the ZCU104 preset.
set efgcn_pl0_mhz 100
# Largest relative deviation of a generated clock from its request (the PS reference makes
# every PS clock 10 ppm low; anything further off is a wrong divider, not a tolerance).
set efgcn_clock_tol 1e-4

proc efgcn_check_clock {what want act} {
  global efgcn_clock_tol
  puts "EFGCN: $what requested $want MHz, actual $act MHz"
  if {![string is double -strict $act] || abs($act - $want) > $efgcn_clock_tol * $want} {
    efgcn_die "$what is $act MHz, not $want MHz: its source (PS PLL over integer dividers,\
      or the MMCM) cannot make it (vivado/bd/efgcn_bd.tcl: the core clock comes from the\
      clocking wizard, pl_clk0 stays at $::efgcn_pl0_mhz MHz)"
  }
}

# Ask the PS for pl_clk0 at `mhz` and check what its PLL and integer dividers give.
proc efgcn_ps_pl0 {ps mhz} {
  set_property -dict [list CONFIG.PSU__FPGA_PL0_ENABLE {1} \
    CONFIG.PSU__CRL_APB__PL0_REF_CTRL__FREQMHZ $mhz] $ps
  set act [get_property CONFIG.PSU__CRL_APB__PL0_REF_CTRL__ACT_FREQMHZ $ps]
  efgcn_check_clock pl_clk0 $mhz $act
  return $act
}

proc efgcn_create_bd {dir name clk_mhz axis_bytes mm_width len_width} {
  global efgcn_pl0_mhz EFGCN
  create_bd_design -dir $dir $name
  current_bd_design $name

  # ---- processing system ------------------------------------------------------------------
  set ps [create_bd_cell -type ip -vlnv xilinx.com:ip:zynq_ultra_ps_e:3.5 zynq_ultra_ps_e_0]
  apply_bd_automation -rule xilinx.com:bd_rule:zynq_ultra_ps_e \
    -config {apply_board_preset "1"} $ps
  set_property -dict [list \
    CONFIG.PSU__USE__M_AXI_GP0 {1} \
    CONFIG.PSU__USE__M_AXI_GP1 {0} \
    CONFIG.PSU__USE__M_AXI_GP2 {0} \
    CONFIG.PSU__USE__S_AXI_GP2 {1} \
    CONFIG.PSU__SAXIGP2__DATA_WIDTH $mm_width \
    CONFIG.PSU__USE__IRQ0 {1} \
  ] $ps
  efgcn_ps_pl0 $ps $efgcn_pl0_mhz

  # ---- the core clock: MMCM from pl_clk0 ------------------------------------------------------
  # No PRIM_IN_FREQ: IP integrator propagates pl_clk0's frequency into the wizard (a fixed
  # value that differs from it fails validation). pl_clk0 comes out of the PS on a global
  # buffer, so the wizard adds no input buffer.
  set cw [create_bd_cell -type ip -vlnv xilinx.com:ip:clk_wiz:6.0 clk_wiz_0]
  set_property -dict [list \
    CONFIG.PRIM_SOURCE {No_buffer} \
    CONFIG.CLKOUT1_REQUESTED_OUT_FREQ $clk_mhz \
    CONFIG.USE_LOCKED {true} \
    CONFIG.USE_RESET {true} \
    CONFIG.RESET_TYPE {ACTIVE_LOW} \
    CONFIG.RESET_PORT {resetn} \
  ] $cw

  # ---- DMA: simple mode, one 64-bit stream each way, 128-bit towards HP0 ---------------------
  set dma [create_bd_cell -type ip -vlnv xilinx.com:ip:axi_dma:7.1 axi_dma_0]
  set_property -dict [list \
    CONFIG.c_include_sg {0} \
    CONFIG.c_sg_include_stscntrl_strm {0} \
    CONFIG.c_include_mm2s {1} \
    CONFIG.c_include_s2mm {1} \
    CONFIG.c_m_axi_mm2s_data_width $mm_width \
    CONFIG.c_m_axis_mm2s_tdata_width [expr {8 * $axis_bytes}] \
    CONFIG.c_m_axi_s2mm_data_width $mm_width \
    CONFIG.c_s_axis_s2mm_tdata_width [expr {8 * $axis_bytes}] \
    CONFIG.c_sg_length_width $len_width \
  ] $dma

  # ---- the accelerator ------------------------------------------------------------------------
  set acc [create_bd_cell -type module -reference efgcn_ip_wrap efgcn_ip_wrap_0]

  # ---- interconnect, reset, interrupts --------------------------------------------------------
  set scc [create_bd_cell -type ip -vlnv xilinx.com:ip:smartconnect:1.0 smartconnect_ctrl]
  set_property -dict [list CONFIG.NUM_SI {1} CONFIG.NUM_MI {3}] $scc
  set sc [create_bd_cell -type ip -vlnv xilinx.com:ip:smartconnect:1.0 smartconnect_hp]
  set_property -dict [list CONFIG.NUM_SI {2} CONFIG.NUM_MI {1}] $sc
  set rst [create_bd_cell -type ip -vlnv xilinx.com:ip:proc_sys_reset:5.0 proc_sys_reset_0]
  set intc [create_bd_cell -type ip -vlnv xilinx.com:ip:axi_intc:4.1 axi_intc_0]
  set_property -dict [list CONFIG.C_IRQ_CONNECTION {1}] $intc
  set irq [create_bd_cell -type ip -vlnv xilinx.com:ip:xlconcat:2.1 xlconcat_irq]
  set_property -dict [list CONFIG.NUM_PORTS {2}] $irq

  # clocks: pl_clk0 only feeds the wizard; clk_out1 runs everything
  connect_bd_net [get_bd_pins zynq_ultra_ps_e_0/pl_clk0] [get_bd_pins clk_wiz_0/clk_in1]
  connect_bd_net [get_bd_pins clk_wiz_0/clk_out1] \
    [get_bd_pins zynq_ultra_ps_e_0/maxihpm0_fpd_aclk] \
    [get_bd_pins zynq_ultra_ps_e_0/saxihp0_fpd_aclk] \
    [get_bd_pins axi_dma_0/s_axi_lite_aclk] \
    [get_bd_pins axi_dma_0/m_axi_mm2s_aclk] \
    [get_bd_pins axi_dma_0/m_axi_s2mm_aclk] \
    [get_bd_pins efgcn_ip_wrap_0/aclk] \
    [get_bd_pins smartconnect_ctrl/aclk] \
    [get_bd_pins smartconnect_hp/aclk] \
    [get_bd_pins axi_intc_0/s_axi_aclk] \
    [get_bd_pins proc_sys_reset_0/slowest_sync_clk]
  # resets: pl_resetn0 -> wizard and proc_sys_reset; locked -> dcm_locked (nothing leaves
  # reset before the MMCM has locked); proc_sys_reset -> every aresetn (active low)
  connect_bd_net [get_bd_pins zynq_ultra_ps_e_0/pl_resetn0] \
    [get_bd_pins clk_wiz_0/resetn] \
    [get_bd_pins proc_sys_reset_0/ext_reset_in]
  connect_bd_net [get_bd_pins clk_wiz_0/locked] [get_bd_pins proc_sys_reset_0/dcm_locked]
  connect_bd_net [get_bd_pins proc_sys_reset_0/peripheral_aresetn] \
    [get_bd_pins axi_dma_0/axi_resetn] \
    [get_bd_pins efgcn_ip_wrap_0/aresetn] \
    [get_bd_pins axi_intc_0/s_axi_aresetn]
  connect_bd_net [get_bd_pins proc_sys_reset_0/interconnect_aresetn] \
    [get_bd_pins smartconnect_ctrl/aresetn] \
    [get_bd_pins smartconnect_hp/aresetn]

  # AXI-Lite control: HPM0_FPD -> DMA registers, accelerator registers, interrupt controller
  connect_bd_intf_net [get_bd_intf_pins zynq_ultra_ps_e_0/M_AXI_HPM0_FPD] \
    [get_bd_intf_pins smartconnect_ctrl/S00_AXI]
  connect_bd_intf_net [get_bd_intf_pins smartconnect_ctrl/M00_AXI] \
    [get_bd_intf_pins axi_dma_0/S_AXI_LITE]
  connect_bd_intf_net [get_bd_intf_pins smartconnect_ctrl/M01_AXI] \
    [get_bd_intf_pins efgcn_ip_wrap_0/s_axil]
  connect_bd_intf_net [get_bd_intf_pins smartconnect_ctrl/M02_AXI] \
    [get_bd_intf_pins axi_intc_0/s_axi]
  # DMA memory side -> HP0
  connect_bd_intf_net [get_bd_intf_pins axi_dma_0/M_AXI_MM2S] \
    [get_bd_intf_pins smartconnect_hp/S00_AXI]
  connect_bd_intf_net [get_bd_intf_pins axi_dma_0/M_AXI_S2MM] \
    [get_bd_intf_pins smartconnect_hp/S01_AXI]
  connect_bd_intf_net [get_bd_intf_pins smartconnect_hp/M00_AXI] \
    [get_bd_intf_pins zynq_ultra_ps_e_0/S_AXI_HP0_FPD]
  # streams
  connect_bd_intf_net [get_bd_intf_pins axi_dma_0/M_AXIS_MM2S] \
    [get_bd_intf_pins efgcn_ip_wrap_0/s_axis]
  connect_bd_intf_net [get_bd_intf_pins efgcn_ip_wrap_0/m_axis] \
    [get_bd_intf_pins axi_dma_0/S_AXIS_S2MM]
  # DMA interrupts -> interrupt controller -> pl_ps_irq0 (PYNQ)
  connect_bd_net [get_bd_pins axi_dma_0/mm2s_introut] [get_bd_pins xlconcat_irq/In0]
  connect_bd_net [get_bd_pins axi_dma_0/s2mm_introut] [get_bd_pins xlconcat_irq/In1]
  connect_bd_net [get_bd_pins xlconcat_irq/dout] [get_bd_pins axi_intc_0/intr]
  connect_bd_net [get_bd_pins axi_intc_0/irq] [get_bd_pins zynq_ultra_ps_e_0/pl_ps_irq0]

  assign_bd_address
  validate_bd_design
  # after validation: the frequencies IP integrator propagated (FREQ_HZ of the pins)
  set pl0 [expr {[get_property CONFIG.FREQ_HZ [get_bd_pins zynq_ultra_ps_e_0/pl_clk0]] / 1e6}]
  set core [expr {[get_property CONFIG.FREQ_HZ [get_bd_pins clk_wiz_0/clk_out1]] / 1e6}]
  efgcn_check_clock "core clock (clk_wiz_0/clk_out1, from pl_clk0 $pl0 MHz)" $clk_mhz $core
  set EFGCN(core_clock_mhz) [format %.6f $core]
  set EFGCN(pl0_mhz) [format %.6f $pl0]
  save_bd_design
  return [file join $dir $name "$name.bd"]
}
