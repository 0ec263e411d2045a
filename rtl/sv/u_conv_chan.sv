// SPDX-License-Identifier: MIT
//
// Golden: none (control of u_sync_conv / u_proj_conv); test: tb/cocotb/test_u_sync_conv.py.
//
// The channel handshakes of a synchronous conv (docs/rtl-interfaces.md), shared by
// u_sync_conv and u_proj_conv:
//   IDLE  -> in_valid_i: SWEEP, or for an empty input channel (in_empty_i) DRAIN at once
//   SWEEP -> end_i (the sweep issued its last item): DRAIN
//   DRAIN -> pipe_empty_i: in_done_o for one cycle, then CLOSE
//   CLOSE -> close_valid_o until close_ready_i: IDLE
// first_o / empty_o are the channel's first flag and "empty" (sampled in IDLE). busy_o is
// every state but IDLE; open_o (row overlap: the output channel is being built) the same
// except for an empty channel.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_conv_chan (
  input  wire logic clk_i,
  input  wire logic rst_i,
  input  wire logic in_valid_i,
  input  wire logic in_first_i,
  input  wire logic in_empty_i,
  input  wire logic end_i,
  input  wire logic pipe_empty_i,
  input  wire logic close_ready_i,
  output logic      idle_o,
  output logic      sweep_o,
  output logic      first_o,
  output logic      empty_o,
  output logic      in_done_o,
  output logic      close_valid_o,
  output logic      busy_o,
  output logic      open_o
);

  localparam logic [1:0] S_IDLE = 2'd0, S_SWEEP = 2'd1, S_DRAIN = 2'd2, S_CLOSE = 2'd3;

  logic [1:0] state_q, state_d;
  logic       first_q, empty_q;

  always_comb begin
    state_d = state_q;
    unique case (state_q)
      S_IDLE:  if (in_valid_i) state_d = in_empty_i ? S_DRAIN : S_SWEEP;
      S_SWEEP: if (end_i) state_d = S_DRAIN;
      S_DRAIN: if (pipe_empty_i) state_d = S_CLOSE;
      default: if (close_ready_i) state_d = S_IDLE;
    endcase
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) state_q <= S_IDLE;
    else       state_q <= state_d;
  end

  always_ff @(posedge clk_i) begin
    if (state_q == S_IDLE) begin
      first_q <= in_first_i;
      empty_q <= in_valid_i && in_empty_i;
    end
  end

  assign idle_o        = (state_q == S_IDLE);
  assign sweep_o       = (state_q == S_SWEEP);
  assign first_o       = first_q;
  assign empty_o       = empty_q;
  assign in_done_o     = (state_q == S_DRAIN) && pipe_empty_i;
  assign close_valid_o = (state_q == S_CLOSE);
  assign busy_o        = (state_q != S_IDLE);
  assign open_o        = (state_q != S_IDLE) && !empty_q;

endmodule

`resetall
