// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: sync_conv; test: tb/cocotb/test_u_sync_conv.py.
//
// Synchronous PointNetConv over one temporal channel (docs/contracts.md §5, §7; paper
// "u_sync_conv"): conv2..conv5, SIZE G, IN_DIM -> DIM features, M parallel multipliers.
//
// Sweep: every vertex v = y*G + x in row-major order (a dense sweep: its cost does not depend
// on the data), and per vertex the DIM/M output groups g, and per group the 9 spatial
// offsets e (e = 0 is the centre, then the other 8). Each cycle issues one (v, g, e): both
// blocks of the input feature memory are read at the neighbour (x+dx, y+dy) and M lanes
// compute output neurons g*M .. g*M+M-1 for the two messages of that neighbour:
//   A (same channel, dt = 0):     in = [q_f - ZP_IN ..., dx*POS1, dy*POS1, 0]
//   B (previous channel, dt = 1): in = [q_f - ZP_IN ..., dx*POS1, dy*POS1, -DTC1]
//   acc = bias[o] + sum_j W[o][j]*in[j];  q = requantise(acc) (saturating, efgcn_requant)
// gated by the centre's adjacency (read at e = 0): message (dx, dy, dt) counts iff bit 4 (the
// vertex exists) and bit 9*dt + 3*(dy+1) + (dx+1) are set. A neighbour outside the grid, or
// in the missing predecessor of a first channel (in_first_i), has zero feature terms (the
// golden model's zero padding / prev = None); its position terms still count.
// Output lane o = max(ZP, max over counted messages q[o]) (max aggregation + ReLU floor).
// Cycles per vertex: 9*DIM/M (paper Eq. 8); busy_o per channel with at least one vertex
// exactly 9*DIM/M*G^2 + 9 (pipeline drain 7, done 1, close 1 with close_ready_i high),
// whatever else the data (SKIP = 0, no output stall, and with OVERLAP = 1 an input channel
// complete at the start).
// Empty input channel (every schedule): in_empty_i (feature_mem ch_empty_o: the closed
// channel's block received no write, so no vertex exists) high with in_valid_i in S_IDLE
// skips the sweep: S_DRAIN (pipeline already empty: in_done_o at once), then S_CLOSE.
// busy_o is exactly EMPTY_BUSY = 2 cycles (close_ready_i high), no read, no record (exact:
// an empty input channel gives no record whatever its predecessor holds, contracts §7).
// open_o stays low for it, so an OVERLAP consumer never starts early on an empty output
// channel (it sees the close and its own ch_empty_o). in_empty_i is sampled only with the
// channel closed: feature_mem holds ch_empty_o low during an early (open-channel) start.
// Every existing vertex (bit 4 set) of the sweep gives one record, the last vertex
// included; empty vertices give none (their cell in the next memory stays zero).
// SKIP = 1 (efgcn_cfg_pkg::SKIP_EMPTY, config suffix -skip): an absent vertex costs 1 cycle.
// Its centre read (g = 0, e = 0) is issued as always; the next cycle stage 1 sees the
// centre word's bit 4 = 0 and stage 0 issues (v+1, 0, 0) instead of (v, 0, 1) (a mux on
// the issued counters, selected by that bit), or, for the last vertex, ends the sweep
// (S_DRAIN). The skipped vertex's one item flows through with both messages gated off and
// no record (exact: an absent vertex never gives one). busy_o per channel is then exactly
// #absent + 9*DIM/M*#present + 9; a dense channel (every vertex present) costs the same as
// with SKIP = 0. Back-pressure freezes stage 1 and the memory holds its read data (rd_o
// low), so the decision is held with it. (Timing: memory read data -> read address in one
// cycle, through the 3-block output mux of feature_mem.)
// SKIP = 2 (config suffix -sparse): as SKIP = 1, and inside a present vertex only the
// offsets that carry a message are issued: per output group the centre (e = 0, always: the
// self loop), then each e = 1..8 whose adjacency bit k or 9 + k is set (an offset with
// neither bit gives two gated-off messages, so dropping it is exact). The centre read of
// (v, 0, 0) brings the adjacency; the cycle after, stage 0 jumps from the counters' (v, 0, 1)
// to the first needed offset (a priority encoder on that word, or on adj_q later), to the
// next group's centre, or to the next vertex. le (last item of a group) is then "no needed
// offset after this one", for a centre item set at stage 1 from the word. busy_o per channel
// is exactly #absent + DIM/M * sum over present vertices of (1 + #needed offsets) + 9; a
// vertex with all 8 neighbours present costs 9*DIM/M, as before, so the dense worst case and
// the real-time budget are unchanged. (Timing: memory read data -> priority encoder ->
// read address in one cycle.)
// PAIR = 1 (SKIP = 2 and DIM/M even; efgcn.config.neuron_pairs): the groups go in pairs
// h = (2h, 2h+1), and each item computes one message for both groups of its pair: the packed
// multiplier takes the message's input as its single operand and the two groups' weights as
// its packed pair (w_2h * x and w_2h+1 * x instead of w * xA and w * xB; the same 9 x 27
// product, exact likewise), each with its group's bias. So an offset costs one item per
// message it carries: per pair of groups the centre, then each needed offset, with
// (h, e, s = 0) for its first message (A if present, else B) and (h, e, s = 1) for B when it
// carries both. Whether it does is decided from the adjacency word in the cycle after its
// s = 0 item is issued (for the first centre, the cycle its word arrives), so no cycle is
// lost. Both ROM words of the pair are read per item (a two-port ROM). busy_o per channel is
// exactly #absent + DIM/(2M) * sum over present vertices of (#needed offsets, the centre
// included, + #those with both messages) + 9; a vertex with every message present costs
// 9*DIM/M as before.
//
// Weights: $readmemh(WFILE) straight into the ROM (efgcn.hwgen.weight_rom_text): DIM/M words,
// one per output group g, neuron g*M + i's line at [LW*i +: LW], LW = 9K + 32, K = IN_DIM + 3;
// a line holds weight j at [9j +: 9] (two's complement) and the bias at [9K +: 32]. One word
// is read per cycle. The file is written for this M (a file for another M has other lines).
//
// Pipeline for an issue in cycle c (all stages share one enable, en):
//   c    address to the feature memory        c+1  memory data: adjacency gate, input terms
//   c+2  weights (ROM) + terms -> u_sc_mac a   c+3  u_sc_mac b (bias + partials)
//   c+4  requant product                       c+5  requant round/shift/zero point/clamp
//   c+6  gate, max(A, B), running max          c+7  record register (out_valid_o)
// Back-pressure: out_valid_o && !out_ready_i freezes the whole pipeline (en low), memory
// read registers included (rd_o low), so nothing is lost and the order is kept.
//
// Channel handshakes (u_conv_chan; the record and rows_o: u_conv_record, both shared with
// u_proj_conv): in_valid_i (channel readable) starts a sweep; in_done_o pulses when
// every read of it is done and every result has left the pipeline; then close_valid_o
// (close_first_o = the input channel's first flag) is held until close_ready_i, after the
// last record was accepted. Only then is the next input channel taken.
//
// Row overlap (docs/rtl-interfaces.md "Row overlap"): as a producer, open_o (a sweep is in
// progress: its output channel is being built), open_first_o (that channel's first flag)
// and rows_o = rows of the output channel whose records have all been accepted (the last
// vertex of row y is seen at stage 6: with a record the row is done at that record's
// handshake, without one at once; G once the last record left). As a consumer with
// OVERLAP = 1, in_rows_i = complete rows of the input channel (feature_mem ch_rows_o, G once
// closed): a (v, g, e) of row y is issued only while in_rows_i >= min(y + 2, G), so every
// read (rows y-1..y+1) sees complete data; an absent vertex whose successor's row is not
// complete yet is still skipped (the counters move to (v+1, 0, 0)). OVERLAP = 0: no gating.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_sync_conv #(
  parameter int          G       = 8,            // graph SIZE (power of two >= 2)
  parameter int          IN_DIM  = 8,
  parameter int          DIM     = 8,
  parameter int          BITS_IN = 8,            // input code bits (producing layer)
  parameter int          BITS    = 8,            // output code bits
  parameter int          M       = 1,            // parallel multipliers, a divisor of DIM
  parameter int          ACC_W   = 33,
  parameter longint      MULT    = 64'd1,
  parameter int          SHIFT   = 32,
  parameter int          ZP_IN   = 0,            // zero point of the input codes
  parameter int          ZP      = 0,            // output zero point
  parameter logic [17:0] POS     = 18'd0,        // POSn: 9-bit code of |d| = 0, 1
  parameter logic [17:0] DTC     = 18'd0,        // DTCn: 9-bit code of dt = 0, 1
  parameter              WFILE   = "conv2_w.mem",
  parameter int          SKIP    = 0,            // 1: absent vertices cost 1 cycle; 2: and
                                                 // absent offsets are not swept (see above)
  parameter bit          PAIR    = 1'b0,         // SKIP = 2: one-message offsets in group
                                                 // pairs (see above)
  parameter bit          OVERLAP = 1'b0,         // 1: issue only on complete input rows
  parameter bit          PACK    = 1'b1          // u_sc_mac: two products per 9 x 27 multiply
) (
  input  wire logic                              clk_i,
  input  wire logic                              rst_i,

  // input channel (feature_mem consumer side)
  input  wire logic                              in_valid_i,
  input  wire logic                              in_first_i,
  input  wire logic                              in_empty_i,  // closed channel, no vertex
  output logic                                   in_done_o,
  output logic                                   rd_o,
  output logic      [2*$clog2(G)-1:0]            rd_addr_o,
  input  wire logic [18+BITS_IN*IN_DIM-1:0]      rd_cur_i,
  input  wire logic [18+BITS_IN*IN_DIM-1:0]      rd_prev_i,
  input  wire logic [$clog2(G+1)-1:0]            in_rows_i,   // OVERLAP: complete rows

  // output vertex records
  output logic                                   out_valid_o,
  input  wire logic                              out_ready_i,
  output logic      [2*$clog2(G)-1:0]            out_addr_o,
  output logic      [17:0]                       out_adj_o,
  output logic      [BITS*DIM-1:0]               out_feat_o,

  // output channel
  output logic                                   close_valid_o,
  input  wire logic                              close_ready_i,
  output logic                                   close_first_o,
  output logic                                   open_o,       // progress of the output
  output logic                                   open_first_o, // channel (row overlap)
  output logic      [$clog2(G+1)-1:0]            rows_o,

  output logic                                   busy_o
);

  localparam int LG   = $clog2(G);
  localparam int AW   = 2 * LG;
  localparam int RW   = $clog2(G + 1);
  localparam int K    = IN_DIM + 3;
  localparam int LW   = 9 * K + 32;              // one weight line
  localparam int NG   = DIM / M;                 // groups (cycles per offset per vertex)
  localparam int NGI  = PAIR ? NG / 2 : NG;      // issued groups (PAIR: group pairs)
  localparam int GW   = (NGI > 1) ? $clog2(NGI) : 1;
  localparam int GWR  = (NG > 1) ? $clog2(NG) : 1;   // ROM address
  localparam int FW   = BITS * DIM;
  localparam int QW   = BITS * M;
  localparam int FQ   = PAIR ? 2 * QW : QW;      // output bits finished per issued group
  localparam logic [LG-1:0] XMAX = LG'(G - 1);
  localparam logic [GW-1:0] GMAX = GW'(NGI - 1);
  localparam logic signed [8:0] POS1 = POS[17:9];
  localparam logic signed [8:0] DTC1 = DTC[17:9];
  localparam logic signed [9:0] ZPI  = 10'(ZP_IN);
  localparam logic [BITS-1:0]   ZPO  = BITS'(ZP);
  localparam bit SKIP_V = (SKIP >= 1);           // absent vertices: 1 cycle
  localparam bit SKIP_E = (SKIP >= 2);           // absent offsets: not issued

  initial begin
    if (G < 2 || (G & (G - 1)) != 0)
      $fatal(1, "u_sync_conv: G must be a power of two >= 2, got %0d (%m)", G);
    if (M < 1 || DIM % M != 0)
      $fatal(1, "u_sync_conv: M = %0d must divide DIM = %0d (%m)", M, DIM);
    if (BITS_IN < 1 || BITS_IN > 8 || BITS < 1 || BITS > 8)
      $fatal(1, "u_sync_conv: BITS_IN %0d and BITS %0d must be in 1..8 (%m)", BITS_IN, BITS);
    if (ZP_IN < 0 || ZP_IN >= (1 << BITS_IN) || ZP < 0 || ZP >= (1 << BITS))
      $fatal(1, "u_sync_conv: zero points %0d, %0d outside their codes (%m)", ZP_IN, ZP);
    if (SKIP < 0 || SKIP > 2)
      $fatal(1, "u_sync_conv: SKIP must be 0, 1 or 2, got %0d (%m)", SKIP);
    if (POS[8:0] != 9'd0 || DTC[8:0] != 9'd0)
      $fatal(1, "u_sync_conv: the code of a zero difference must be 0 (%m)");
    if (PAIR && (SKIP != 2 || NG % 2 != 0))
      $fatal(1, "u_sync_conv: PAIR needs SKIP = 2 and an even DIM/M, got %0d, %0d (%m)",
             SKIP, NG);
  end

  // ---- weights -------------------------------------------------------------------------------
  (* rom_style = "block" *) logic [M*LW-1:0] wrom [NG];

  initial $readmemh(WFILE, wrom);

  // ---- control and stage 0 (issue) -----------------------------------------------------------
  logic          idle, sweep;                    // u_conv_chan: the channel's state
  logic [LG-1:0] x_q, y_q;
  logic [GW-1:0] g_q;
  logic [3:0]    e_q;
  logic          first_q, empty_q, en, issue, last_issue, pipe_empty;
  logic [7:1]    v_q;                          // stage valid bits (7: record stage)
  // the (v, g, e) issued this cycle: the counters, or with SKIP (skip_v: stage 1 holds the
  // centre read of an absent vertex v, the counters stand at (v, 0, 1)) the next vertex
  logic [LG-1:0] xi, yi;
  logic [GW-1:0] gi;
  logic [3:0]    ei;
  logic          skip_v, skip_end, rows_ok, adv_v, le_i;
  // SKIP = 2: offsets e = 1..8 of the current vertex that carry a message (need_c), from the
  // centre word at stage 1 (the cycle after its read) or adj_q (held from it)
  logic [17:0]   adj_q, adjc;
  logic [8:1]    need_c, need_ge, need_gt;
  logic [3:0]    e_first;
  logic          fe1;
  // PAIR: s_q = the counters' offset e_q has had its s = 0 item; its s = 1 item follows iff
  // that offset carries both messages (full_q); otherwise the search starts after it (es)
  logic          s_q, si, full_q, full_i;
  logic [3:0]    es;

  function automatic logic [8:1] need_of(input logic [17:0] adj);
    for (int e = 1; e <= 8; e++) begin
      int k;
      k = (e <= 4) ? e - 1 : e;                  // e -> adjacency bit k (see k0 below)
      need_of[e] = adj[4] && (adj[k] || adj[9 + k]);
    end
  endfunction

  // offset e carries both messages (bit k and 9 + k; the centre: bits 4 and 13)
  function automatic logic full_of(input logic [17:0] adj, input logic [3:0] e);
    logic [4:0] k;
    k = (e == 4'd0) ? 5'd4 : (e <= 4'd4) ? 5'(e) - 5'd1 : 5'(e);
    return adj[k] && adj[k + 5'd9];
  endfunction

  assign adjc   = (v_q[1] && fe1) ? rd_cur_i[17:0] : adj_q;
  assign need_c = need_of(adjc);
  assign es     = e_q + 4'(s_q);
  assign full_q = s_q && full_of(adjc, e_q);

  always_comb begin
    for (int e = 1; e <= 8; e++) begin
      need_ge[e] = need_c[e] && (4'(e) >= es);
      need_gt[e] = need_c[e] && (4'(e) > ei);
    end
    e_first = 4'd8;                              // lowest set bit of need_ge (if any)
    for (int e = 8; e >= 1; e--) if (need_ge[e]) e_first = 4'(e);
  end

  always_comb begin
    xi = x_q;
    yi = y_q;
    gi = g_q;
    ei = e_q;
    si = 1'b0;
    adv_v = skip_v;
    if (SKIP_E && !skip_v && full_q) begin
      si = 1'b1;                                 // PAIR: the s = 1 item of offset e_q
    end else if (SKIP_E && !skip_v && (e_q != 4'd0 || s_q)) begin  // next needed offset
      if (need_ge != '0) begin
        ei = e_first;
      end else if (g_q != GMAX) begin
        gi = g_q + GW'(1);
        ei = '0;
      end else begin
        adv_v = 1'b1;
      end
    end
    if (adv_v) begin
      xi = x_q + LG'(1);
      yi = (x_q == XMAX) ? y_q + LG'(1) : y_q;
      gi = '0;
      ei = '0;
    end
  end
  // the last item of its group: e = 8, or (SKIP = 2) no needed offset after it (and with
  // PAIR not the s = 0 item of an offset with both messages; a centre item is decided at
  // stage 1, from its word)
  assign full_i     = full_of(adjc, ei);
  assign le_i       = SKIP_E ? (ei != 4'd0 && need_gt == '0 && (!PAIR || si || !full_i))
                             : (ei == 4'd8);
  assign skip_end   = adv_v && (x_q == XMAX) && (y_q == XMAX);    // past the last vertex

  assign en         = !out_valid_o || out_ready_i;
  // OVERLAP: rows yi-1..yi+1 of the input channel complete (min(yi + 2, G) rows)
  assign rows_ok    = !OVERLAP || (in_rows_i >= ((yi == XMAX) ? RW'(G) : RW'(yi) + RW'(2)));
  assign issue      = sweep && en && !skip_end && rows_ok;
  assign last_issue = le_i && (gi == GMAX) && (xi == XMAX) && (yi == XMAX);
  assign pipe_empty = (v_q == '0) && !out_valid_o;

  // offset e -> adjacency bit k (0..8) of the same channel; dx = k%3 - 1, dy = k/3 - 1
  logic [3:0] k0;
  logic [1:0] kx0, ky0;                        // k%3, k/3
  logic       oob0;
  logic [LG-1:0] nx0, ny0;

  always_comb begin
    unique case (ei)
      4'd0:    k0 = 4'd4;
      4'd1:    k0 = 4'd0;
      4'd2:    k0 = 4'd1;
      4'd3:    k0 = 4'd2;
      4'd4:    k0 = 4'd3;
      default: k0 = ei;                          // 5..8
    endcase
    unique case (k0)
      4'd0:    begin kx0 = 2'd0; ky0 = 2'd0; end
      4'd1:    begin kx0 = 2'd1; ky0 = 2'd0; end
      4'd2:    begin kx0 = 2'd2; ky0 = 2'd0; end
      4'd3:    begin kx0 = 2'd0; ky0 = 2'd1; end
      4'd4:    begin kx0 = 2'd1; ky0 = 2'd1; end
      4'd5:    begin kx0 = 2'd2; ky0 = 2'd1; end
      4'd6:    begin kx0 = 2'd0; ky0 = 2'd2; end
      4'd7:    begin kx0 = 2'd1; ky0 = 2'd2; end
      default: begin kx0 = 2'd2; ky0 = 2'd2; end
    endcase
    nx0  = xi + LG'(kx0) - LG'(1);             // wraps outside the grid: data unused then
    ny0  = yi + LG'(ky0) - LG'(1);
    oob0 = (kx0 == 2'd0 && xi == '0) || (kx0 == 2'd2 && xi == XMAX) ||
           (ky0 == 2'd0 && yi == '0) || (ky0 == 2'd2 && yi == XMAX);
  end

  assign rd_o      = issue;
  assign rd_addr_o = {ny0, nx0};

  u_conv_chan u_chan (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (in_valid_i),
    .in_first_i    (in_first_i),
    .in_empty_i    (in_empty_i),
    .end_i         ((issue && last_issue) || skip_end),
    .pipe_empty_i  (pipe_empty),
    .close_ready_i (close_ready_i),
    .idle_o        (idle),
    .sweep_o       (sweep),
    .first_o       (first_q),
    .empty_o       (empty_q),
    .in_done_o     (in_done_o),
    .close_valid_o (close_valid_o),
    .busy_o        (busy_o),
    .open_o        (open_o)
  );

  always_ff @(posedge clk_i) begin
    if (idle) begin
      x_q <= '0;
      y_q <= '0;
      g_q <= '0;
      e_q <= '0;
    end else if (issue) begin                  // advance from the issued (v, g, e)
      x_q <= xi;
      y_q <= yi;
      g_q <= gi;
      if (PAIR && !si) begin
        e_q <= ei;                             // its s = 1 item next if full_q (s_q below)
      end else if (ei != 4'd8) begin
        e_q <= ei + 4'd1;
      end else begin
        e_q <= '0;
        if (gi != GMAX) begin
          g_q <= gi + GW'(1);
        end else begin
          g_q <= '0;
          x_q <= xi + LG'(1);
          if (xi == XMAX) y_q <= yi + LG'(1);
        end
      end
    end else if ((skip_v || SKIP_E) && en) begin  // skipped, but the next item not issued
      x_q <= xi;                               // yet (rows gating): stage 1 moves on, so
      y_q <= yi;                               // keep the skip in the counters
      g_q <= gi;
      e_q <= ei;
    end
  end

  if (PAIR) begin : g_sq
    always_ff @(posedge clk_i) begin
      if (idle)                            s_q <= 1'b0;
      else if (issue)                      s_q <= !si;
      // not issued: rows gating (an s = 1 item is never held there: its s = 0 item, same
      // row, was just issued) or the end of the sweep; the counters moved to an s = 0 item
      else if ((skip_v || SKIP_E) && en)   s_q <= 1'b0;
    end
  end else begin : g_sq0
    assign s_q = 1'b0;
    logic unused_pair;
    assign unused_pair = ^{si, full_i};
  end

  assign close_first_o = first_q;
  assign open_first_o  = first_q;

  // ---- stage 1: memory data -> gate bits and input terms ------------------------------------
  logic [3:0]    k1;
  logic [1:0]    kx1, ky1;
  logic          oob1, le1, lg1, s1;
  logic [GW-1:0] g1;
  logic [AW-1:0] a1;

  always_ff @(posedge clk_i) begin
    if (rst_i) v_q <= '0;
    else if (en) v_q <= {v_q[6:1], issue};
  end

  // stage-1 fields load only with an issued item (v_q[1] next): stage 1 is read only then
  always_ff @(posedge clk_i) begin
    if (issue) begin
      k1   <= k0;
      kx1  <= kx0;
      ky1  <= ky0;
      oob1 <= oob0;
      fe1  <= (ei == 4'd0);
      le1  <= le_i;
      s1   <= si;
      lg1  <= (gi == GMAX);
      g1   <= gi;
      a1   <= {yi, xi};
    end
  end

  logic [17:0]    adj1;
  logic           va1, vb1, le1x, msgb1;
  logic [9*K-1:0] ina1, inb1;

  assign adj1 = fe1 ? rd_cur_i[17:0] : adj_q;
  assign skip_v = SKIP_V && v_q[1] && fe1 && (g1 == '0) && !rd_cur_i[4];
  assign le1x   = (SKIP_E && fe1) ? (need_of(adj1) == '0 && (!PAIR || s1 || !adj1[13])) : le1;
  assign va1  = adj1[4] && adj1[5'(k1)];
  assign vb1  = adj1[4] && adj1[5'd9 + 5'(k1)];
  // PAIR: the item's message is B (the previous channel's): an s = 1 item, or the only one
  assign msgb1 = PAIR && (s1 || !va1);

  // feature terms code - ZP_IN, in [-255, 255]: 9 bits hold them (bit 9 is a sign copy)
  for (genvar f = 0; f < IN_DIM; f++) begin : g_in
    /* verilator lint_off UNUSEDSIGNAL */
    logic signed [9:0] da, db;
    /* verilator lint_on UNUSEDSIGNAL */
    assign da = $signed(10'(rd_cur_i[18 + BITS_IN*f +: BITS_IN])) - ZPI;
    assign db = $signed(10'(rd_prev_i[18 + BITS_IN*f +: BITS_IN])) - ZPI;
    assign ina1[9*f +: 9] = oob1 ? 9'd0 : da[8:0];
    assign inb1[9*f +: 9] = (oob1 || first_q) ? 9'd0 : db[8:0];
  end

  // position terms: dx*POS1, dy*POS1, then -DTC1 for the previous channel, 0 for this one
  logic signed [8:0] px1, py1;
  assign px1 = (kx1 == 2'd0) ? -POS1 : (kx1 == 2'd2) ? POS1 : 9'sd0;
  assign py1 = (ky1 == 2'd0) ? -POS1 : (ky1 == 2'd2) ? POS1 : 9'sd0;
  assign ina1[9*IN_DIM +: 27] = {9'sd0, py1, px1};
  assign inb1[9*IN_DIM +: 27] = {-DTC1, py1, px1};

  always_ff @(posedge clk_i) begin
    if (en && v_q[1] && fe1) adj_q <= rd_cur_i[17:0];
  end

  logic unused_prev_adj;                       // the previous channel's adjacency is not used
  assign unused_prev_adj = ^rd_prev_i[17:0];

  // ---- stage 2..5: weights, MACs, requantisers -----------------------------------------------
  // The datapath (the registers below, the MACs, the requantisers) loads only for items with a
  // present message (va || vb): stage 6 ignores the results of the others (a, b = 0 below),
  // so an absent vertex or neighbour costs no arithmetic; the registers hold instead (clock
  // enables; in simulation Verilator skips the arithmetic in those cycles).
  logic [4:0] va_p, vb_p, fe_p, le_p, lg_p, s_p, b_p;  // stage s (2..6) at bit s-2 (below)
  logic dv1, dv2, dv3, dv4, dv5;                 // stage s holds an item with a message
  assign dv1 = v_q[1] && (va1 || vb1);
  assign dv2 = v_q[2] && (va_p[0] || vb_p[0]);
  assign dv3 = v_q[3] && (va_p[1] || vb_p[1]);
  assign dv4 = v_q[4] && (va_p[2] || vb_p[2]);
  assign dv5 = v_q[5] && (va_p[3] || vb_p[3]);
  logic [M*LW-1:0] wq, wq2;                    // wq2: PAIR's word of group 2h + 1
  logic [9*K-1:0]  ina2, inb2;

  if (PAIR) begin : g_rom2                     // both words of the group pair
    always_ff @(posedge clk_i) begin
      if (en && dv1) begin
        wq  <= wrom[GWR'({g1, 1'b0})];
        wq2 <= wrom[GWR'({g1, 1'b1})];
      end
    end
  end else if (NG > 1) begin : g_rom
    assign wq2 = '0;
    always_ff @(posedge clk_i) begin
      if (en && dv1) wq <= wrom[g1];
    end
  end else begin : g_rom1
    assign wq2 = '0;
    always_ff @(posedge clk_i) begin
      if (en && dv1) wq <= wrom[0];
    end
    logic unused_g1;
    assign unused_g1 = ^g1;
  end


  always_ff @(posedge clk_i) begin
    if (en && dv1) begin
      ina2  <= msgb1 ? inb1 : ina1;            // PAIR: the item's message
      inb2  <= inb1;
    end
  end

  logic [QW-1:0] qa6, qb6;

  for (genvar i = 0; i < M; i++) begin : g_lane
    logic signed [ACC_W-1:0] acc_a, acc_b;
    logic [9*K-1:0]          mw, mx, mx2;
    logic [31:0]             mb, mb2;

    // messages A and B share the weights: one u_sc_mac computes both (packed products);
    // PAIR: the two groups' weights share the item's one message instead
    if (PAIR) begin : g_pm
      assign mw  = ina2;
      assign mx  = wq[LW*i +: 9*K];
      assign mx2 = wq2[LW*i +: 9*K];
      assign mb  = wq[LW*i + 9*K +: 32];
      assign mb2 = wq2[LW*i + 9*K +: 32];
      logic unused_b;
      assign unused_b = ^inb2;
    end else begin : g_m
      assign mw  = wq[LW*i +: 9*K];
      assign mx  = ina2;
      assign mx2 = inb2;
      assign mb  = wq[LW*i + 9*K +: 32];
      assign mb2 = mb;
    end

    u_sc_mac #(.K (K), .ACC_W (ACC_W), .PACK (PACK), .BIAS2 (PAIR)) u_mac (
      .clk_i  (clk_i),
      .en_i   (en && (dv2 || dv3)),
      .w_i    (mw),
      .x_i    (mx),
      .x2_i   (mx2),
      .b_i    (mb),
      .b2_i   (mb2),
      .acc_o  (acc_a),
      .acc2_o (acc_b)
    );

    efgcn_requant #(
      .ACC_W (ACC_W),
      .MULT  (MULT),
      .SHIFT (SHIFT),
      .ZP    (ZP),
      .BITS  (BITS)
    ) u_rq_a (
      .clk_i (clk_i),
      .en_i  (en && (dv4 || dv5)),
      .acc_i (acc_a),
      .q_o   (qa6[BITS*i +: BITS])
    );

    efgcn_requant #(
      .ACC_W (ACC_W),
      .MULT  (MULT),
      .SHIFT (SHIFT),
      .ZP    (ZP),
      .BITS  (BITS)
    ) u_rq_b (
      .clk_i (clk_i),
      .en_i  (en && (dv4 || dv5)),
      .acc_i (acc_b),
      .q_o   (qb6[BITS*i +: BITS])
    );
  end

  // control fields that ride along to stage 6: packed shift registers, stage s (2..6) at
  // slot s-2 (flat vectors, not unpacked [2:6] arrays: Icarus 11 read bit-selects of those
  // as X inside efgcn_top), and plain stage-6 taps
  logic [5*AW-1:0] a_p;
  logic [5*18-1:0] adj_p;
  logic            va6, vb6, fe6, le6, lg6, s6, msgb6;
  logic [AW-1:0]   a6;
  logic [17:0]     adj6;

  // they shift only while an item is in stages 1..5 (an empty pipe's fields are never read)
  always_ff @(posedge clk_i) begin
    if (en && v_q[5:1] != '0) begin
      va_p  <= {va_p[3:0], va1};
      vb_p  <= {vb_p[3:0], vb1};
      fe_p  <= {fe_p[3:0], fe1};
      le_p  <= {le_p[3:0], le1x};
      lg_p  <= {lg_p[3:0], lg1};
      s_p   <= {s_p[3:0], s1};
      b_p   <= {b_p[3:0], msgb1};
      a_p   <= {a_p[4*AW-1:0], a1};
      adj_p <= {adj_p[4*18-1:0], adj1};
    end
  end

  assign va6  = va_p[4];
  assign vb6  = vb_p[4];
  assign fe6  = fe_p[4];
  assign le6  = le_p[4];
  assign lg6  = lg_p[4];
  assign s6   = s_p[4];
  assign msgb6 = b_p[4];
  assign a6   = a_p[4*AW +: AW];
  assign adj6 = adj_p[4*18 +: 18];

  // ---- stage 6: gate, max(A, B), running max; record ----------------------------------------
  logic [FQ-1:0] run_q, fin;

  if (PAIR) begin : g_max2
    // lane j < M: group 2h (A's product), lane j >= M: group 2h + 1 (B's product), both of
    // the item's one message; the pair's first item (the centre's s = 0) starts from ZP
    logic pres6;
    assign pres6 = msgb6 ? vb6 : va6;
    for (genvar j = 0; j < 2 * M; j++) begin : g_lane
      localparam int I  = j % M;
      localparam bit HI = (j >= M);
      logic [BITS-1:0] v, base;
      assign v    = !pres6 ? '0 : HI ? qb6[BITS*I +: BITS] : qa6[BITS*I +: BITS];
      assign base = (fe6 && !s6) ? ZPO : run_q[BITS*j +: BITS];
      assign fin[BITS*j +: BITS] = (v > base) ? v : base;
    end
  end else begin : g_max1
    for (genvar i = 0; i < M; i++) begin : g_max
      logic [BITS-1:0] a, b, c, base;
      assign a    = va6 ? qa6[BITS*i +: BITS] : '0;
      assign b    = vb6 ? qb6[BITS*i +: BITS] : '0;
      assign c    = (a > b) ? a : b;
      assign base = fe6 ? ZPO : run_q[BITS*i +: BITS];
      assign fin[BITS*i +: BITS] = (c > base) ? c : base;
    end
    logic unused_pair6;
    assign unused_pair6 = ^{s6, msgb6, wq2};
  end

  always_ff @(posedge clk_i) begin
    if (en && v_q[6]) run_q <= fin;
  end

  // the record and the output progress (rows_o: row overlap)
  u_conv_record #(.G (G), .FW (FW), .FQ (FQ), .SKIP_V (SKIP_V)) u_rec (
    .clk_i       (clk_i),
    .rst_i       (rst_i),
    .clear_i     (idle),
    .full_i      (empty_q && !idle),
    .step_i      (en && v_q[6]),
    .le_i        (le6),
    .lg_i        (lg6),
    .fe_i        (fe6),
    .addr_i      (a6),
    .adj_i       (adj6),
    .grp_i       (fin),
    .out_valid_o (out_valid_o),
    .out_ready_i (out_ready_i),
    .out_addr_o  (out_addr_o),
    .out_adj_o   (out_adj_o),
    .out_feat_o  (out_feat_o),
    .rows_o      (rows_o)
  );

endmodule

`resetall
