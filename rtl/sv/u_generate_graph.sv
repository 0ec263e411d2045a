// SPDX-License-Identifier: MIT
//
// Golden: golden/graph.py: edge_slots(normalise_beats); test: tb/cocotb/test_u_generate_graph.py.
//
// u_generate_graph: the event-driven front of EFGCN (paper "Graph generation"; behaviour:
// docs/contracts.md §2-§4; token stream and counters: docs/rtl-interfaces.md).
//
//   s_axis (64-bit input beats)
//     -> u_gg_normalise  decode, refusals (counted), extended time, tick, CLOSE tokens
//     -> efgcn_fifo      the input FIFO, FIFO_DEPTH tokens {kind, x, y, tick, p}, in order
//     -> u_gg_edges      neighbourhood matrix, 29 slot records per EVENT at II cycles/event,
//                        RESET clear; output FIFO honouring m_tok_ready_i
//     -> m_tok_*         EVENT / CLOSE / RESET tokens, in the order of the golden
//                        efgcn.golden.stream.normalise_beats(...).tokens
//
// Back-pressure all the way: m_tok_ready_i low fills the output FIFO, then the input FIFO,
// then s_axis_tready goes low (FIFO full => not ready); nothing is dropped anywhere. CLOSE
// bursts (a big time jump) and the NM clear after a RESET back-pressure the input the same way.
//
// Status counters (32 bit): cnt_events_o = accepted EVENT beats, cnt_refused_* per reason
// (counted when the beat is consumed), cnt_closes_o / cnt_resets_o = CLOSE / RESET tokens that
// left on m_tok_* (handshakes).
//
// Latency (idle core, m_tok_ready_i high): input handshake -> m_tok_valid_o of its EVENT token
// is // 3 (IN, S2, S3) + 2 (input FIFO) + 1 + II (issue) + 1 (evaluate) + 2 (output FIFO) cycles.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_generate_graph
  import efgcn_cfg_pkg::*;
(
  input  wire logic                   clk_i,
  input  wire logic                   rst_i,

  input  wire logic [63:0]            s_axis_tdata,
  input  wire logic                   s_axis_tvalid,
  output logic                        s_axis_tready,

  output logic                        m_tok_valid_o,
  input  wire logic                   m_tok_ready_i,
  output logic [1:0]                  m_tok_kind_o,  // 0 EVENT, 1 CLOSE, 2 RESET
  output logic [BETA_W-1:0]           m_tok_x_o,
  output logic [BETA_W-1:0]           m_tok_y_o,
  output logic [TICK_BITS-1:0]        m_tok_tick_o,
  output logic                        m_tok_p_o,
  output logic [4*N_SLOTS-1:0]        m_tok_slots_o, // slot s at [4s+3:4s]: {pol, dt, conn}

  output logic [31:0]                 cnt_events_o,
  output logic [31:0]                 cnt_refused_malformed_o,
  output logic [31:0]                 cnt_refused_sensor_o,
  output logic [31:0]                 cnt_refused_backwards_o,
  output logic [31:0]                 cnt_closes_o,
  output logic [31:0]                 cnt_resets_o
);

  localparam int BW   = BETA_W;
  localparam int TB   = TICK_BITS;
  localparam int TOKW = 2 + 2 * BW + TB + 1;     // input FIFO word {kind, x, y, tick, p}
  localparam logic [1:0] TOK_CLOSE = 2'd1, TOK_RESET = 2'd2;

  // ---- normalisation -> input FIFO ---------------------------------------------------------
  logic            n_valid, n_ready, n_p;
  logic [1:0]      n_kind;
  logic [BW-1:0]   n_x, n_y;
  logic [TB-1:0]   n_tick;

  u_gg_normalise u_norm (
    .clk_i                   (clk_i),
    .rst_i                   (rst_i),
    .s_axis_tdata            (s_axis_tdata),
    .s_axis_tvalid           (s_axis_tvalid),
    .s_axis_tready           (s_axis_tready),
    .tok_valid_o             (n_valid),
    .tok_ready_i             (n_ready),
    .tok_kind_o              (n_kind),
    .tok_x_o                 (n_x),
    .tok_y_o                 (n_y),
    .tok_tick_o              (n_tick),
    .tok_p_o                 (n_p),
    .cnt_events_o            (cnt_events_o),
    .cnt_refused_malformed_o (cnt_refused_malformed_o),
    .cnt_refused_sensor_o    (cnt_refused_sensor_o),
    .cnt_refused_backwards_o (cnt_refused_backwards_o)
  );

  logic            f_valid, f_ready;
  logic [TOKW-1:0] f_data;
  logic [$clog2(FIFO_DEPTH):0] f_count;

  efgcn_fifo #(.WIDTH(TOKW), .DEPTH(FIFO_DEPTH)) u_in_fifo (
    .clk_i     (clk_i),
    .rst_i     (rst_i),
    .s_valid_i (n_valid),
    .s_ready_o (n_ready),                          // full => not ready
    .s_data_i  ({n_kind, n_x, n_y, n_tick, n_p}),
    .m_valid_o (f_valid),
    .m_ready_i (f_ready),
    .m_data_o  (f_data),
    .count_o   (f_count)
  );

  // ---- edge generation -------------------------------------------------------------------
  logic clearing;

  u_gg_edges u_edges (
    .clk_i       (clk_i),
    .rst_i       (rst_i),
    .in_valid_i  (f_valid),
    .in_ready_o  (f_ready),
    .in_kind_i   (f_data[TOKW-1 -: 2]),
    .in_x_i      (f_data[TB+2*BW -: BW]),
    .in_y_i      (f_data[TB+BW -: BW]),
    .in_tick_i   (f_data[TB:1]),
    .in_p_i      (f_data[0]),
    .tok_valid_o (m_tok_valid_o),
    .tok_ready_i (m_tok_ready_i),
    .tok_kind_o  (m_tok_kind_o),
    .tok_x_o     (m_tok_x_o),
    .tok_y_o     (m_tok_y_o),
    .tok_tick_o  (m_tok_tick_o),
    .tok_p_o     (m_tok_p_o),
    .tok_slots_o (m_tok_slots_o),
    .clearing_o  (clearing)
  );

  // ---- token counters ----------------------------------------------------------------------
  logic [31:0] cnt_closes_q, cnt_resets_q;
  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      cnt_closes_q <= '0;
      cnt_resets_q <= '0;
    end else if (m_tok_valid_o && m_tok_ready_i) begin
      if (m_tok_kind_o == TOK_CLOSE) cnt_closes_q <= cnt_closes_q + 32'd1;
      if (m_tok_kind_o == TOK_RESET) cnt_resets_q <= cnt_resets_q + 32'd1;
    end
  end
  assign cnt_closes_o = cnt_closes_q;
  assign cnt_resets_o = cnt_resets_q;

  logic unused_ok;
  assign unused_ok = ^{f_count, clearing};

endmodule

`resetall
