// SPDX-License-Identifier: MIT
//
// Golden: golden/quant.py: requantise; test: tb/cocotb/test_efgcn_requant.py.
//
// Requantisation of one signed accumulator to a b-bit unsigned code (docs/contracts.md §5):
//
//   q = clamp(((acc * MULT + 2^(SHIFT-1)) >>> SHIFT) + ZP, 0, 2^BITS - 1)
//
// with >>> the arithmetic (floor) shift and a saturating clamp (no mod-2^b wrap, unlike the
// authors' design). Every intermediate is kept at its exact width, so the result is
// bit-exact for any accumulator value, not only for bounded ones: the product needs
// ACC_W + 31 bits (M < 2^31), and the rounding is done without a carry out of that width,
//   (p + 2^(S-1)) >>> S = (h >>> 1) + h[0],  h = p >>> (S-1),
// so ACC_W = 33 stays within 64 bits (Verilator then simulates it in native words, not in
// multi-word arithmetic: the whole core ran ~2x faster).
//
// Pipeline: two register stages, both enabled by en_i (a clock enable, for stall-able
// callers): stage 1 = the product acc_i * MULT, stage 2 = rounding, shift, zero point and
// clamp. q_o is valid LATENCY = 2 enabled cycles after acc_i. No reset: pure datapath (the
// caller pipelines its own valid bits, and may hold en_i low in cycles without work).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_requant #(
  parameter int     ACC_W = 33,          // signed accumulator width
  parameter longint MULT  = 64'd1,       // multiplier M, 0 <= M < 2^31
  parameter int     SHIFT = 32,          // S, 1..62
  parameter int     ZP    = 0,           // output zero point, 0 <= ZP < 2^BITS
  parameter int     BITS  = 8            // output code width, 1..16
) (
  input  wire logic                    clk_i,
  input  wire logic                    en_i,
  input  wire logic signed [ACC_W-1:0] acc_i,
  output logic         [BITS-1:0]      q_o
);

  // exact product width: |acc * M| <= 2^(ACC_W-1) * (2^31 - 1) < 2^(ACC_W+30)
  localparam int PW = ACC_W + 31;
  localparam logic signed [31:0] MULT_S = 32'(MULT);
  // |h >>> 1| + 1 + ZP < 2^(PW-1) (PW >= 33, ZP < 2^16): no intermediate overflows PW bits
  localparam logic signed [PW-1:0] ZP_S = PW'(ZP);
  localparam logic signed [PW-1:0] QMAX = (PW'(1) <<< BITS) - PW'(1);

  initial begin
    if (ACC_W < 2 || ACC_W > 96)
      $fatal(1, "efgcn_requant: ACC_W must be in 2..96, got %0d (instance %m)", ACC_W);
    if (MULT < 0 || MULT >= 64'sd2147483648)
      $fatal(1, "efgcn_requant: MULT must be in [0, 2^31), got %0d (instance %m)", MULT);
    if (SHIFT < 1 || SHIFT > 62)
      $fatal(1, "efgcn_requant: SHIFT must be in 1..62, got %0d (instance %m)", SHIFT);
    if (BITS < 1 || BITS > 16)
      $fatal(1, "efgcn_requant: BITS must be in 1..16, got %0d (instance %m)", BITS);
    if (ZP < 0 || ZP >= (1 << BITS))
      $fatal(1, "efgcn_requant: ZP %0d outside %0d-bit codes (instance %m)", ZP, BITS);
  end

  logic signed [PW-1:0]   prod_q;
  logic        [BITS-1:0] q_q;

  // stage 2's arithmetic, evaluated inside its enabled register (Verilator then computes it
  // only in cycles that load it; the same logic for synthesis)
  function automatic logic [BITS-1:0] requant(input logic signed [PW-1:0] p);
    logic signed [PW-1:0] half, rounded, biased;
    half    = p >>> (SHIFT - 1);          // floor(p / 2^(S-1)); S-1 >= PW gives the sign
    rounded = (half >>> 1) + $signed(PW'(half[0]));  // floor(p / 2^S) + bit S-1 of p
    biased  = rounded + ZP_S;
    if (biased < 0)          return '0;
    else if (biased > QMAX)  return '1;
    else                     return biased[BITS-1:0];
  endfunction

  always_ff @(posedge clk_i) begin
    if (en_i) begin
      prod_q <= PW'(acc_i) * PW'(MULT_S);  // both signed: sign-extended to PW, exact
      q_q    <= requant(prod_q);
    end
  end

  assign q_o = q_q;

endmodule

`resetall
