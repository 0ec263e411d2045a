# SPDX-License-Identifier: MIT
#
# Helpers shared by build.tcl and ooc_synth.tcl. Plain Tcl 8.6 plus Vivado commands, so that
# the flow also runs under tclsh with vivado/stubs/vivado_stubs.tcl (tests/test_vivado_flow.py).

# -config_tcl <file> from -tclargs
proc efgcn_args {argv} {
  set cfg ""
  for {set i 0} {$i < [llength $argv]} {incr i} {
    set a [lindex $argv $i]
    switch -- $a {
      -config_tcl { incr i; set cfg [lindex $argv $i] }
      default     { efgcn_die "unknown argument '$a' (usage: -tclargs -config_tcl <config.tcl>)" }
    }
  }
  if {$cfg eq "" || ![file isfile $cfg]} {
    efgcn_die "no config.tcl given or not found ('$cfg'): run vivado/prepare.py (make -C vivado)"
  }
  return [file normalize $cfg]
}

proc efgcn_die {msg} {
  puts stderr "EFGCN ERROR: $msg"
  exit 1
}

# A step marker in the log (tests check the order of these and of the Vivado commands).
proc efgcn_step {name} {
  puts "EFGCN-STEP: $name ([clock format [clock seconds] -format {%H:%M:%S}])"
}

# The pinned Vivado version (vivado/VIVADO_VERSION): BD TCL and IP versions are tied to it.
# Its update releases (2024.1 -> 2024.1.2) carry the same IP versions and are accepted.
proc efgcn_version_ok {want have} {
  return [regexp "^[string map {. \\.} $want](\\.\[0-9\]+)?\$" $have]
}
proc efgcn_check_version {want} {
  set have [version -short]
  if {![efgcn_version_ok $want $have]} {
    efgcn_die "this flow is pinned to Vivado $want (vivado/VIVADO_VERSION), this is $have.\
      Install $want, or port the flow (IP versions in vivado/bd/efgcn_bd.tcl) and change the pin."
  }
  puts "EFGCN: Vivado $have (pinned $want)"
}

proc efgcn_warn_random {} {
  global EFGCN
  if {$EFGCN(random_params)} {
    puts "EFGCN WARNING: ###############################################################"
    puts "EFGCN WARNING: RANDOM model parameters ($EFGCN(parameters)): no BUNDLE was given."
    puts "EFGCN WARNING: this hardware classifies nothing; fine for resources and timing."
    puts "EFGCN WARNING: ###############################################################"
  }
  if {$EFGCN(top_stub)} {
    puts "EFGCN WARNING: efgcn_top is the PORT STUB vivado/stubs/efgcn_top_stub.sv:"
    puts "EFGCN WARNING: this build contains NO accelerator."
  }
}

# Read the ordered file list written by prepare.py: .sv as SystemVerilog, .v as Verilog.
proc efgcn_read_sources {sources_f} {
  set fh [open $sources_f r]
  set lines [split [read $fh] "\n"]
  close $fh
  set n 0
  foreach line $lines {
    set f [string trim $line]
    if {$f eq "" || [string index $f 0] eq "#"} { continue }
    if {![file isfile $f]} { efgcn_die "source $f (from $sources_f) does not exist" }
    switch -- [file extension $f] {
      .sv     { read_verilog -sv $f }
      .v      { read_verilog $f }
      .vhd    { read_vhdl $f }
      default { efgcn_die "unknown source type: $f" }
    }
    incr n
  }
  if {$n == 0} { efgcn_die "no sources in $sources_f" }
  return $n
}

proc efgcn_read_mem {files} {
  foreach f $files {
    if {![file isfile $f]} { efgcn_die "memory file $f does not exist" }
    read_mem $f
  }
}

# Worst slack of the routed design, "" when nothing is constrained.
proc efgcn_worst_slack {kind} {
  set paths [get_timing_paths -quiet -max_paths 1 -nworst 1 $kind]
  if {[llength $paths] == 0} { return "" }
  set slack [get_property SLACK [lindex $paths 0]]
  if {$slack eq "" || $slack eq "inf" || $slack eq "-inf"} { return "" }
  return $slack
}

# Flat and hierarchical utilization as text (report_utilization has no XML output in
# 2024.1, UG835); vivado/parse_reports.py reads the text tables.
proc efgcn_util_reports {prefix depth} {
  report_utilization -file ${prefix}_utilization.rpt
  report_utilization -hierarchical -hierarchical_depth $depth -file ${prefix}_utilization_hier.rpt
}

# A flat JSON object; the values of `numeric` keys are written as numbers, the rest as strings
# (a version like 2024.1 stays a string).
proc efgcn_write_json {path dict_value {numeric {}}} {
  set fh [open $path w]
  puts $fh "\{"
  set items {}
  dict for {k v} $dict_value {
    if {$k in $numeric && [string is double -strict $v]} {
      lappend items "  \"$k\": $v"
    } else {
      lappend items "  \"$k\": \"[string map {\\ \\\\ \" \\\"} $v]\""
    }
  }
  puts $fh [join $items ",\n"]
  puts $fh "\}"
  close $fh
}
