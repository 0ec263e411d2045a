// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: sync_conv (one neuron's sum); test: tb/cocotb/test_u_sync_conv.py.
//
// The two vector multipliers of one u_sync_conv lane: the messages A and B of a neighbour
// share the weights, so acc_o = bias + sum_j w[j] * x[j] and acc2_o = bias + sum_j w[j] * x2[j]
// over K terms, every w and x a 9-bit two's-complement code (docs/contracts.md §5:
// |w| <= 255, |x| <= 255).
//
// PACK = 1 (AMD WP486 INT8 packing): both products of a term come from one 9 x 27 signed
// multiplication, w[j] * (x[j] * 2^18 + x2[j]) = P, one DSP48E2 (27 x 18) instead of two:
//   w*x2 = P[17:0] as signed (|w*x2| <= 2^16 < 2^17), w*x = P[35:18] + P[17]
// (P[35:18] = floor(P / 2^18) = w*x - 1 exactly when w*x2 < 0). The P[17] corrections are
// added in the partial sums. The packed operand {x - sign(x2), x2 sign-extended to 18 bits}
// is a 9-bit decrement (WP486 forms it in the DSP pre-adder). PACK = 0: two multiplications
// per term. Both are exact; the results are the same bit for bit.
// The roles may swap (u_sync_conv PAIR): w_i one input, x_i / x2_i two neurons' weights;
// the products are formed the same way, and BIAS2 = 1 gives acc2_o its own bias b2_i.
//
// Two register stages, both enabled by en_i (the caller's pipeline enable):
//   stage a: partial sums of groups of 4 products (20 bits each) and the bias, registered
//   stage b: bias + all partials -> acc_o, acc2_o (ACC_W bits, wide enough by
//            efgcn.config.acc_bits)
// The results are valid 2 enabled cycles after w_i/x_i/x2_i/b_i. No reset (pure datapath).
// en_i is a clock enable: the caller drives it only in cycles with work for either stage
// (u_sync_conv: an item with a present message), so the registers hold otherwise. Each
// stage's arithmetic is written inside its enabled register (a function per group of 4
// terms, a loop over the partials): the same logic for synthesis, and Verilator evaluates
// it only in cycles that load it (b-128-100ms at paper event rates: +15 % simulated cycles/s).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_sc_mac #(
  parameter int K     = 11,              // terms
  parameter int ACC_W = 33,              // signed accumulator width
  parameter bit PACK  = 1'b1,            // 1: one 9 x 27 multiplication per term (see above)
  parameter bit BIAS2 = 1'b0             // 1: acc2_o adds b2_i (else b_i, b2_i unused)
) (
  input  wire logic                    clk_i,
  input  wire logic                    en_i,
  input  wire logic [9*K-1:0]          w_i,    // w[j] at [9j +: 9]
  input  wire logic [9*K-1:0]          x_i,    // x[j] at [9j +: 9]  (message A)
  input  wire logic [9*K-1:0]          x2_i,   // x2[j] at [9j +: 9] (message B)
  input  wire logic [31:0]             b_i,    // bias, two's complement
  input  wire logic [31:0]             b2_i,   // BIAS2: acc2_o's bias
  output logic signed [ACC_W-1:0]      acc_o,
  output logic signed [ACC_W-1:0]      acc2_o
);

  localparam int NP = (K + 3) / 4;       // partial sums
  localparam int PW = 20;                // 4 x (9 x 9 signed) products (+ 4 corrections)

  initial begin
    if (K < 1) $fatal(1, "u_sc_mac: K must be >= 1, got %0d (%m)", K);
    if (ACC_W < 33) $fatal(1, "u_sc_mac: ACC_W must be >= 33, got %0d (%m)", ACC_W);
  end

  // One group of 4 terms (t = 0..3 is term 4*p + t; terms t >= n are absent): the partial
  // sums {message B, message A}. |sum| <= 4 * 2^16 + 4 < 2^19: exact in PW bits.
  function automatic logic [2*PW-1:0] group_sums(input logic [35:0] w4, input logic [35:0] x4,
                                                  input logic [35:0] y4, input int n);
    logic signed [PW-1:0] sa, sb;
    logic signed [8:0]    w, x, y;
    logic signed [26:0]   a;
    logic signed [35:0]   pr;
    sa = '0;
    sb = '0;
    for (int t = 0; t < 4; t++) begin
      w = w4[9*t +: 9];
      x = x4[9*t +: 9];
      y = y4[9*t +: 9];
      if (t >= n) begin
        // absent term: adds nothing
      end else if (PACK) begin
        // x * 2^18 + y = {x - (y < 0), y sign-extended to 18 bits}
        a  = {x - 9'(y[8]), {9{y[8]}}, y};
        pr = 36'(w) * 36'(a);
        sa = sa + PW'($signed(pr[35:18])) + PW'(pr[17]);
        sb = sb + PW'($signed(pr[17:0]));
      end else begin
        sa = sa + PW'(w) * PW'(x);
        sb = sb + PW'(w) * PW'(y);
      end
    end
    return {sb, sa};
  endfunction

  // bias + partials (one adder chain per result; synthesis balances it)
  function automatic logic signed [ACC_W-1:0] total(input logic [31:0] bias,
                                                    input logic [PW*NP-1:0] parts);
    logic signed [ACC_W-1:0] s;
    s = ACC_W'($signed(bias));
    for (int p = 0; p < NP; p++) s = s + ACC_W'($signed(parts[PW*p +: PW]));
    return s;
  endfunction

  logic [PW*NP-1:0] part_q, part2_q;
  logic [31:0]      bias_q;

  // stage a
  for (genvar p = 0; p < NP; p++) begin : g_part
    localparam int N = (K - 4 * p < 4) ? K - 4 * p : 4;     // terms in this group
    logic [35:0] w4, x4, y4;                                // zero-padded past term K-1
    assign w4 = 36'(w_i[9*K-1 : 36*p]);
    assign x4 = 36'(x_i[9*K-1 : 36*p]);
    assign y4 = 36'(x2_i[9*K-1 : 36*p]);
    always_ff @(posedge clk_i) begin
      if (en_i) {part2_q[PW*p +: PW], part_q[PW*p +: PW]} <= group_sums(w4, x4, y4, N);
    end
  end

  always_ff @(posedge clk_i) begin
    if (en_i) bias_q <= b_i;
  end

  logic [31:0] bias2_q;
  if (BIAS2) begin : g_bias2
    always_ff @(posedge clk_i) begin
      if (en_i) bias2_q <= b2_i;
    end
  end else begin : g_bias1
    assign bias2_q = bias_q;
    logic unused_b2;
    assign unused_b2 = ^b2_i;
  end

  // stage b
  always_ff @(posedge clk_i) begin
    if (en_i) begin
      acc_o  <= total(bias_q, part_q);
      acc2_o <= total(bias2_q, part2_q);
    end
  end

endmodule

`resetall
