// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: pool1_channel (its max/OR merge); test: tb/cocotb/test_u_maxpool.py.
//
// Read-modify-write engine of u_maxpool (pool1; u_sync_pool has its own): a stream of ops
//   MERGE (addr, adj, feat): cell[addr] = {feat: element-wise max, adj: OR}
//   CLOSE: the channel is complete -> close handshake once every write has been issued
//   RESET: the next closed channel is the first of its segment (close_first)
// against one single-address memory port (read data one cycle after mem_rd_o).
//
// Memory word: adjacency in [ADJ_W-1:0], feature f at [ADJ_W + BITS*f +: BITS].
//
// Pipeline (one op register, then fixed latency, no stall after the read):
//   P0  op register; a MERGE issues its read when the port is free (no write this cycle)
//   P1  read data arrives (mem_rdata_i)
//   P2  rdata registered; merge with the op -> write register
//   P3  write (mem_we_o)
// A MERGE read at cycle r misses the writes of cycles r+1 and r+2 (earlier ops still in
// flight); exactly those two are held in the write register (P3, this cycle) and the
// last-write register (last cycle), and the merge takes the newest one with the same address
// instead of the read data (forwarding). So back-to-back ops on one cell need no stall.
// (With the registered s_ready_o, reads are at least 2 cycles apart, so a write in the
// merge's own cycle cannot belong to an earlier op and the P3 branch never fires; it is kept
// so that a faster op register stays correct. Mutation testing reports it as equivalent.)
// Port: reads and writes share the address; writes win. Sustained: one MERGE per 2 cycles.
// s_ready_o is a register (the op register is empty).
// CLOSE: close_valid_o rises when P1..P3 are empty (the channel's last write was in an
// earlier cycle, never in the handshake cycle); close_ready_i low holds it (and, through the
// full op register, the input stream).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_mp_rmw #(
  parameter int ADDR_W = 6,
  parameter int ADJ_W  = 18,
  parameter int BITS   = 8,
  parameter int DIM    = 8
) (
  input  wire logic                    clk_i,
  input  wire logic                    rst_i,

  input  wire logic                    s_valid_i,
  output logic                         s_ready_o,
  input  wire logic [1:0]              s_op_i,      // 0 MERGE, 1 CLOSE, 2 RESET
  input  wire logic [ADDR_W-1:0]       s_addr_i,
  input  wire logic [ADJ_W-1:0]        s_adj_i,
  input  wire logic [BITS*DIM-1:0]     s_feat_i,

  output logic [ADDR_W-1:0]            mem_addr_o,
  output logic                         mem_rd_o,
  input  wire logic [ADJ_W+BITS*DIM-1:0] mem_rdata_i,
  output logic                         mem_we_o,
  output logic [ADJ_W+BITS*DIM-1:0]    mem_wdata_o,

  output logic                         close_valid_o,
  input  wire logic                    close_ready_i,
  output logic                         close_first_o
);

  localparam int DW = ADJ_W + BITS * DIM;
  localparam logic [1:0] OP_MERGE = 2'd0, OP_CLOSE = 2'd1, OP_RESET = 2'd2;

  initial begin
    if (ADDR_W < 1 || ADJ_W < 1 || BITS < 1 || DIM < 1)
      $fatal(1, "u_mp_rmw: ADDR_W %0d, ADJ_W %0d, BITS %0d, DIM %0d must be >= 1 (%m)",
             ADDR_W, ADJ_W, BITS, DIM);
  end

  // merge of a stored word and an op: features max, adjacency OR
  function automatic logic [DW-1:0] merge(input logic [DW-1:0] word,
                                          input logic [ADJ_W-1:0] adj,
                                          input logic [BITS*DIM-1:0] feat);
    logic [DW-1:0] r;
    r[ADJ_W-1:0] = word[ADJ_W-1:0] | adj;
    for (int f = 0; f < DIM; f++) begin
      logic [BITS-1:0] a, b;
      a = word[ADJ_W + BITS*f +: BITS];
      b = feat[BITS*f +: BITS];
      r[ADJ_W + BITS*f +: BITS] = (a > b) ? a : b;
    end
    return r;
  endfunction

  // ---- P0: op register -----------------------------------------------------------------------
  logic                 v0_q;
  logic [1:0]           op0_q;
  logic [ADDR_W-1:0]    addr0_q;
  logic [ADJ_W-1:0]     adj0_q;
  logic [BITS*DIM-1:0]  feat0_q;
  logic                 v1_q, v2_q, wr_v_q, wr2_v_q, first_q;
  logic                 rd_go, close_go, reset_go, other_go, go0;

  assign s_ready_o     = !v0_q;
  assign rd_go         = v0_q && (op0_q == OP_MERGE) && !wr_v_q;
  assign close_valid_o = v0_q && (op0_q == OP_CLOSE) && !v1_q && !v2_q && !wr_v_q;
  assign close_go      = close_valid_o && close_ready_i;
  assign reset_go      = v0_q && (op0_q == OP_RESET);
  assign other_go      = v0_q && (op0_q == 2'd3);  // no such op: dropped, never a deadlock
  assign go0           = rd_go || close_go || reset_go || other_go;
  assign close_first_o = first_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      v0_q <= 1'b0;
    end else if (s_valid_i && s_ready_o) begin
      v0_q <= 1'b1;
    end else if (go0) begin
      v0_q <= 1'b0;
    end
  end

  always_ff @(posedge clk_i) begin
    if (s_valid_i && s_ready_o) begin
      op0_q   <= s_op_i;
      addr0_q <= s_addr_i;
      adj0_q  <= s_adj_i;
      feat0_q <= s_feat_i;
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i || reset_go) first_q <= 1'b1;
    else if (close_go)     first_q <= 1'b0;
  end

  // ---- P1, P2, P3 ----------------------------------------------------------------------------
  logic [ADDR_W-1:0]   addr1_q, addr2_q, wr_addr_q, wr2_addr_q;
  logic [ADJ_W-1:0]    adj1_q, adj2_q;
  logic [BITS*DIM-1:0] feat1_q, feat2_q;
  logic [DW-1:0]       rd_q, wr_data_q, wr2_data_q, base;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      v1_q    <= 1'b0;
      v2_q    <= 1'b0;
      wr_v_q  <= 1'b0;
      wr2_v_q <= 1'b0;
    end else begin
      v1_q    <= rd_go;
      v2_q    <= v1_q;
      wr_v_q  <= v2_q;
      wr2_v_q <= wr_v_q;
    end
  end

  always_comb begin
    if (wr_v_q && wr_addr_q == addr2_q)         base = wr_data_q;   // written this cycle
    else if (wr2_v_q && wr2_addr_q == addr2_q)  base = wr2_data_q;  // written last cycle
    else                                        base = rd_q;
  end

  // Datapath, no reset; each stage loads only when its valid does (clock enables: nothing is
  // recomputed or copied in idle cycles)
  always_ff @(posedge clk_i) begin
    if (rd_go) begin
      addr1_q <= addr0_q;
      adj1_q  <= adj0_q;
      feat1_q <= feat0_q;
    end
    if (v1_q) begin
      addr2_q <= addr1_q;
      adj2_q  <= adj1_q;
      feat2_q <= feat1_q;
      rd_q    <= mem_rdata_i;
    end
    if (v2_q) begin
      wr_addr_q <= addr2_q;
      wr_data_q <= merge(base, adj2_q, feat2_q);
    end
    if (wr_v_q) begin
      wr2_addr_q <= wr_addr_q;
      wr2_data_q <= wr_data_q;
    end
  end

  assign mem_rd_o    = rd_go;
  assign mem_we_o    = wr_v_q;
  assign mem_addr_o  = wr_v_q ? wr_addr_q : addr0_q;
  assign mem_wdata_o = wr_data_q;

endmodule

`resetall
