// SPDX-License-Identifier: MIT
//
// Golden: none (storage of feature_mem); test: tb/cocotb/test_feature_mem.py.
//
// Inferred dual-port RAM, vendor neutral: port A read or write (one address), port B read.
//
//   port A: a_en_i && a_we_i  -> mem[a_addr_i] <= a_wdata_i
//                                block: a_rdata_o <= the old mem[a_addr_i] (read-first)
//                                ultra: a_rdata_o keeps its value (no change)
//           a_en_i && !a_we_i -> a_rdata_o <= mem[a_addr_i]  (data one cycle later)
//   port B: b_en_i            -> b_rdata_o <= mem[b_addr_i]  (data one cycle later)
//   An enable low holds the read register (a stalled pipeline keeps its data).
// Port A's write mode is the one each primitive has natively: BRAM's READ_FIRST, UltraRAM's
// no change (a URAM port reads or writes). yosys builds the other one in soft logic: no
// change on a BRAM costs WIDTH + 1 flip-flops and WIDTH LUTs (a hold register and its mux),
// read-first on a URAM a second URAM. Users read port A's data only in the cycle after a
// read (feature_mem's producers), so the two modes are interchangeable for them.
//
// STYLE picks the ram_style attribute: "block" (BRAM), "ultra" (UltraRAM) or "distributed"
// (LUT RAM, for shallow memories), the styles efgcn.config.feature_mem() chooses. Block and
// ultra read through their own output register (read latency 1, the RAM's output latch).
// Distributed reads are asynchronous, as LUT RAM reads are: a_rdata_o = mem[a_addr_i] and
// b_rdata_o = mem[b_addr_i] in the same cycle, whatever the enables (a_en_i gates the write
// only); the user registers what it keeps, after its own muxes (feature_mem: one register
// per output instead of one per block). Contents are not reset and have no initial value
// (UltraRAM has none): users clear the memory explicitly. A registered read of port B of the
// address port A writes in the same cycle returns the old word (read-first); so does a
// register that samples a distributed read at that edge.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_ram_dp #(
  parameter int DEPTH = 64,          // words (any value >= 2)
  parameter int WIDTH = 8,           // bits per word
  parameter     STYLE = "block"      // "block" | "ultra" | "distributed"
) (
  input  wire logic                     clk_i,

  input  wire logic                     a_en_i,
  input  wire logic                     a_we_i,
  input  wire logic [$clog2(DEPTH)-1:0] a_addr_i,
  input  wire logic [WIDTH-1:0]         a_wdata_i,
  output logic      [WIDTH-1:0]         a_rdata_o,

  input  wire logic                     b_en_i,
  input  wire logic [$clog2(DEPTH)-1:0] b_addr_i,
  output logic      [WIDTH-1:0]         b_rdata_o
);

  // STYLE is an untyped string parameter (Icarus 11 has no `parameter string`): compared with
  // literals of other lengths, it is zero-extended, which keeps the comparison exact
  /* verilator lint_off WIDTHEXPAND */
  initial begin
    if (DEPTH < 2 || WIDTH < 1)
      $fatal(1, "efgcn_ram_dp: DEPTH %0d must be >= 2 and WIDTH %0d >= 1 (%m)", DEPTH, WIDTH);
    if (STYLE != "block" && STYLE != "ultra" && STYLE != "distributed")
      $fatal(1, "efgcn_ram_dp: STYLE must be \"block\", \"ultra\" or \"distributed\" (%m)");
  end

  // One array per style, so the attribute is a literal (tools differ on parameter values in
  // attributes); exactly one branch is elaborated.
  if (STYLE == "ultra") begin : g_ultra
    (* ram_style = "ultra" *) logic [WIDTH-1:0] mem [DEPTH];
    always_ff @(posedge clk_i) begin
      if (a_en_i) begin
        if (a_we_i) mem[a_addr_i] <= a_wdata_i;
        else        a_rdata_o     <= mem[a_addr_i];
      end
    end
    always_ff @(posedge clk_i) begin
      if (b_en_i) b_rdata_o <= mem[b_addr_i];
    end
  end else if (STYLE == "distributed") begin : g_dist
    (* ram_style = "distributed" *) logic [WIDTH-1:0] mem [DEPTH];
    always_ff @(posedge clk_i) begin
      if (a_en_i && a_we_i) mem[a_addr_i] <= a_wdata_i;
    end
    assign a_rdata_o = mem[a_addr_i];
    assign b_rdata_o = mem[b_addr_i];
    logic unused_b_en;
    assign unused_b_en = b_en_i;
  end else begin : g_block
    (* ram_style = "block" *) logic [WIDTH-1:0] mem [DEPTH];
    always_ff @(posedge clk_i) begin
      if (a_en_i) begin
        if (a_we_i) mem[a_addr_i] <= a_wdata_i;
        a_rdata_o <= mem[a_addr_i];
      end
    end
    always_ff @(posedge clk_i) begin
      if (b_en_i) b_rdata_o <= mem[b_addr_i];
    end
  end
  /* verilator lint_on WIDTHEXPAND */

endmodule

`resetall
