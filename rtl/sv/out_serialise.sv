// SPDX-License-Identifier: MIT
//
// Golden: golden/packing.py: grid_to_beats(output_grid); test: tb/cocotb/test_out_serialise.py.
//
// Output serialiser (docs/contracts.md §9): every complete output grid in the final feature
// memory (FM5: 16 cells, cell v = 4*gy + gx, word = DIM codes of BITS bits) leaves as one
// AXI-Stream burst of 2*DIM beats of 64 bits, tlast on the last. Byte i = v*DIM + f
// (feature f of cell v) is beat i / 8, bits [8*(i % 8) +: 8]; its value is
// max(stored code, ZP) (the final pool leaves empty cells at 0; they read ZP5), zero-extended
// from BITS to 8 bits.
//
// Flow: for each beat the cell is read from the memory (1 cycle) and the 8 bytes are pushed
// into an output FIFO (efgcn_fifo); a read is issued only when the FIFO has room for it and
// the one in flight, so back-pressure on m_axis_tready_i is exact and tdata/tvalid/tlast
// come from one FIFO word (aligned; none of the reference design's valid/data skew). With
// tready high a burst streams at one beat per cycle. ch_done_o pulses once every read of the
// grid is done (the memory may then clear its oldest block); the FIFO drains on its own.
// Silence: an empty grid (FM5 block never written, so it is not cleared either) leaves like
// any other, as 2*DIM beats of ZP: 2*DIM issue cycles plus the drain and the FM5 hand-off
// (a few cycles) per grid with tready high (one grid per TW/4 is the output contract),
// nothing more per empty input channel.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module out_serialise #(
  parameter int DIM  = 8,                // features per cell, a multiple of 8
  parameter int BITS = 8,
  parameter int ZP   = 0                 // zero point of conv5
) (
  input  wire logic                  clk_i,
  input  wire logic                  rst_i,

  // final feature memory, consumer side
  input  wire logic                  ch_valid_i,
  output logic                       ch_done_o,
  output logic                       rd_o,
  output logic      [3:0]            rd_addr_o,
  input  wire logic [BITS*DIM-1:0]   rd_data_i,

  // AXI-Stream out
  output logic      [63:0]           m_axis_tdata_o,
  output logic                       m_axis_tvalid_o,
  input  wire logic                  m_axis_tready_i,
  output logic                       m_axis_tlast_o,

  output logic      [31:0]           cnt_bursts_o
);

  localparam int CPB   = DIM / 8;                       // beats per cell
  localparam int CW    = (CPB > 1) ? $clog2(CPB) : 1;
  localparam int DEPTH = 8;
  localparam logic [CW-1:0]   CLAST = CW'(CPB - 1);
  localparam logic [BITS-1:0] ZPO   = BITS'(ZP);
  localparam logic [1:0] S_IDLE = 2'd0, S_RUN = 2'd1, S_DRAIN = 2'd2;

  initial begin
    if (DIM < 8 || DIM % 8 != 0)
      $fatal(1, "out_serialise: DIM must be a multiple of 8, got %0d (%m)", DIM);
    if (BITS < 1 || BITS > 8 || ZP < 0 || ZP >= (1 << BITS))
      $fatal(1, "out_serialise: BITS %0d / ZP %0d out of range (%m)", BITS, ZP);
  end

  logic [1:0]    state_q, state_d;
  logic [3:0]    v_q;
  logic [CW-1:0] c_q, c1_q;
  logic          v1_q, last1_q, issue, last_beat;
  logic [$clog2(DEPTH):0] count;
  logic          fifo_ready;

  assign last_beat = (v_q == 4'd15) && (c_q == CLAST);
  assign issue     = (state_q == S_RUN) && ({1'b0, count} + 5'(v1_q) < 5'(DEPTH));
  assign rd_o      = issue;
  assign rd_addr_o = v_q;
  assign ch_done_o = (state_q == S_DRAIN) && !v1_q;

  always_comb begin
    state_d = state_q;
    unique case (state_q)
      S_IDLE:  if (ch_valid_i) state_d = S_RUN;
      S_RUN:   if (issue && last_beat) state_d = S_DRAIN;
      S_DRAIN: if (!v1_q) state_d = S_IDLE;
      default: state_d = S_IDLE;
    endcase
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      state_q <= S_IDLE;
      v1_q    <= 1'b0;
    end else begin
      state_q <= state_d;
      v1_q    <= issue;
    end
  end

  always_ff @(posedge clk_i) begin
    if (state_q == S_IDLE) begin
      v_q <= '0;
      c_q <= '0;
    end else if (issue) begin
      if (c_q == CLAST) begin
        c_q <= '0;
        v_q <= v_q + 4'd1;
      end else begin
        c_q <= c_q + CW'(1);
      end
    end
  end

  always_ff @(posedge clk_i) begin
    if (issue) begin
      c1_q    <= c_q;
      last1_q <= last_beat;
    end
  end

  // the beat of the read that just returned
  logic [63:0] beat;

  always_comb begin
    for (int j = 0; j < 8; j++) begin
      logic [BITS-1:0] q;
      q = rd_data_i[BITS*(8*c1_q + j) +: BITS];
      beat[8*j +: 8] = 8'((q > ZPO) ? q : ZPO);
    end
  end

  logic [64:0] m_word;

  efgcn_fifo #(
    .WIDTH (65),
    .DEPTH (DEPTH)
  ) u_fifo (
    .clk_i     (clk_i),
    .rst_i     (rst_i),
    .s_valid_i (v1_q),
    .s_ready_o (fifo_ready),
    .s_data_i  ({last1_q, beat}),
    .m_valid_o (m_axis_tvalid_o),
    .m_ready_i (m_axis_tready_i),
    .m_data_o  (m_word),
    .count_o   (count)
  );

  assign m_axis_tdata_o = m_word[63:0];
  assign m_axis_tlast_o = m_word[64];

  logic [31:0] bursts_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) bursts_q <= '0;
    else if (m_axis_tvalid_o && m_axis_tready_i && m_axis_tlast_o) bursts_q <= bursts_q + 32'd1;
  end

  assign cnt_bursts_o = bursts_q;

  logic unused_ready;  // the credit check above guarantees room for every push
  assign unused_ready = fifo_ready;

endmodule

`resetall
