// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: conv1 (one unit's share); test: tb/cocotb/test_u_async_conv.py.
//
// One conv1 matrix unit of u_async_conv: a message vector in[0..K-1] (K = IN_DIM1 + 3 = 4
// signed codes: polarity, dx, dy, -dt) times the conv1 weights, plus bias, requantised:
//
//   acc[o] = CONV1_B[o] + sum_j CONV1_W[o][j] * in[j]      (signed, ACC_W1 bits, exact)
//   q[o]   = efgcn_requant(acc[o])                          (MULT1, SHIFT1, ZP1, BITS1)
//
// The weights are elaboration-time constants (efgcn_params_pkg), so every product is a
// constant multiplication (LUT logic, as the paper's conv1). Message codes are 10-bit signed
// (|code| <= 255 after the sign of dx/dy/dt is applied).
//
// Pipeline: stage 1 = acc register, stages 2-3 = efgcn_requant. q_o belongs to the in_i of
// LATENCY = 3 cycles earlier. Free running (no enable, no reset): the caller carries valid.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_ac_unit
  import efgcn_cfg_pkg::*;
  import efgcn_params_pkg::*;
#(
  parameter int IN_W = 10                           // signed width of one message code
) (
  input  wire logic                   clk_i,
  input  wire logic [(IN_DIM1+3)*IN_W-1:0] in_i,    // code j at [IN_W*j +: IN_W], signed
  output logic      [BITS1*DIM1-1:0]  q_o           // feature o at [BITS1*o +: BITS1]
);

  localparam int K = IN_DIM1 + 3;                   // message length (conv1: 1 + 3)
  localparam int WB = 9;                            // signed weight field in CONV1_W
  // Accumulator bound: |bias| <= 2^31 and K terms |w * in| <= 255 * 255 (contracts §5).
  localparam longint ACC_BOUND = 64'sd2147483648 + 64'(K) * 64'sd65025;
  localparam int ACC_NEED = $clog2(ACC_BOUND + 64'sd1) + 1;  // bit length + sign
  localparam int ACC_W = ACC_W1;

  initial begin
    if (ACC_W < ACC_NEED)
      $fatal(1, "u_ac_unit: ACC_W1 = %0d < %0d bits needed by the conv1 bounds (%m)",
             ACC_W, ACC_NEED);
    if (IN_W < 10)
      $fatal(1, "u_ac_unit: IN_W must be >= 10 to hold +-255 codes, got %0d (%m)", IN_W);
  end

  function automatic logic signed [ACC_W-1:0] weight(input int o, input int j);
    logic signed [WB-1:0] w;
    w = CONV1_W[WB*(o*K + j) +: WB];
    return ACC_W'(w);
  endfunction

  function automatic logic signed [ACC_W-1:0] bias(input int o);
    logic signed [31:0] b;
    b = CONV1_B[32*o +: 32];
    return ACC_W'(b);
  endfunction

  logic signed [ACC_W-1:0] acc_d [DIM1];
  logic signed [ACC_W-1:0] acc_q [DIM1];

  always_comb begin
    for (int o = 0; o < DIM1; o++) begin
      acc_d[o] = bias(o);
      for (int j = 0; j < K; j++) begin
        acc_d[o] = acc_d[o] + weight(o, j) * ACC_W'($signed(in_i[IN_W*j +: IN_W]));
      end
    end
  end

  always_ff @(posedge clk_i) begin
    for (int o = 0; o < DIM1; o++) acc_q[o] <= acc_d[o];
  end

  for (genvar o = 0; o < DIM1; o++) begin : g_rq
    efgcn_requant #(
      .ACC_W (ACC_W),
      .MULT  (MULT1),
      .SHIFT (SHIFT1),
      .ZP    (ZP1),
      .BITS  (BITS1)
    ) u_rq (
      .clk_i (clk_i),
      .en_i  (1'b1),
      .acc_i (acc_q[o]),
      .q_o   (q_o[BITS1*o +: BITS1])
    );
  end

endmodule

`resetall
