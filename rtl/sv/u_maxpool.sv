// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: pool1_channel; test: tb/cocotb/test_u_maxpool.py.
//
// pool1: 4x4x4 max pooling of the conv1 token stream into FM1 by read-modify-write
// (docs/contracts.md §6, §8). pool2 and the final pool (vertex records of a sync conv) are
// u_sync_pool.
//
// Structure: the front end turns the tokens into MERGE/CLOSE/RESET ops (cell address,
// adjacency contribution, features), and the engine u_mp_rmw does the read-modify-write on
// the memory port with forwarding, and the channel handshake.
//   EVENT (x, y, tick, slots, feat) -> MERGE at (y/4)*G1 + x/4 with the 18-bit event
//                                      adjacency (u_mp_adj1) and the conv1 features
//   CLOSE -> CLOSE (handshake after all of the channel's writes), RESET -> RESET (the next
//   closed channel is the first of its segment).
//
// Memory port (docs/rtl-interfaces.md): mem_addr_o, mem_rd_o (data on mem_rdata_i one cycle
// later), mem_we_o, mem_wdata_o = {features, adjacency[17:0]}, feature f at
// [18 + BITS1*f +: BITS1]. Reads and writes share the address, so one cycle does one of them.
// Throughput: one EVENT per 2 cycles; s_tok_ready_o is a register. A CLOSE of an empty
// channel (no write to issue) is handed to FM1 as soon as it reaches the engine's close
// stage: O(1) cycles per empty channel (FM1's close_ready_o, i.e. conv2, sets the pace).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_maxpool
  import efgcn_cfg_pkg::*;
(
  input  wire logic                    clk_i,
  input  wire logic                    rst_i,

  // token stream in (u_async_conv)
  input  wire logic                    s_tok_valid_i,
  output logic                         s_tok_ready_o,
  input  wire logic [1:0]              s_tok_kind_i,
  input  wire logic [BETA_W-1:0]       s_tok_x_i,
  input  wire logic [BETA_W-1:0]       s_tok_y_i,
  input  wire logic [TICK_BITS-1:0]    s_tok_tick_i,
  input  wire logic                    s_tok_p_i,
  input  wire logic [4*N_SLOTS-1:0]    s_tok_slots_i,
  input  wire logic [BITS1*DIM1-1:0]   s_tok_feat_i,

  // feature memory #1, block being written
  output logic [2*(BETA_W-2)-1:0]      mem_addr_o,
  output logic                         mem_rd_o,
  input  wire logic [18+BITS1*DIM1-1:0] mem_rdata_i,
  output logic                         mem_we_o,
  output logic [18+BITS1*DIM1-1:0]     mem_wdata_o,

  // channel handshake
  output logic                         close_valid_o,
  input  wire logic                    close_ready_i,
  output logic                         close_first_o
);

  localparam int ADDR_W = 2 * (BETA_W - 2);         // (y/4)*G1 + x/4, G1 = BETA/4
  localparam int ADJ_W  = 18;

  initial begin
    if (FM1_WIDTH != ADJ_W + BITS1 * DIM1 || FM1_DEPTH != (1 << ADDR_W))
      $fatal(1, "u_maxpool: FM1 %0d x %0d does not match %0d x %0d (%m)", FM1_DEPTH,
             FM1_WIDTH, 1 << ADDR_W, ADJ_W + BITS1 * DIM1);
  end

  // ---- pool1 front end -----------------------------------------------------------------------
  logic [ADJ_W-1:0]  ev_adj;
  logic [ADDR_W-1:0] ev_addr;

  assign ev_addr = {s_tok_y_i[BETA_W-1:2], s_tok_x_i[BETA_W-1:2]};

  u_mp_adj1 u_adj (
    .x_lo_i    (s_tok_x_i[1:0]),
    .y_lo_i    (s_tok_y_i[1:0]),
    .tick_lo_i (s_tok_tick_i[1:0]),
    .slots_i   (s_tok_slots_i),
    .adj_o     (ev_adj)
  );

  // Token kinds (0 EVENT, 1 CLOSE, 2 RESET) are the engine's op codes (MERGE, CLOSE, RESET).
  u_mp_rmw #(
    .ADDR_W (ADDR_W),
    .ADJ_W  (ADJ_W),
    .BITS   (BITS1),
    .DIM    (DIM1)
  ) u_rmw (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .s_valid_i     (s_tok_valid_i),
    .s_ready_o     (s_tok_ready_o),
    .s_op_i        (s_tok_kind_i),
    .s_addr_i      (ev_addr),
    .s_adj_i       (ev_adj),
    .s_feat_i      (s_tok_feat_i),
    .mem_addr_o    (mem_addr_o),
    .mem_rd_o      (mem_rd_o),
    .mem_rdata_i   (mem_rdata_i),
    .mem_we_o      (mem_we_o),
    .mem_wdata_o   (mem_wdata_o),
    .close_valid_o (close_valid_o),
    .close_ready_i (close_ready_i),
    .close_first_o (close_first_o)
  );

  logic unused_tok;  // polarity and the upper tick bits do not matter to pool1
  assign unused_tok = ^{s_tok_p_i, s_tok_tick_i};

endmodule

`resetall
