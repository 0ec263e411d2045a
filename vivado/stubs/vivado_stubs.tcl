# SPDX-License-Identifier: MIT
#
# Recording stand-ins for the Vivado commands the EFGCN flow uses, so that build.tcl and
# ooc_synth.tcl run under plain tclsh 8.6 (Vivado is not installed on CI machines).
#
# Every stub appends one JSON line {"cmd": ..., "args": [...]} to $EFGCN_STUB_LOG (default
# ./vivado_stub_calls.jsonl) and returns a plausible value. Stubs that read files check that
# the files exist (an error, like Vivado's, otherwise); stubs that write files write small fake
# ones; report commands write fake reports in Vivado's text layouts, so that
# vivado/parse_reports.py runs on them.
#
# Block-design IP is checked against ip_catalog.txt (VLNVs, CONFIG.* parameters, pins and
# interface pins written down from the AMD product guides): anything else is an error, as in
# Vivado. Two IP are modelled where the flow depends on their numbers:
#   * the PS's PL clocks: a PS PLL of the ZCU104 preset (IOPLL 1499.985 MHz, RPLL 1066.656,
#     DPLL_TO_LPD 399.996: PSS_REF_CLK 33.333 MHz x FBDIV / 2, DPLL / 3) over two integer
#     dividers of 1..63 (PL0_REF_CTRL DIVISOR0/1), the nearest frequency to the request, as
#     the PS configuration wizard picks it: ACT_FREQMHZ and pl_clk<n>'s FREQ_HZ;
#   * the clocking wizard: an MMCME4 (VCO 800..1600 MHz, DS925 speed grade -2; integer
#     CLKFBOUT_MULT 2..128, DIVCLK 1..106, CLKOUT0 1..128) fed with the frequency propagated
#     from the PS pin its clk_in1 is connected to: MMCM_* and clk_out1's FREQ_HZ. A
#     PRIM_IN_FREQ that disagrees with the propagated clock fails validate_bd_design.
# Knobs (environment):
#   EFGCN_STUB_VERSION   what `version -short` says (default: vivado/VIVADO_VERSION)
#   EFGCN_STUB_WNS / EFGCN_STUB_WHS   routed worst setup / hold slack in ns (0.412 / 0.011)
#   EFGCN_STUB_NO_BOARD  1: the ZCU104 board part is "not installed"
#   EFGCN_STUB_CATALOG   another IP catalog file (tests)
# An unknown command stays an error ("invalid command name"): the stub list is complete.

namespace eval efgcn_stub {
  variable here [file dirname [file normalize [info script]]]
  variable log  [expr {[info exists ::env(EFGCN_STUB_LOG)] ? $::env(EFGCN_STUB_LOG) \
                                                           : "vivado_stub_calls.jsonl"}]
  variable files {}          ;# every file read into the project, in order
  variable bd_files {}       ;# block designs created
  variable generated {}      ;# bd file -> files generate_target/make_wrapper wrote
  variable synth_top ""
  variable cells {}          ;# bd cell name -> {kind module pins {..} intfs {..}} or
                             ;#                 {kind ip ip <name> cfg {CONFIG.X value ...}}
  variable nets {}           ;# connect_bd_net pin lists
  variable catalog [dict create]  ;# ip name -> {vlnv .. source .. prop {..} pin {..} intf {..}}

  # ip_catalog.txt: what each IP of the block design has (see the file's header).
  proc load_catalog {path} {
    variable catalog
    set fh [open $path r]
    set lines [split [read $fh] "\n"]
    close $fh
    foreach line $lines {
      set line [string trim $line]
      if {$line eq "" || [string index $line 0] eq "#"} { continue }
      set kind [lindex $line 0]
      set name [lindex $line 1]
      switch -- $kind {
        ip { dict set catalog $name [dict create vlnv [lindex $line 2] \
                                       source [lrange $line 3 end] prop {} pin {} intf {}] }
        prop - pin - intf {
          if {![dict exists $catalog $name]} { error "$path: '$kind $name' before 'ip $name'" }
          dict with catalog $name { lappend $kind [lindex $line 2] }
        }
        default { error "$path: unknown entry '$kind'" }
      }
    }
  }

  proc ip_by_vlnv {vlnv} {
    variable catalog
    dict for {name info} $catalog {
      if {[dict get $info vlnv] eq $vlnv} { return $name }
    }
    return ""
  }

  proc known {ip kind item} {
    variable catalog
    foreach pat [dict get $catalog $ip $kind] {
      if {[string match $pat $item]} { return 1 }
    }
    return 0
  }

  # A BD object name -> its cell name when it is a cell of this design, else "".
  proc cell_of {obj} {
    variable cells
    set c [string trimleft $obj /]
    if {[dict exists $cells $c]} { return $c }
    return ""
  }

  proc check_config {cell name} {
    variable cells
    variable catalog
    set info [dict get $cells $cell]
    if {[dict get $info kind] ne "ip"} { return }
    set ip [dict get $info ip]
    set param [regsub {\.VALUE_SRC$} [string range $name 7 end] ""]
    if {![known $ip prop $param]} {
      error "ERROR: \[BD 41-1276\] /$cell: no parameter '$name' on $ip\
        ([dict get $catalog $ip vlnv], [dict get $catalog $ip source];\
        stub list vivado/stubs/ip_catalog.txt)"
    }
  }

  proc cfg {cell name default} {
    variable cells
    set c [dict get $cells $cell cfg]
    if {[dict exists $c CONFIG.$name]} { return [dict get $c CONFIG.$name] }
    return $default
  }

  # ---- PS PL clocks (ZCU104 preset) ----
  variable pss_ref_mhz 33.333
  proc pll_mhz {src} {
    variable pss_ref_mhz
    switch -- $src {
      IOPLL { return [expr {$pss_ref_mhz * 90 / 2}] }
      RPLL  { return [expr {$pss_ref_mhz * 64 / 2}] }
      DPLL  { return [expr {$pss_ref_mhz * 72 / 2 / 3}] }
      default { error "ERROR: PSU__CRL_APB__PL*_REF_CTRL__SRCSEL '$src' is not IOPLL, RPLL or DPLL (stub)" }
    }
  }
  # {act d0 d1}: the divider pair nearest to the request (the smaller product on a tie)
  proc pl_clock {cell n} {
    set want [cfg $cell PSU__CRL_APB__PL${n}_REF_CTRL__FREQMHZ 100]
    set pll [pll_mhz [cfg $cell PSU__CRL_APB__PL${n}_REF_CTRL__SRCSEL IOPLL]]
    set best {}
    for {set d0 1} {$d0 <= 63} {incr d0} {
      for {set d1 1} {$d1 <= 63} {incr d1} {
        set f [expr {$pll / ($d0 * $d1)}]
        set err [expr {abs($f - $want)}]
        if {$best eq "" || $err < [lindex $best 0] - 1e-9} { set best [list $err $f $d0 $d1] }
      }
    }
    return [list [format %.6f [lindex $best 1]] [lindex $best 2] [lindex $best 3]]
  }

  # ---- clocking wizard ----
  # The input frequency: the PS pl_clk<n> on clk_in1's net (what IP integrator propagates).
  proc wiz_input_mhz {cell} {
    variable nets
    variable cells
    foreach net $nets {
      if {"$cell/clk_in1" ni $net} { continue }
      foreach p $net {
        lassign [split $p /] c pin
        if {[dict exists $cells $c] && [dict get $cells $c kind] eq "ip" &&
            [dict get $cells $c ip] eq "zynq_ultra_ps_e" && [regexp {^pl_clk([0-3])$} $pin -> n]} {
          return [lindex [pl_clock $c $n] 0]
        }
      }
    }
    return ""
  }
  # {fout M D O}: an exact solution for the nominal ratio if one exists, else the nearest.
  proc mmcm {cell} {
    set fin [wiz_input_mhz $cell]
    if {$fin eq ""} { error "ERROR: \[BD 41-758\] /$cell/clk_in1 has no clock source (stub)" }
    set want [cfg $cell CLKOUT1_REQUESTED_OUT_FREQ 100.000]
    set nominal [expr {round($fin)}]    ;# the wizard works on the requested ratio
    set best {}
    for {set d 1} {$d <= 106} {incr d} {
      if {$nominal / double($d) < 10} { break }
      for {set m 2} {$m <= 128} {incr m} {
        set vco [expr {$nominal * $m / double($d)}]
        if {$vco < 800 || $vco > 1600} { continue }
        set o [expr {max(1, min(128, round($vco / $want)))}]
        set err [expr {abs($vco / $o - $want)}]
        if {$best eq "" || $err < [lindex $best 0] - 1e-9} { set best [list $err $m $d $o] }
      }
    }
    lassign $best - m d o
    return [list [expr {$fin * $m / double($d) / $o}] $m $d $o]
  }

  # Ports and IP-integrator interface names of Verilog module `name` in `text`
  # (ANSI port list; interfaces from (* X_INTERFACE_INFO = "vlnv NAME LOGICAL" *)).
  proc module_ports {text name} {
    set text [regsub -all {//[^\n]*} $text ""]
    if {![regexp "module\\s+$name\\M(.*?)\\)\\s*;" $text -> head]} {
      error "stub: cannot read the port list of module $name"
    }
    set pins {}
    foreach {- p} [regexp -all -inline {(?:input|output|inout)\s+(?:wire\s+|reg\s+|logic\s+)*(?:signed\s+)?(?:\[[^\]]*\]\s*)?([A-Za-z_]\w*)} $head] {
      lappend pins $p
    }
    set intfs {}
    foreach {- n} [regexp -all -inline {X_INTERFACE_INFO\s*=\s*"\S+\s+(\S+)\s+\S+"} $head] {
      if {$n ni $intfs} { lappend intfs $n }
    }
    return [dict create pins $pins intfs $intfs]
  }

  proc check_pin {ref kind} {
    variable cells
    set ref [string trimleft $ref /]
    set parts [split $ref /]
    if {[llength $parts] != 2} { return }
    lassign $parts cell pin
    if {![dict exists $cells $cell]} {
      error "ERROR: \[BD 5-xx\] '$ref': no cell '$cell' in the block design (stub)"
    }
    set info [dict get $cells $cell]
    set what [expr {$kind eq {pins} ? {pin} : {interface}}]
    if {[dict get $info kind] eq "ip"} {
      set ip [dict get $info ip]
      if {![known $ip [expr {$kind eq {pins} ? {pin} : {intf}}] $pin]} {
        variable catalog
        error "ERROR: \[BD 5-106\] '$ref': $ip has no $what '$pin'\
          ([dict get $catalog $ip source]; stub list vivado/stubs/ip_catalog.txt)"
      }
      return
    }
    if {$pin ni [dict get $info $kind]} {
      error "ERROR: '$ref': module-reference cell $cell has no $what '$pin' (has: [dict get $info $kind]) (stub)"
    }
  }

  proc env {name default} {
    if {[info exists ::env($name)] && $::env($name) ne ""} { return $::env($name) }
    return $default
  }

  proc json_str {s} {
    return "\"[string map {\\ \\\\ \" \\\" \n \\n \r \\r \t \\t} $s]\""
  }

  proc record {cmd args} {
    variable log
    set items {}
    foreach a $args { lappend items [json_str $a] }
    set fh [open $log a]
    puts $fh "{\"cmd\": [json_str $cmd], \"args\": \[[join $items {, }]\]}"
    close $fh
  }

  # The non-option arguments of a command, given which options take a value.
  proc positional {argl valued} {
    set out {}
    for {set i 0} {$i < [llength $argl]} {incr i} {
      set a [lindex $argl $i]
      if {[string index $a 0] eq "-" && ![string is double -strict $a]} {
        if {$a in $valued} { incr i }
        continue
      }
      lappend out $a
    }
    return $out
  }

  proc option {argl name {default ""}} {
    set i [lsearch -exact $argl $name]
    if {$i < 0 || $i + 1 >= [llength $argl]} { return $default }
    return [lindex $argl [expr {$i + 1}]]
  }

  proc need_file {cmd f} {
    if {![file isfile $f]} {
      error "ERROR: \[Vivado 12-172\] $cmd: file '$f' does not exist (stub)"
    }
  }

  proc write_text {path text} {
    file mkdir [file dirname $path]
    set fh [open $path w]
    puts -nonewline $fh $text
    close $fh
  }

  proc wns {} { return [env EFGCN_STUB_WNS 0.412] }
  proc whs {} { return [env EFGCN_STUB_WHS 0.011] }

  proc report_header {cmdline state} {
    set v [::version -short]
    return [join [list \
      "Copyright 1986-2022 Xilinx, Inc. All Rights Reserved. Copyright 2022-2024 Advanced Micro Devices, Inc. All Rights Reserved." \
      [string repeat - 100] \
      "| Tool Version : Vivado v.$v (lin64) Build 5076996 Wed May 22 18:36:09 MDT 2024" \
      "| Date         : [clock format [clock seconds] -format {%a %b %e %H:%M:%S %Y}]" \
      "| Host         : stub running 64-bit Debian GNU/Linux 12 (bookworm)" \
      "| Command      : $cmdline" \
      "| Design       : efgcn_bd_wrapper" \
      "| Device       : xczu7ev-ffvc1156-2-e" \
      "| Speed File   : -2" \
      "| Design State : $state" \
      [string repeat - 100] ""] "\n"]
  }

  proc site_table {rows} {
    set w0 0
    foreach r $rows { set w0 [expr {max($w0, [string length [lindex $r 0]])}] }
    set sep "+-[string repeat - $w0]-+-------+-------+------------+-----------+-------+"
    set out [list $sep [format "| %-*s | %5s | %5s | %10s | %9s | %5s |" $w0 "Site Type" Used \
                                Fixed Prohibited Available Util%] $sep]
    foreach r $rows {
      lassign $r name used avail
      if {$avail eq ""} {
        lappend out [format "| %-*s | %5s | %5s | %10s | %9s | %5s |" $w0 $name $used 0 "" "" ""]
      } else {
        set pct [expr {$avail > 0 ? 100.0 * $used / $avail : 0}]
        set p [expr {$pct > 0 && $pct < 0.01 ? "<0.01" : [format %.2f $pct]}]
        lappend out [format "| %-*s | %5s | %5s | %10s | %9s | %5s |" $w0 $name $used 0 0 \
                                $avail $p]
      }
    }
    lappend out $sep
    return [join $out "\n"]
  }

  proc fake_utilization {cmdline} {
    set lut 48211; set logic 46102; set lutmem 2109; set ff 17342
    set r36 142; set r18 21; set tile [expr {$r36 + $r18 / 2.0}]
    set tile [expr {$tile == int($tile) ? int($tile) : $tile}]
    return [join [list [report_header $cmdline Routed] \
      "Utilization Design Information" "" \
      "Table of Contents" "-----------------" "1. CLB Logic" "2. CLB Logic Distribution" \
      "3. BLOCKRAM" "4. ARITHMETIC" "" \
      "1. CLB Logic" "------------" "" \
      [site_table [list [list "CLB LUTs" $lut 230400] [list "  LUT as Logic" $logic 230400] \
        [list "  LUT as Memory" $lutmem 101760] [list "CLB Registers" $ff 460800] \
        [list "  Register as Flip Flop" $ff 460800] [list "  Register as Latch" 0 460800] \
        [list "CARRY8" 1234 28800] [list "F7 Muxes" 311 115200]]] \
      "" "" "3. BLOCKRAM" "-----------" "" \
      [site_table [list [list "Block RAM Tile" $tile 312] [list "  RAMB36/FIFO*" $r36 312] \
        [list "    RAMB36E2 only" $r36 ""] [list "  RAMB18" $r18 624] \
        [list "    RAMB18E2 only" $r18 ""] [list "URAM" 0 96]]] \
      "* Note: Each Block RAM Tile only has one FIFO logic available and therefore can accommodate only one FIFO36E2 or one FIFO18E2. However, if a FIFO18E2 occupies a Block RAM Tile, that tile can still accommodate a RAMB18E2" \
      "" "" "4. ARITHMETIC" "-------------" "" \
      [site_table [list [list "DSPs" 90 1728] [list "  DSP48E2 only" 90 ""]]] "" ""] "\n"]
  }

  variable hier_rows {
    {0 efgcn_bd_wrapper (top) 48211 46102 2101 8 17342 142 21 0 90}
    {1 efgcn_bd_i efgcn_bd 48211 46102 2101 8 17342 142 21 0 90}
    {2 axi_dma_0 efgcn_bd_axi_dma_0_0 1702 1545 157 0 2513 2 0 0 0}
    {2 efgcn_ip_wrap_0 efgcn_bd_efgcn_ip_wrap_0_0 45103 43230 1865 8 13870 140 21 0 90}
    {3 inst efgcn_ip_wrap 45103 43230 1865 8 13870 140 21 0 90}
    {4 u_core efgcn_top 45040 43167 1865 8 13786 140 21 0 90}
    {4 u_regs efgcn_axil_regs 63 63 0 0 84 0 0 0 0}
    {2 proc_sys_reset_0 efgcn_bd_proc_sys_reset_0_0 18 17 1 0 40 0 0 0 0}
    {2 smartconnect_hp efgcn_bd_smartconnect_hp_0 1388 1311 77 0 919 0 0 0 0}
  }

  proc fake_hier_utilization {cmdline} {
    variable hier_rows
    set cols {Instance Module {Total LUTs} {Logic LUTs} LUTRAMs SRLs FFs RAMB36 RAMB18 URAM \
              {DSP Blocks}}
    set cells {}
    foreach r $hier_rows {
      set d [lindex $r 0]
      lappend cells [concat [list "[string repeat {  } $d][lindex $r 1]"] [lrange $r 2 end]]
    }
    set widths {}
    for {set c 0} {$c < [llength $cols]} {incr c} {
      set w [string length [lindex $cols $c]]
      foreach row $cells { set w [expr {max($w, [string length [lindex $row $c]])}] }
      lappend widths $w
    }
    set sep "+"
    foreach w $widths { append sep "[string repeat - [expr {$w + 2}]]+" }
    set head "|"
    foreach c $cols w $widths {
      set pad [expr {$w - [string length $c]}]
      append head " [string repeat { } [expr {$pad / 2}]]$c[string repeat { } [expr {$pad - $pad / 2}]] |"
    }
    set lines [list $sep $head $sep]
    foreach row $cells {
      set line "|"
      set c 0
      foreach v $row w $widths {
        if {$c == 0} { append line [format " %-*s |" $w $v] } else { append line [format " %*s |" $w $v] }
        incr c
      }
      lappend lines $line
    }
    lappend lines $sep
    return [join [list [report_header $cmdline Routed] "Utilization Design Information" "" \
      "Table of Contents" "-----------------" "1. Utilization by Hierarchy" "" \
      "1. Utilization by Hierarchy" "---------------------------" "" [join $lines "\n"] \
      "* Note: The sum of lower-level cells may be larger than their parent cells total, due to cross-hierarchy LUT combining" \
      "" ""] "\n"]
  }

  proc fake_timing_summary {cmdline} {
    set wns [wns]; set whs [whs]
    set tns [expr {$wns < 0 ? $wns * 37 : 0.0}]
    set tnsf [expr {$wns < 0 ? 37 : 0}]
    set ths [expr {$whs < 0 ? $whs * 3 : 0.0}]
    set thsf [expr {$whs < 0 ? 3 : 0}]
    set verdict [expr {$wns < 0 || $whs < 0 ? "Timing constraints are not met." \
                                           : "All user specified timing constraints are met."}]
    set hdr "    WNS(ns)      TNS(ns)  TNS Failing Endpoints  TNS Total Endpoints      WHS(ns)      THS(ns)  THS Failing Endpoints  THS Total Endpoints     WPWS(ns)     TPWS(ns)  TPWS Failing Endpoints  TPWS Total Endpoints  "
    set dash "    -------      -------  ---------------------  -------------------      -------      -------  ---------------------  -------------------     --------     --------  ----------------------  --------------------  "
    set row [format "  %9.3f    %9.3f  %21d  %19d    %9.3f    %9.3f  %21d  %19d    %9.3f    %9.3f  %22d  %20d  " \
               $wns $tns $tnsf 51234 $whs $ths $thsf 51234 1.167 0.000 0 19876]
    set bar [string repeat - 96]
    return [join [list [report_header $cmdline Routed] "Timing Summary Report" "" \
      $bar "| Timer Settings" "| --------------" $bar "" \
      "  Enable Multi Corner Analysis               :  Yes" "" \
      $bar "| Design Timing Summary" "| ---------------------" $bar "" $hdr $dash $row "" "" \
      $verdict "" "" $bar "| Clock Summary" "| -------------" $bar "" \
      "Clock                            Waveform(ns)         Period(ns)      Frequency(MHz)" \
      "-----                            ------------         ----------      --------------" \
      {*}[clock_rows] "" ""] "\n"]
  }

  # The Clock Summary rows of the design in memory: pl_clk0 as the PS IP creates it, the
  # wizard's clk_out1 derived from it (indented, as Vivado lists generated clocks).
  proc clock_rows {} {
    variable cells
    set rows {}
    dict for {c info} $cells {
      if {[dict get $info kind] ne "ip"} { continue }
      switch -- [dict get $info ip] {
        zynq_ultra_ps_e { set f [lindex [pl_clock $c 0] 0]; set name clk_pl_0; set ind "" }
        clk_wiz { set f [lindex [mmcm $c] 0]; set name "clk_out1_efgcn_bd_${c}_0"; set ind "  " }
        default { continue }
      }
      set per [expr {1000.0 / $f}]
      lappend rows [format "%-33s%-21s%-16s%-16s" "$ind$name" \
        "{0.000 [format %.3f [expr {$per / 2}]]}" [format %.3f $per] [format %.3f $f]]
    }
    if {$rows eq {}} {     ;# out-of-context runs: the generated clock on clk_i
      set rows [list [format "%-33s%-21s%-16s%-16s" clk "{0.000 2.500}" 5.000 200.000]]
    }
    return $rows
  }
}

# ---- the stubs -------------------------------------------------------------------------------

proc version {args} {
  efgcn_stub::record version {*}$args
  set v [efgcn_stub::env EFGCN_STUB_VERSION ""]
  if {$v eq ""} {
    set fh [open [file join $efgcn_stub::here .. VIVADO_VERSION] r]
    set v [string trim [read $fh]]
    close $fh
  }
  if {"-short" in $args} { return $v }
  return "Vivado v$v (64-bit)"
}

proc create_project {args} { efgcn_stub::record create_project {*}$args; return project_1 }
proc current_project {args} { efgcn_stub::record current_project {*}$args; return project_1 }
proc current_design {args} { efgcn_stub::record current_design {*}$args; return efgcn_bd_wrapper }
proc get_board_parts {args} {
  efgcn_stub::record get_board_parts {*}$args
  if {[efgcn_stub::env EFGCN_STUB_NO_BOARD 0]} { return "" }
  return [lindex [efgcn_stub::positional $args {-of_objects -filter -regexp}] 0]
}
proc set_property {args} {
  efgcn_stub::record set_property {*}$args
  set a [lsearch -all -inline -not -exact $args -quiet]
  if {[lindex $a 0] eq "-dict"} {
    set pairs [lindex $a 1]
    set objs [lrange $a 2 end]
  } else {
    set pairs [lrange $a 0 1]
    set objs [lrange $a 2 end]
  }
  if {[llength $pairs] % 2} { error "ERROR: set_property: odd name/value list '$pairs' (stub)" }
  foreach obj [join $objs] {
    set cell [efgcn_stub::cell_of $obj]
    if {$cell eq "" || [dict get $efgcn_stub::cells $cell kind] ne "ip"} { continue }
    foreach {k v} $pairs {
      if {![string match CONFIG.* $k]} { continue }
      efgcn_stub::check_config $cell $k
      dict set efgcn_stub::cells $cell cfg $k $v
    }
  }
  return ""
}
proc get_property {args} {
  efgcn_stub::record get_property {*}$args
  set pos [efgcn_stub::positional $args {-min -max}]
  lassign $pos name obj
  if {$name eq "SLACK"} {
    return [expr {$obj eq "stub_hold_path" ? [efgcn_stub::whs] : [efgcn_stub::wns]}]
  }
  # a pin's propagated clock frequency
  if {$name eq "CONFIG.FREQ_HZ" && [llength [split $obj /]] == 2} {
    lassign [split $obj /] c pin
    set ip [expr {[efgcn_stub::cell_of $c] ne "" ? [dict get $efgcn_stub::cells $c ip] : ""}]
    if {$ip eq "zynq_ultra_ps_e" && [regexp {^pl_clk([0-3])$} $pin -> n]} {
      return [expr {round([lindex [efgcn_stub::pl_clock $c $n] 0] * 1e6)}]
    }
    if {$ip eq "clk_wiz" && $pin eq "clk_out1"} {
      return [expr {round([lindex [efgcn_stub::mmcm $c] 0] * 1e6)}]
    }
    return ""
  }
  set cell [efgcn_stub::cell_of $obj]
  if {$cell ne "" && [string match CONFIG.* $name]} {
    efgcn_stub::check_config $cell $name
    set ip [dict get $efgcn_stub::cells $cell ip]
    if {$ip eq "zynq_ultra_ps_e" &&
        [regexp {^CONFIG\.PSU__CRL_APB__PL([0-3])_REF_CTRL__(ACT_FREQMHZ|DIVISOR0|DIVISOR1)$} \
           $name -> n what]} {
      lassign [efgcn_stub::pl_clock $cell $n] act d0 d1
      return [dict get [dict create ACT_FREQMHZ $act DIVISOR0 $d0 DIVISOR1 $d1] $what]
    }
    if {$ip eq "clk_wiz" &&
        [regexp {^CONFIG\.MMCM_(CLKFBOUT_MULT_F|DIVCLK_DIVIDE|CLKOUT0_DIVIDE_F)$} $name -> what]} {
      lassign [efgcn_stub::mmcm $cell] - m d o
      return [dict get [dict create CLKFBOUT_MULT_F [format %.3f $m] DIVCLK_DIVIDE $d \
                          CLKOUT0_DIVIDE_F [format %.3f $o]] $what]
    }
    return [efgcn_stub::cfg $cell [string range $name 7 end] ""]
  }
  return ""
}

foreach efgcn_cmd {read_verilog read_vhdl read_mem} {
  proc $efgcn_cmd {args} [string map [list CMD $efgcn_cmd] {
    efgcn_stub::record CMD {*}$args
    foreach f [efgcn_stub::positional $args {-library}] {
      efgcn_stub::need_file CMD $f
      lappend efgcn_stub::files [file normalize $f]
    }
    return ""
  }]
}
proc read_xdc {args} {
  efgcn_stub::record read_xdc {*}$args
  foreach f [efgcn_stub::positional $args {-mode -ref -cells}] {
    efgcn_stub::need_file read_xdc $f
    lappend efgcn_stub::files [file normalize $f]
  }
  return ""
}
proc update_compile_order {args} { efgcn_stub::record update_compile_order {*}$args; return "" }

proc create_bd_design {args} {
  efgcn_stub::record create_bd_design {*}$args
  set dir [efgcn_stub::option $args -dir .]
  set name [lindex [efgcn_stub::positional $args {-dir -cell -mode}] 0]
  set bd [file normalize [file join $dir $name $name.bd]]
  efgcn_stub::write_text $bd "{\"design\": {\"name\": \"$name\", \"stub\": true}}\n"
  lappend efgcn_stub::bd_files $bd
  return $name
}
proc current_bd_design {args} {
  efgcn_stub::record current_bd_design {*}$args
  return [lindex $args end]
}
proc create_bd_cell {args} {
  efgcn_stub::record create_bd_cell {*}$args
  if {[efgcn_stub::option $args -type] eq "module"} {
    # module reference: the referenced module must be in a file read before
    set ref [efgcn_stub::option $args -reference]
    set found 0
    foreach f $efgcn_stub::files {
      if {[file extension $f] in {.v .sv}} {
        set fh [open $f r]; set text [read $fh]; close $fh
        if {[regexp "(^|\n)\\s*module\\s+$ref\\M" $text]} { set found 1; break }
      }
    }
    if {!$found} { error "ERROR: \[BD 41-1665\] module '$ref' not found in the project sources (stub)" }
    dict set efgcn_stub::cells [lindex $args end] \
      [dict merge {kind module} [efgcn_stub::module_ports $text $ref]]
  } else {
    set vlnv [efgcn_stub::option $args -vlnv]
    set ip [efgcn_stub::ip_by_vlnv $vlnv]
    if {$ip eq ""} {
      error "ERROR: \[BD 5-390\] IP definition '$vlnv' not found in the IP catalog (stub list\
        vivado/stubs/ip_catalog.txt)"
    }
    dict set efgcn_stub::cells [lindex $args end] [dict create kind ip ip $ip cfg {}]
  }
  return "/[lindex $args end]"
}
# cell/pin references: the cell must exist; on a module-reference cell the pin (or interface)
# must be one the referenced module really has (ports, X_INTERFACE_INFO interface names).
proc get_bd_pins {args} {
  efgcn_stub::record get_bd_pins {*}$args
  set pos [efgcn_stub::positional $args {-of_objects -filter}]
  foreach p $pos { efgcn_stub::check_pin $p pins }
  return $pos
}
proc get_bd_intf_pins {args} {
  efgcn_stub::record get_bd_intf_pins {*}$args
  set pos [efgcn_stub::positional $args {-of_objects -filter}]
  foreach p $pos { efgcn_stub::check_pin $p intfs }
  return $pos
}
proc get_bd_cells {args} {
  efgcn_stub::record get_bd_cells {*}$args
  set pos [efgcn_stub::positional $args {-of_objects -filter}]
  foreach c $pos {
    if {![dict exists $efgcn_stub::cells [string trimleft $c /]]} {
      error "ERROR: get_bd_cells: no cell '$c' (stub)"
    }
  }
  return $pos
}
foreach efgcn_cmd {get_bd_ports get_bd_nets} {
  proc $efgcn_cmd {args} [string map [list CMD $efgcn_cmd] {
    efgcn_stub::record CMD {*}$args
    return [efgcn_stub::positional $args {-of_objects -filter}]
  }]
}
proc connect_bd_net {args} {
  efgcn_stub::record connect_bd_net {*}$args
  lappend efgcn_stub::nets [join [efgcn_stub::positional $args {-net}]]
  return ""
}
# IP integrator's FREQ_HZ check: a clocking wizard told another input frequency than the
# clock it is connected to (BD 41-238 in Vivado).
proc validate_bd_design {args} {
  efgcn_stub::record validate_bd_design {*}$args
  dict for {c info} $efgcn_stub::cells {
    if {[dict get $info kind] ne "ip" || [dict get $info ip] ne "clk_wiz"} { continue }
    set fin [efgcn_stub::wiz_input_mhz $c]
    set user [efgcn_stub::cfg $c PRIM_IN_FREQ ""]
    if {$fin eq ""} { error "ERROR: \[BD 41-758\] /$c/clk_in1 is not connected to a clock (stub)" }
    if {$user ne "" && abs($user - $fin) > 1e-6 * $fin} {
      error "ERROR: \[BD 41-238\] FREQ_HZ of /$c/clk_in1 ([expr {round($user * 1e6)}])\
        does not match its source ([expr {round($fin * 1e6)}]) (stub)"
    }
  }
  return ""
}
foreach efgcn_cmd {apply_bd_automation connect_bd_intf_net assign_bd_address save_bd_design} {
  proc $efgcn_cmd {args} [string map [list CMD $efgcn_cmd] {
    efgcn_stub::record CMD {*}$args
    return ""
  }]
}

proc get_files {args} {
  efgcn_stub::record get_files {*}$args
  if {"-of_objects" in $args} {
    set bd [efgcn_stub::option $args -of_objects]
    if {[dict exists $efgcn_stub::generated $bd]} { return [dict get $efgcn_stub::generated $bd] }
    return ""
  }
  set out {}
  foreach pat [efgcn_stub::positional $args {-filter -of_objects -compile_order -used_in}] {
    foreach f [concat $efgcn_stub::bd_files $efgcn_stub::files] {
      if {$f eq [file normalize $pat] || [string match $pat $f] || [string match */$pat $f]} {
        lappend out $f
      }
    }
  }
  return [lsort -unique $out]
}

proc generate_target {args} {
  efgcn_stub::record generate_target {*}$args
  set bd [lindex $args end]
  if {$bd ni $efgcn_stub::bd_files} { error "ERROR: generate_target: no block design '$bd' (stub)" }
  set name [file rootname [file tail $bd]]
  set dir [file dirname $bd]
  set hwh [file join $dir hw_handoff $name.hwh]
  efgcn_stub::write_text $hwh "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<EDKSYSTEM EDWVERSION=\"1.2\" TIMESTAMP=\"stub\" VIVADOVERSION=\"[version -short]\">\n  <MODULES/>\n</EDKSYSTEM>\n"
  dict lappend efgcn_stub::generated $bd $hwh
  return ""
}
proc make_wrapper {args} {
  efgcn_stub::record make_wrapper {*}$args
  set bd [efgcn_stub::option $args -files]
  if {$bd ni $efgcn_stub::bd_files} { error "ERROR: make_wrapper: no block design '$bd' (stub)" }
  set name [file rootname [file tail $bd]]
  set w [file join [file dirname $bd] hdl ${name}_wrapper.v]
  efgcn_stub::write_text $w "// stub wrapper\nmodule ${name}_wrapper ();\nendmodule\n"
  dict lappend efgcn_stub::generated $bd $w
  return $w
}

proc synth_design {args} {
  efgcn_stub::record synth_design {*}$args
  set top [efgcn_stub::option $args -top]
  if {$top eq ""} { error "ERROR: synth_design needs -top (stub)" }
  set found 0
  foreach f $efgcn_stub::files {
    if {[file extension $f] in {.v .sv}} {
      set fh [open $f r]; set text [read $fh]; close $fh
      if {[regexp "(^|\n)\\s*module\\s+$top\\M" $text]} { set found 1; break }
    }
  }
  if {!$found} { error "ERROR: \[Synth 8-439\] module '$top' not found (stub)" }
  set efgcn_stub::synth_top $top
  return ""
}
foreach efgcn_cmd {opt_design place_design phys_opt_design route_design} {
  proc $efgcn_cmd {args} [string map [list CMD $efgcn_cmd] {
    efgcn_stub::record CMD {*}$args
    if {$efgcn_stub::synth_top eq ""} { error "ERROR: CMD before synth_design (stub)" }
    return ""
  }]
}
proc write_checkpoint {args} {
  efgcn_stub::record write_checkpoint {*}$args
  efgcn_stub::write_text [lindex [efgcn_stub::positional $args {}] 0] "stub checkpoint\n"
  return ""
}
# The options of report_utilization and report_timing_summary in UG835 (2023.1 and 2025.1
# list the same; 2024.1 between them): another option is an error, as in Vivado.
namespace eval efgcn_stub {
  variable report_options {
    report_utilization {-file -append -pblocks -evaluate_pblock -exclude_child_pblocks
      -exclude_non_assigned -cells -return_string -slr -packthru -name -no_primitives
      -omit_locs -hierarchical -spreadsheet_file -spreadsheet_table -spreadsheet_depth
      -hierarchical_depth -hierarchical_percentages -quiet -verbose}
    report_timing_summary {-check_timing_verbose -delay_type -no_detailed_paths -setup -hold
      -max_paths -nworst -unique_pins -path_type -input_pins -no_pr_attribute -slack_lesser_than
      -report_unconstrained -significant_digits -no_header -file -append -name -return_string
      -warn_on_violation -datasheet -cells -rpx -quiet -verbose}
  }
  proc check_options {cmd argl} {
    variable report_options
    foreach a $argl {
      if {[string index $a 0] eq "-" && ![string is double -strict $a] &&
          $a ni [dict get $report_options $cmd]} {
        error "ERROR: \[Common 17-170\] Unknown option '$a', please type '$cmd -help' for\
          usage info (stub: UG835 options)"
      }
    }
  }
}
proc report_utilization {args} {
  efgcn_stub::record report_utilization {*}$args
  efgcn_stub::check_options report_utilization $args
  set f [efgcn_stub::option $args -file]
  if {$f eq ""} { return "" }
  set cmdline "report_utilization [join $args { }]"
  if {"-hierarchical" in $args} {
    efgcn_stub::write_text $f [efgcn_stub::fake_hier_utilization $cmdline]
  } else {
    efgcn_stub::write_text $f [efgcn_stub::fake_utilization $cmdline]
  }
  return ""
}
proc report_timing_summary {args} {
  efgcn_stub::record report_timing_summary {*}$args
  efgcn_stub::check_options report_timing_summary $args
  set f [efgcn_stub::option $args -file]
  if {$f ne ""} {
    efgcn_stub::write_text $f [efgcn_stub::fake_timing_summary \
                                 "report_timing_summary [join $args { }]"]
  }
  return ""
}
proc report_route_status {args} {
  efgcn_stub::record report_route_status {*}$args
  set f [efgcn_stub::option $args -file]
  if {$f ne ""} { efgcn_stub::write_text $f "Design Route Status (stub)\n  # of unrouted nets : 0\n" }
  return ""
}
proc get_timing_paths {args} {
  efgcn_stub::record get_timing_paths {*}$args
  if {"-hold" in $args} { return stub_hold_path }
  return stub_setup_path
}
proc write_bitstream {args} {
  efgcn_stub::record write_bitstream {*}$args
  efgcn_stub::write_text [lindex [efgcn_stub::positional $args {-bin_file}] 0] "stub bitstream\n"
  return ""
}
proc write_hw_platform {args} {
  efgcn_stub::record write_hw_platform {*}$args
  efgcn_stub::write_text [efgcn_stub::option $args -file] "stub xsa\n"
  return ""
}
unset efgcn_cmd
efgcn_stub::load_catalog [efgcn_stub::env EFGCN_STUB_CATALOG \
                            [file join $efgcn_stub::here ip_catalog.txt]]
