// SPDX-License-Identifier: MIT
//
// Golden: none (output stage of u_sync_conv / u_proj_conv); test: tb/cocotb/test_u_sync_conv.py.
//
// The record stage of a synchronous conv, shared by u_sync_conv and u_proj_conv: the last
// pipeline stage hands over one item per step_i (the caller's enable and its valid bit)
// with its flags; this module
//   * collects the outputs of a vertex's groups: grp_i (FQ bits) of each group's last item
//     (le_i) goes below the next ones; at the last group (lg_i) of a present vertex (adj_i
//     bit 4) the record {grp_i, earlier groups} is registered with addr_i / adj_i and held on
//     out_valid_o until out_ready_i (the caller freezes its pipeline meanwhile);
//   * counts the output rows whose records have all been accepted (rows_o, row overlap): an
//     item that ends its vertex (le_i && lg_i, or with SKIP_V the only item fe_i of an absent
//     vertex) at x = G-1 ends a row, at once without a record, else at the record's
//     handshake. clear_i (the conv idle) restarts the count; full_i (an empty channel being
//     closed) reports all G rows.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_conv_record #(
  parameter int G      = 8,                      // graph SIZE (power of two >= 2)
  parameter int FW     = 64,                     // record feature bits (BITS * DIM)
  parameter int FQ     = 8,                      // bits finished per group (a divisor of FW)
  parameter bit SKIP_V = 1'b0                    // an absent vertex is one item (fe_i)
) (
  input  wire logic                         clk_i,
  input  wire logic                         rst_i,
  input  wire logic                         clear_i,
  input  wire logic                         full_i,
  input  wire logic                         step_i,
  input  wire logic                         le_i,
  input  wire logic                         lg_i,
  input  wire logic                         fe_i,
  input  wire logic [2*$clog2(G)-1:0]       addr_i,
  input  wire logic [17:0]                  adj_i,
  input  wire logic [FQ-1:0]                grp_i,
  output logic                              out_valid_o,
  input  wire logic                         out_ready_i,
  output logic      [2*$clog2(G)-1:0]       out_addr_o,
  output logic      [17:0]                  out_adj_o,
  output logic      [FW-1:0]                out_feat_o,
  output logic      [$clog2(G+1)-1:0]       rows_o
);

  localparam int LG = $clog2(G);
  localparam int RW = $clog2(G + 1);
  localparam logic [LG-1:0] XMAX = LG'(G - 1);

  initial begin
    if (FQ < 1 || FW % FQ != 0)
      $fatal(1, "u_conv_record: FQ = %0d must divide FW = %0d (%m)", FQ, FW);
  end

  logic [FW-1:0] rec_feat;
  logic          rec_go, out_v_q;

  assign rec_go = step_i && le_i && lg_i && adj_i[4];

  if (FW > FQ) begin : g_acc
    logic [FW-FQ-1:0] acc_q;
    assign rec_feat = {grp_i, acc_q};
    always_ff @(posedge clk_i) begin
      if (step_i && le_i && !lg_i) acc_q <= rec_feat[FW-1:FQ];
    end
  end else begin : g_acc1
    assign rec_feat = grp_i;
  end

  always_ff @(posedge clk_i) begin
    if (rst_i)            out_v_q <= 1'b0;
    else if (rec_go)      out_v_q <= 1'b1;
    else if (out_ready_i) out_v_q <= 1'b0;
  end

  always_ff @(posedge clk_i) begin
    if (rec_go) begin
      out_addr_o <= addr_i;
      out_adj_o  <= adj_i;
      out_feat_o <= rec_feat;
    end
  end

  assign out_valid_o = out_v_q;

  // ---- output progress: rows whose records have all been accepted --------------------------
  // Any older record is accepted by the time a later item steps (the caller's enable).
  logic [RW-1:0] rows_q;
  logic          out_eor_q, vend, rows_now, rows_hs;

  assign vend     = (le_i && lg_i) || (SKIP_V && fe_i && !adj_i[4]);
  assign rows_now = step_i && vend && (addr_i[LG-1:0] == XMAX) && !adj_i[4];
  assign rows_hs  = out_v_q && out_ready_i && out_eor_q;

  always_ff @(posedge clk_i) begin
    if (rst_i || clear_i) rows_q <= '0;
    else                  rows_q <= rows_q + RW'(rows_now) + RW'(rows_hs);
  end

  always_ff @(posedge clk_i) begin
    if (rst_i)       out_eor_q <= 1'b0;
    else if (rec_go) out_eor_q <= (addr_i[LG-1:0] == XMAX);
  end

  assign rows_o = full_i ? RW'(G) : rows_q;

endmodule

`resetall
