// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: conv1 (one unit's share); test: tb/cocotb/test_u_async_conv.py.
//
// One conv1 matrix unit of u_async_conv: the accumulators of one message, for every output
// neuron o (contracts §5; the message vector is [pol_code(p), pos(dx), pos(dy), -DTC1[dt]],
// the self loop's is [pol_code(p), 0, 0, 0]):
//
//   acc[o] = CONV1_B[o] + sum_j CONV1_W[o][j] * in[j]      (signed, ACC_W1 bits, exact)
//
// The unit handles messages m = UNIT*STEPS + k (k = k_i, the step): slot m's offset (dx, dy)
// is a constant of (UNIT, k), and m = N_SLOTS is the self loop. So no product depends on more
// than a few bits, and the sum is two table lookups and one addition, no multiplier:
//   acc[o] = TB[o][self, p, dt] + TPOS[o][m]
//   TPOS[o][m]        = W[o][1]*pos(dx_m) + W[o][2]*pos(dy_m)         (0 for the self loop)
//   TB[o][0, p, dt]   = B[o] + W[o][0]*pol_code(p) - W[o][3]*DTC1[dt]
//   TB[o][1, p, -]    = B[o] + W[o][0]*pol_code(p)                      (self loop)
// Both tables are constants of efgcn_params_pkg (efgcn.hwgen.conv1_term_tables computes them
// from the quantised parameters; the golden model sums the products itself); the integer sum
// is re-associated, which is exact.
// (The paper's conv1 computes the products with 64 DSP48E2; these tables need none.)
//
// Pipeline: acc_o is registered, valid 1 cycle after k_i/p_i/dt_i (LATENCY = 1), loaded only
// when en_i is high (a clock enable: the caller raises it for a valid message; acc_o holds
// otherwise). No reset: pure datapath (the caller carries valid).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_ac_unit
  import efgcn_cfg_pkg::*;
  import efgcn_params_pkg::*;
#(
  parameter int UNIT   = 0,                         // this unit's index in u_async_conv
  parameter int STEPS  = 15,                        // messages per unit
  parameter int STEP_W = 4                          // width of k_i
) (
  input  wire logic                    clk_i,
  input  wire logic                    en_i,
  input  wire logic [STEP_W-1:0]       k_i,         // step: message UNIT*STEPS + k_i
  input  wire logic                    p_i,         // polarity of the message's event
  input  wire logic [1:0]              dt_i,        // slot record dt (ignored for the self loop)
  output logic      [ACC_W1*DIM1-1:0]  acc_o        // neuron o at [ACC_W1*o +: ACC_W1], signed
);

  localparam int K     = IN_DIM1 + 3;               // message length (conv1: 1 + 3)
  localparam int ACC_W = ACC_W1;
  localparam int TW    = CONV1_TPOS_W;              // signed width of a TPOS entry
  // Accumulator bound: |bias| <= 2^31 and K terms |w * in| <= 255 * 255 (contracts §5).
  localparam longint ACC_BOUND = 64'sd2147483648 + 64'(K) * 64'sd65025;
  localparam int ACC_NEED = $clog2(ACC_BOUND + 64'sd1) + 1;  // bit length + sign

  initial begin
    if (ACC_W < ACC_NEED)
      $fatal(1, "u_ac_unit: ACC_W1 = %0d < %0d bits needed by the conv1 bounds (%m)",
             ACC_W, ACC_NEED);
    if (STEPS < 1 || STEP_W < 1 || (1 << STEP_W) < STEPS)
      $fatal(1, "u_ac_unit: STEPS = %0d does not fit STEP_W = %0d (%m)", STEPS, STEP_W);
    if (CONV1_TB_W != ACC_W)
      $fatal(1, "u_ac_unit: CONV1_TB entries are %0d bits, ACC_W1 = %0d (%m)", CONV1_TB_W, ACC_W);
  end

  localparam int M0 = UNIT * STEPS;                 // this unit's first message

  initial begin
    if (M0 + STEPS > CONV1_TPOS_ROW)
      $fatal(1, "u_ac_unit: messages %0d..%0d beyond CONV1_TPOS_ROW = %0d (%m)", M0,
             M0 + STEPS - 1, CONV1_TPOS_ROW);
  end

  logic [3:0] e;
  assign e = {(M0 + int'(k_i) == N_SLOTS), p_i, dt_i};

  // Per neuron, constant slices of the tables: 16 TB entries and this unit's STEPS TPOS
  // entries, so the lookups are a 16-way and a STEPS-way mux. The sum is written inside the
  // enabled register (Verilator evaluates it only in cycles that load it).
  for (genvar o = 0; o < DIM1; o++) begin : g_o
    localparam logic [16*ACC_W-1:0] TBO = CONV1_TB[16*ACC_W*o +: 16*ACC_W];
    localparam logic [STEPS*TW-1:0] TPO = CONV1_TPOS[TW*(CONV1_TPOS_ROW*o + M0) +: STEPS*TW];
    always_ff @(posedge clk_i) begin
      if (en_i) acc_o[ACC_W*o +: ACC_W] <= TBO[ACC_W*e +: ACC_W]
                                         + ACC_W'($signed(TPO[TW*k_i +: TW]));
    end
  end

endmodule

`resetall
