# SPDX-License-Identifier: MIT
#
# EFGCN bitstream for the ZCU104, Vivado batch mode, non-project (in-memory) flow:
#
#   make -C vivado bitstream CONFIG=b-128-100ms [BUNDLE=<bundle dir>]
#     = python vivado/prepare.py ...   (packages, .mem, sources.f, config.tcl)
#     + vivado -mode batch -source vivado/build.tcl -tclargs -config_tcl <build>/config.tcl
#     + python vivado/parse_reports.py (reports -> JSON; fails again on WNS < 0)
#
# Steps: version check -> in-memory project (part, ZCU104 board part) -> read RTL (generated
# packages first, then rtl/sv in dependency order, then the Verilog-2001 wrapper), .mem, XDC
# -> block design from TCL (vivado/bd/efgcn_bd.tcl; validated) -> generate_target and
# make_wrapper -> synth_design -> opt_design -> place_design -> phys_opt_design -> route_design
# -> reports -> timing check (exit 1 when WNS or WHS < 0: no bitstream is written) ->
# write_bitstream -> write_hw_platform -fixed -include_bit (.xsa) -> the .hwh next to the
# .bit (PYNQ loads <name>.bit with <name>.hwh).
#
# Outputs under the build dir: out/<name>.{bit,hwh,xsa}, out/build_info.json (with the core
# clock the MMCM really makes), reports/*.rpt, checkpoints.

set efgcn_here [file dirname [file normalize [info script]]]
source [file join $efgcn_here common.tcl]
source [efgcn_args $argv]
efgcn_check_version $EFGCN(vivado_version)
efgcn_warn_random

set build   $EFGCN(build_dir)
set reports [file join $build reports]
set outdir  [file join $build out]
set ckpt    [file join $build checkpoints]
set name    $EFGCN(out_name)
set bd      $EFGCN(bd_name)
file mkdir $reports $outdir $ckpt
foreach f [glob -nocomplain -directory $outdir *] { file delete -force $f }

# ---- project in memory: part and board ----------------------------------------------------
efgcn_step project
create_project -in_memory -part $EFGCN(part)
if {[llength [get_board_parts -quiet $EFGCN(board_part)]] == 0} {
  efgcn_die "board part $EFGCN(board_part) is not installed in this Vivado (Vivado Store:\
    xhub::refresh_catalog \[xhub::get_xstores xilinx_board_store\];\
    xhub::install \[xhub::get_xitems *zcu104*\]), or pass BOARD_PART=..."
}
set_property board_part $EFGCN(board_part) [current_project]
set_property target_language Verilog [current_project]
set_property source_mgmt_mode All [current_project]

# ---- RTL before the block design (module reference needs the wrapper in the sources) -------
efgcn_step read_rtl
set n [efgcn_read_sources $EFGCN(sources_f)]
efgcn_read_mem $EFGCN(mem_files)
foreach x $EFGCN(xdc) { read_xdc $x }
update_compile_order -fileset sources_1
puts "EFGCN: $n sources, [llength $EFGCN(mem_files)] memory files, top $EFGCN(top)"

# ---- block design ---------------------------------------------------------------------------
efgcn_step block_design
source [file join $efgcn_here bd efgcn_bd.tcl]
set bd_path [efgcn_create_bd [file join $build bd] $bd $EFGCN(clk_mhz) $EFGCN(axis_bytes) \
               $EFGCN(dma_mm_width) $EFGCN(dma_length_width)]
set bd_file [get_files $bd_path]
if {$bd_file eq ""} { efgcn_die "block design file $bd_path not in the project" }

efgcn_step bd_generate
set_property synth_checkpoint_mode None $bd_file
generate_target all $bd_file
set wrapper [make_wrapper -files $bd_file -top]
if {$wrapper eq "" || ![file isfile $wrapper]} {
  set wrapper [file join $build bd $bd hdl ${bd}_wrapper.v]
}
if {![file isfile $wrapper]} { efgcn_die "make_wrapper wrote no $wrapper" }
read_verilog $wrapper
update_compile_order -fileset sources_1

# ---- synthesis and implementation -----------------------------------------------------------
efgcn_step synth
synth_design -top ${bd}_wrapper -part $EFGCN(part)
write_checkpoint -force [file join $ckpt post_synth.dcp]
efgcn_util_reports [file join $reports synth] 8

efgcn_step opt
opt_design
efgcn_step place
place_design
efgcn_step phys_opt
phys_opt_design
efgcn_step route
route_design
write_checkpoint -force [file join $ckpt post_route.dcp]

efgcn_step reports
efgcn_util_reports [file join $reports route] 8
report_timing_summary -max_paths 10 -report_unconstrained -warn_on_violation \
  -file [file join $reports route_timing_summary.rpt]
report_route_status -file [file join $reports route_status.rpt]

# ---- timing: no bitstream from a design that fails it ----------------------------------------
efgcn_step timing_check
set wns [efgcn_worst_slack -setup]
set whs [efgcn_worst_slack -hold]
puts "EFGCN: routed WNS $wns ns, WHS $whs ns"
if {$wns eq "" || $whs eq ""} {
  efgcn_die "no constrained timing paths: the pl_clk0 constraint is missing"
}
if {$wns < 0 || $whs < 0} {
  efgcn_die "TIMING NOT MET (WNS $wns ns, WHS $whs ns): see\
    [file join $reports route_timing_summary.rpt]; no bitstream written"
}

# ---- bitstream, hardware platform, hardware handoff ------------------------------------------
efgcn_step bitstream
write_bitstream -force [file join $outdir $name.bit]
efgcn_step xsa
write_hw_platform -fixed -include_bit -force -file [file join $outdir $name.xsa]
efgcn_step hwh
set hwh [lsearch -all -inline -glob [get_files -all -of_objects $bd_file] *.hwh]
if {[llength $hwh] == 0} {
  set hwh [glob -nocomplain -directory [file join $build bd] */hw_handoff/*.hwh]
}
if {[llength $hwh] > 0} {
  file copy -force [lindex $hwh 0] [file join $outdir $name.hwh]
} else {
  puts "EFGCN: no .hwh among the block design's files; parse_reports.py takes it from the .xsa"
}

efgcn_write_json [file join $outdir build_info.json] [dict create \
  config $EFGCN(config) vivado [version -short] part $EFGCN(part) \
  board_part $EFGCN(board_part) wns_ns $wns whs_ns $whs parameters $EFGCN(parameters) \
  requested_clock_mhz $EFGCN(clk_mhz) core_clock_mhz $EFGCN(core_clock_mhz) \
  pl0_mhz $EFGCN(pl0_mhz) \
  random_params $EFGCN(random_params) top_stub $EFGCN(top_stub) bitstream $name.bit] \
  {wns_ns whs_ns requested_clock_mhz core_clock_mhz pl0_mhz random_params top_stub}
efgcn_step done
efgcn_warn_random
puts "EFGCN BUILD OK: [file join $outdir $name.bit] (WNS $wns ns, WHS $whs ns at\
  $EFGCN(core_clock_mhz) MHz)"
