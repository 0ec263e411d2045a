// SPDX-License-Identifier: MIT
//
// Golden: golden/graph.py: NeighbourhoodMatrix (storage); test: tb/cocotb/test_u_generate_graph.py.
//
// u_gg_nm_ram: the neighbourhood matrix of u_generate_graph, an inferred true dual-port RAM
// (UG901 "true dual port, read first" template: one process per port, no vendor IP).
// Each port: enable, write enable, address, write data; the read data register (the block
// RAM's output latch) is updated on every enabled cycle with the word as it was before a
// write on the same port (read first), so read latency is one cycle. The two ports never
// touch the same address in the same cycle in u_gg_edges (its schedule guarantees it), so
// the cross-port collision behaviour does not matter.
// The array has no reset (block RAM contents cannot be reset); u_gg_edges clears it with
// writes after rst_i and on every RESET token.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_gg_nm_ram #(
  parameter int WIDTH = 8,  // bits per word
  parameter int AW    = 10  // address bits; depth = 2**AW words
) (
  input  wire logic             clk_i,

  input  wire logic             a_en_i,
  input  wire logic             a_we_i,
  input  wire logic [AW-1:0]    a_addr_i,
  input  wire logic [WIDTH-1:0] a_wdata_i,
  output logic      [WIDTH-1:0] a_rdata_o,

  input  wire logic             b_en_i,
  input  wire logic             b_we_i,
  input  wire logic [AW-1:0]    b_addr_i,
  input  wire logic [WIDTH-1:0] b_wdata_i,
  output logic      [WIDTH-1:0] b_rdata_o
);

  initial begin
    if (WIDTH < 1 || AW < 1)
      $fatal(1, "u_gg_nm_ram: WIDTH and AW must be >= 1 (got %0d, %0d) (instance %m)",
             WIDTH, AW);
  end

  // Written by both port processes: that is what makes it a true dual-port RAM.
  /* verilator lint_off MULTIDRIVEN */
  logic [WIDTH-1:0] mem_q [2**AW];
  /* verilator lint_on MULTIDRIVEN */
  logic [WIDTH-1:0] a_rdata_q, b_rdata_q;

  assign a_rdata_o = a_rdata_q;
  assign b_rdata_o = b_rdata_q;

  always_ff @(posedge clk_i) begin
    if (a_en_i) begin
      if (a_we_i) mem_q[a_addr_i] <= a_wdata_i;
      a_rdata_q <= mem_q[a_addr_i];
    end
  end

  always_ff @(posedge clk_i) begin
    if (b_en_i) begin
      if (b_we_i) mem_q[b_addr_i] <= b_wdata_i;
      b_rdata_q <= mem_q[b_addr_i];
    end
  end

endmodule

`resetall
