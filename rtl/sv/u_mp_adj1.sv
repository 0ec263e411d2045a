// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: event_adjacency; test: tb/cocotb/test_u_maxpool.py.
//
// pool1 event adjacency (docs/contracts.md §6), combinational.
//
// For an event at (x, y, tick) with its 29 slot records: bit 4 always, and for every
// connected slot s with offset (dx, dy) and age dt the bit 9*pdt + 3*(pdy+1) + (pdx+1), where
//   pdx = (x + dx) div 4 - x div 4 = floor(((x mod 4) + dx) / 4)   in {-1, 0, 1} (|dx| <= 3)
//   pdy likewise, pdt = tick div 4 - (tick - dt) div 4 = ((tick mod 4) < dt)   in {0, 1}
// so only the two low bits of x, y and tick matter.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_mp_adj1
  import efgcn_cfg_pkg::*;
(
  input  wire logic [1:0]           x_lo_i,     // x mod 4
  input  wire logic [1:0]           y_lo_i,     // y mod 4
  input  wire logic [1:0]           tick_lo_i,  // tick mod 4
  input  wire logic [4*N_SLOTS-1:0] slots_i,    // slot s at [4s +: 4]: {pol, dt[1:0], conn}
  output logic      [17:0]          adj_o
);

  localparam int ADJ_SELF = 4;

  // Pooled offset of a neighbour: -1, 0 or +1, as the index 0..2 (= offset + 1).
  function automatic logic [1:0] pooled(input logic [1:0] lo, input logic signed [2:0] d);
    logic signed [3:0] s;
    s = $signed({2'b00, lo}) + 4'(d);
    if (s < 0)       return 2'd0;
    else if (s > 3)  return 2'd2;
    else             return 2'd1;
  endfunction

  always_comb begin
    adj_o = '0;
    adj_o[ADJ_SELF] = 1'b1;
    for (int s = 0; s < N_SLOTS; s++) begin
      logic [2:0] rec;                        // {dt[1:0], conn}; pol is not needed
      logic [1:0] ix, iy;
      logic       pdt;
      rec = slots_i[4*s +: 3];
      ix  = pooled(x_lo_i, SLOT_DX[3*s +: 3]);
      iy  = pooled(y_lo_i, SLOT_DY[3*s +: 3]);
      pdt = (tick_lo_i < rec[2:1]);
      if (rec[0]) adj_o[9*int'(pdt) + 3*int'(iy) + int'(ix)] = 1'b1;
    end
  end

  logic unused_pol;  // the neighbour polarities (bit 3 of each slot)
  always_comb begin
    unused_pol = 1'b0;
    for (int s = 0; s < N_SLOTS; s++) unused_pol = unused_pol ^ slots_i[4*s + 3];
  end

endmodule

`resetall
