// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: pool1_channel of conv1; test: tb/cocotb/test_u_maxpool.py (half_*).
//
// u_event_half: the event-driven half of EFGCN (paper "Graph generation", "Asynchronous
// convolution", pool1), from the 64-bit input beats to the producer port of FM1: the chain
// golden/stream.py: normalise_beats -> graph.py: edge_slots -> layers.py: conv1 ->
// pool1_channel, checked as a whole by test_u_maxpool.py::test_event_half.
//
//   s_axis (64-bit beats: EVENT / ADVANCE / RESET, contracts §2)
//     -> u_generate_graph  normalise, input FIFO, neighbourhood matrix, CLOSE/RESET tokens
//     -> u_async_conv      conv1, event by event (N_UNITS matrix units)
//     -> u_maxpool         pool1 4x4x4, read-modify-write into FM1 (block being written)
//     -> mem_* / close_*   FM1 producer port and channel close (feature_mem)
//
// Back-pressure: close_ready_i low (FM1 not free: conv2 late) holds pool1, then conv1,
// the graph generator's FIFOs and finally s_axis_tready; nothing is dropped. A context
// RESET is handled here (flush to the end of the output period, NM clear) and leaves only
// as close_first_o of the next channel. busy_o: a token between the blocks or a close
// waiting (efgcn_top's idle detector); cnt_*_o: u_generate_graph's counters.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_event_half
  import efgcn_cfg_pkg::*;
#(
  parameter int N_UNITS = (N_SLOTS + II) / II       // conv1 matrix units (u_async_conv)
) (
  input  wire logic                     clk_i,
  input  wire logic                     rst_i,

  // input beats (AXI-Stream names, as cocotbext-axi and the IP wrapper bind them)
  input  wire logic [63:0]              s_axis_tdata,
  input  wire logic                     s_axis_tvalid,
  output logic                          s_axis_tready,

  // FM1 producer port (block being written) and channel close
  output logic [2*(BETA_W-2)-1:0]       mem_addr_o,
  output logic                          mem_rd_o,
  input  wire logic [18+BITS1*DIM1-1:0] mem_rdata_i,
  output logic                          mem_we_o,
  output logic [18+BITS1*DIM1-1:0]      mem_wdata_o,
  output logic                          close_valid_o,
  input  wire logic                     close_ready_i,
  output logic                          close_first_o,

  // status
  output logic                          busy_o,
  output logic [31:0]                   cnt_events_o,
  output logic [31:0]                   cnt_refused_malformed_o,
  output logic [31:0]                   cnt_refused_sensor_o,
  output logic [31:0]                   cnt_refused_backwards_o,
  output logic [31:0]                   cnt_closes_o,
  output logic [31:0]                   cnt_resets_o
);

  // graph generator -> conv1 tokens
  logic                  g_valid, g_ready, g_p;
  logic [1:0]            g_kind;
  logic [BETA_W-1:0]     g_x, g_y;
  logic [TICK_BITS-1:0]  g_tick;
  logic [4*N_SLOTS-1:0]  g_slots;

  u_generate_graph u_gg (
    .clk_i                   (clk_i),
    .rst_i                   (rst_i),
    .s_axis_tdata            (s_axis_tdata),
    .s_axis_tvalid           (s_axis_tvalid),
    .s_axis_tready           (s_axis_tready),
    .m_tok_valid_o           (g_valid),
    .m_tok_ready_i           (g_ready),
    .m_tok_kind_o            (g_kind),
    .m_tok_x_o               (g_x),
    .m_tok_y_o               (g_y),
    .m_tok_tick_o            (g_tick),
    .m_tok_p_o               (g_p),
    .m_tok_slots_o           (g_slots),
    .cnt_events_o            (cnt_events_o),
    .cnt_refused_malformed_o (cnt_refused_malformed_o),
    .cnt_refused_sensor_o    (cnt_refused_sensor_o),
    .cnt_refused_backwards_o (cnt_refused_backwards_o),
    .cnt_closes_o            (cnt_closes_o),
    .cnt_resets_o            (cnt_resets_o)
  );

  // conv1 -> pool1 tokens (with the conv1 features)
  logic                  c_valid, c_ready, c_p;
  logic [1:0]            c_kind;
  logic [BETA_W-1:0]     c_x, c_y;
  logic [TICK_BITS-1:0]  c_tick;
  logic [4*N_SLOTS-1:0]  c_slots;
  logic [BITS1*DIM1-1:0] c_feat;

  u_async_conv #(
    .N_UNITS (N_UNITS)
  ) u_conv1 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .s_tok_valid_i (g_valid),
    .s_tok_ready_o (g_ready),
    .s_tok_kind_i  (g_kind),
    .s_tok_x_i     (g_x),
    .s_tok_y_i     (g_y),
    .s_tok_tick_i  (g_tick),
    .s_tok_p_i     (g_p),
    .s_tok_slots_i (g_slots),
    .m_tok_valid_o (c_valid),
    .m_tok_ready_i (c_ready),
    .m_tok_kind_o  (c_kind),
    .m_tok_x_o     (c_x),
    .m_tok_y_o     (c_y),
    .m_tok_tick_o  (c_tick),
    .m_tok_p_o     (c_p),
    .m_tok_slots_o (c_slots),
    .m_tok_feat_o  (c_feat)
  );

  u_maxpool u_pool1 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .s_tok_valid_i (c_valid),
    .s_tok_ready_o (c_ready),
    .s_tok_kind_i  (c_kind),
    .s_tok_x_i     (c_x),
    .s_tok_y_i     (c_y),
    .s_tok_tick_i  (c_tick),
    .s_tok_p_i     (c_p),
    .s_tok_slots_i (c_slots),
    .s_tok_feat_i  (c_feat),
    .mem_addr_o    (mem_addr_o),
    .mem_rd_o      (mem_rd_o),
    .mem_rdata_i   (mem_rdata_i),
    .mem_we_o      (mem_we_o),
    .mem_wdata_o   (mem_wdata_o),
    .close_valid_o (close_valid_o),
    .close_ready_i (close_ready_i),
    .close_first_o (close_first_o)
  );

  assign busy_o = g_valid || c_valid || close_valid_o;

endmodule

`resetall
