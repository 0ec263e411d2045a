// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: pool_channels; test: tb/cocotb/test_u_sync_pool.py.
//
// Channel-driven max pooling by FACTOR in x, y and t (docs/contracts.md §8), fed by the
// vertex records of a u_sync_conv and writing by read-modify-write into the next feature
// memory (its producer port). Two uses (u_sync_stage after conv3 and conv5):
//   pool2:      FACTOR 2, ADJ 1: output word {features, adjacency[17:0]}, FM3
//   final pool: FACTOR P_OUT, ADJ 0: output word = features only (FM5); the output grid
//               value max(ZP5, stored) is applied by out_serialise (an empty cell reads 0,
//               every conv5 code is >= ZP5, so this equals golden output_grid).
// A record (x, y, adj, feat) of input channel c (tpos = c mod FACTOR, counted by closes)
// merges into cell (y/F)*(G/F) + x/F: features element-wise max, adjacency OR with
//   bit 4, plus for every set input bit (dx, dy, dt) other than bit 4:
//   pdx = (x+dx)/F - x/F, pdy likewise (floor division), pdt = (tpos - dt < 0);
//   bit 9*pdt + 3*(pdy+1) + (pdx+1).
// Input close handshakes: FACTOR closes make one output channel. The last of a group is
// accepted only together with the output close (close_first_o = first flag of the group's
// first input channel), so a busy next layer back-pressures the conv (never overwrites).
// Segments start on output-period boundaries (contracts §3), so a first input channel
// always has tpos 0; one that does not sets the sticky align_err_o (never silent).
//
// RMW: one record at a time, 3 cycles (accept, read, write); records come >= 9 cycles
// apart from u_sync_conv, so s_ready_o never stalls it in practice. A close is taken only
// when no record is in flight (the conv sends its close after its last record).
// Silence: an empty input channel (no record) costs 1 cycle, its close taken in S_IDLE (the
// group's last: 1 cycle in S_CLOSE with close_ready_i high), so a run of empty channels
// costs the pool O(1) each; the next feature memory sees no write (its ch_empty_o).
//
// Row overlap (pool2 under efgcn_cfg_pkg::OVERLAP; docs/rtl-interfaces.md): from the conv's
// progress (s_open_i, s_open_first_i, s_rows_i = complete input rows of the channel it is
// sweeping) the pool reports its output channel's: open_o = the conv sweeps the group's last
// input channel (tpos = FACTOR-1; the earlier ones give no complete output row), rows_o =
// s_rows_i / FACTOR then, with the input rows counted before a record in flight (its
// read-modify-write not yet written), else 0; open_first_o = the group's first flag.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_sync_pool #(
  parameter int G_IN   = 8,              // input graph SIZE (power of two)
  parameter int FACTOR = 2,              // pooling factor in x, y and t (power of two)
  parameter int BITS   = 8,
  parameter int DIM    = 8,
  parameter int ADJ    = 1               // 1: memory word holds the 18-bit adjacency
) (
  input  wire logic                                    clk_i,
  input  wire logic                                    rst_i,

  // vertex records in (u_sync_conv)
  input  wire logic                                    s_valid_i,
  output logic                                         s_ready_o,
  input  wire logic [2*$clog2(G_IN)-1:0]               s_addr_i,
  input  wire logic [17:0]                             s_adj_i,
  input  wire logic [BITS*DIM-1:0]                     s_feat_i,
  input  wire logic                                    s_close_valid_i,
  output logic                                         s_close_ready_o,
  input  wire logic                                    s_close_first_i,
  input  wire logic                                    s_open_i,       // conv progress
  input  wire logic                                    s_open_first_i,
  input  wire logic [$clog2(G_IN+1)-1:0]               s_rows_i,

  // next feature memory, producer port
  output logic      [2*($clog2(G_IN)-$clog2(FACTOR))-1:0] mem_addr_o,
  output logic                                         mem_rd_o,
  input  wire logic [18*ADJ+BITS*DIM-1:0]              mem_rdata_i,
  output logic                                         mem_we_o,
  output logic      [18*ADJ+BITS*DIM-1:0]              mem_wdata_o,
  output logic                                         close_valid_o,
  input  wire logic                                    close_ready_i,
  output logic                                         close_first_o,
  output logic                                         open_o,         // output progress
  output logic                                         open_first_o,
  output logic      [$clog2(G_IN/FACTOR+1)-1:0]        rows_o,

  output logic                                         align_err_o
);

  localparam int LG  = $clog2(G_IN);
  localparam int LF  = $clog2(FACTOR);
  localparam int FW  = BITS * DIM;
  localparam int AJ  = 18 * ADJ;
  localparam int TW  = (LF > 0) ? LF : 1;
  localparam int RWI = $clog2(G_IN + 1);
  localparam int RWO = $clog2(G_IN / FACTOR + 1);
  localparam logic [TW-1:0] TLAST = TW'(FACTOR - 1);
  localparam logic [1:0] S_IDLE = 2'd0, S_READ = 2'd1, S_WRITE = 2'd2, S_CLOSE = 2'd3;

  initial begin
    if (G_IN < 2 || (G_IN & (G_IN - 1)) != 0)
      $fatal(1, "u_sync_pool: G_IN must be a power of two >= 2, got %0d (%m)", G_IN);
    if (FACTOR < 1 || (FACTOR & (FACTOR - 1)) != 0 || FACTOR >= G_IN)
      $fatal(1, "u_sync_pool: FACTOR %0d must be a power of two below G_IN %0d (%m)",
             FACTOR, G_IN);
    if (ADJ != 0 && ADJ != 1) $fatal(1, "u_sync_pool: ADJ must be 0 or 1 (%m)");
  end

  // ---- adjacency remap ---------------------------------------------------------------------
  function automatic logic [17:0] remap(input logic [17:0] adj, input logic xlo0,
                                        input logic xlo1, input logic ylo0, input logic ylo1,
                                        input logic t0);
    // xlo0: x % F == 0 (a step dx = -1 leaves the cell), xlo1: x % F == F-1 (dx = +1 does)
    logic [17:0] r;
    r = 18'd0;
    r[4] = 1'b1;
    for (int b = 0; b < 18; b++) begin
      int dx, dy, dt, pdx, pdy, pdt;
      dt  = b / 9;
      dy  = (b % 9) / 3 - 1;
      dx  = b % 3 - 1;
      pdx = (dx < 0 && xlo0) ? -1 : (dx > 0 && xlo1) ? 1 : 0;
      pdy = (dy < 0 && ylo0) ? -1 : (dy > 0 && ylo1) ? 1 : 0;
      pdt = (dt == 1 && t0) ? 1 : 0;
      if (b != 4 && adj[b]) r[9*pdt + 3*(pdy+1) + (pdx+1)] = 1'b1;
    end
    return r;
  endfunction

  // ---- record register and RMW ---------------------------------------------------------------
  logic [1:0]    state_q, state_d;
  logic [LG-1:0] x_q, y_q;
  logic [17:0]   adj_q;
  logic [FW-1:0] feat_q;
  logic [TW-1:0] tpos_q;
  logic          gfirst_q, aerr_q;
  logic          take_rec, take_close, last_of_group;

  assign s_ready_o     = (state_q == S_IDLE);
  assign take_rec      = s_ready_o && s_valid_i;
  assign last_of_group = (tpos_q == TLAST);
  // a close is taken in IDLE (no record in flight, records first); the group's last close
  // waits in CLOSE for the output handshake
  assign take_close    = (state_q == S_IDLE && !s_valid_i && s_close_valid_i && !last_of_group)
                      || (state_q == S_CLOSE && close_ready_i);
  assign s_close_ready_o = take_close;
  assign close_valid_o   = (state_q == S_CLOSE);
  assign close_first_o   = (tpos_q == '0) ? s_close_first_i : gfirst_q;
  assign align_err_o     = aerr_q;

  always_comb begin
    state_d = state_q;
    unique case (state_q)
      S_IDLE: begin
        if (s_valid_i)                            state_d = S_READ;
        else if (s_close_valid_i && last_of_group) state_d = S_CLOSE;
      end
      S_READ:  state_d = S_WRITE;
      S_WRITE: state_d = S_IDLE;
      default: if (close_ready_i) state_d = S_IDLE;
    endcase
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      state_q  <= S_IDLE;
      tpos_q   <= '0;
      gfirst_q <= 1'b0;
      aerr_q   <= 1'b0;
    end else begin
      state_q <= state_d;
      if (take_close) begin
        tpos_q <= last_of_group ? '0 : tpos_q + TW'(1);
        if (tpos_q == '0) gfirst_q <= s_close_first_i;
        if (s_close_first_i && tpos_q != '0) aerr_q <= 1'b1;
      end
    end
  end

  // ---- output progress -----------------------------------------------------------------------
  logic [RWI-1:0] hold_q, rin;
  assign rin          = (state_q == S_READ || state_q == S_WRITE) ? hold_q : s_rows_i;
  assign open_o       = s_open_i && last_of_group;
  assign open_first_o = (tpos_q == '0) ? s_open_first_i : gfirst_q;
  assign rows_o       = open_o ? RWO'(rin >> LF) : '0;

  always_ff @(posedge clk_i) begin
    if (take_rec) hold_q <= s_rows_i;          // rows complete before this record
  end

  always_ff @(posedge clk_i) begin
    if (take_rec) begin
      x_q    <= s_addr_i[LG-1:0];
      y_q    <= s_addr_i[2*LG-1:LG];
      adj_q  <= s_adj_i;
      feat_q <= s_feat_i;
    end
  end

  // cell address and the contribution of the held record
  logic [17:0]   cadj;
  logic [FW-1:0] mfeat;
  logic          xlo0, xlo1, ylo0, ylo1;

  if (LF > 0) begin : g_lo
    assign xlo0 = (x_q[TW-1:0] == '0);
    assign xlo1 = (x_q[TW-1:0] == TLAST);
    assign ylo0 = (y_q[TW-1:0] == '0);
    assign ylo1 = (y_q[TW-1:0] == TLAST);
  end else begin : g_lo1
    assign xlo0 = 1'b1;
    assign xlo1 = 1'b1;
    assign ylo0 = 1'b1;
    assign ylo1 = 1'b1;
  end

  assign cadj = remap(adj_q, xlo0, xlo1, ylo0, ylo1, tpos_q == '0);

  // the maxima are only written in S_WRITE; the held record otherwise keeps a simulator from
  // comparing DIM features in every idle cycle
  always_comb begin
    logic [BITS-1:0] a, b;
    a = '0;
    b = '0;
    mfeat = feat_q;
    if (state_q == S_WRITE) begin
      for (int f = 0; f < DIM; f++) begin
        a = mem_rdata_i[AJ + BITS*f +: BITS];
        b = feat_q[BITS*f +: BITS];
        mfeat[BITS*f +: BITS] = (a > b) ? a : b;
      end
    end
  end

  assign mem_addr_o = {y_q[LG-1:LF], x_q[LG-1:LF]};
  assign mem_rd_o   = (state_q == S_READ);
  assign mem_we_o   = (state_q == S_WRITE);

  if (ADJ != 0) begin : g_adj
    assign mem_wdata_o = {mfeat, mem_rdata_i[17:0] | cadj};
  end else begin : g_noadj
    assign mem_wdata_o = mfeat;
    logic unused_adj;
    assign unused_adj = ^cadj;
  end

endmodule

`resetall
