// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: sync_conv_projected; test: tb/cocotb/test_u_sync_conv.py.
//
// Synchronous PointNetConv over one temporal channel by projection (config suffix -proj;
// the same ports and results as u_sync_conv, docs/contracts.md §5, §7). The message is
// linear in its input, so for output neuron o
//   acc(v <- j, bit b) = Pf[j][o] + C[b][o],   Pf[j][o] = sum_f W[o][f] * (q_j[f] - ZP_IN),
//   C[b][o] = bias[o] + dx*POS1*W[o][IN] + dy*POS1*W[o][IN+1] - dt*DTC1*W[o][IN+2]
// (b the adjacency bit of (dx, dy, dt)): the feature part of a source cell j is the same for
// all of its destinations. So this conv projects every cell once (both channels: cur and
// prev), keeps the projections of 4 grid rows in a ring, and forms each message by one
// addition; requantisation is monotone (MULT >= 0), so the maximum over a vertex's messages
// is taken on the accumulators and only the maximum is requantised (M requantisers):
//   out[o] = max(ZP, requant(max over counted messages acc)).
// Feature parts of cells that are not projected: outside the grid, or the missing
// predecessor of a first channel (in_first_i): 0 (contracts §7); a cell without a vertex in
// its channel (bit 4 clear; its memory word is all-zero, contracts §7): Z[o] =
// sum_f W[o][f] * (0 - ZP_IN), a constant.
//
// Two engines run side by side over the channel:
//   front (projection): every cell c = y*G + x in row-major order, per cell DIM/M groups g
//     and per group PH phases p (items (c, g, p)); the first item reads the feature memory
//     at c (both blocks; the memory holds its read data while rd_o is low, so the cell's
//     other items read nothing), and writes the cell's presence flags {prev bit 4 (feature_mem:
//     0 in a first channel), cur adjacency} into the adjacency ring. Each item multiplies TP =
//     ceil(IN_DIM/PH) feature terms of both channels by M lanes' weights (u_sc_mac, packed:
//     one 9 x 27 product per term for both channels) and adds them over the PH phases; the
//     last phase writes the group's projections {prev, cur} into the projection ring.
//   back (aggregation): every vertex v in row-major order, per vertex the groups g and per
//     group the three columns dx (k = 0: dx = 0, k = 1: dx = -1, k = 2: dx = +1; items
//     (v, g, k)). An item reads the column's three cells (rows y-1, y, y+1: three of the four
//     ring banks) of both rings in one cycle, forms the column's 6 messages (3 rows x 2
//     channels) per lane, takes the maximum of those counted (adjacency bit 4 and the
//     message's bit set), then the running maximum of the group; the group's last item
//     requantises it. The centre item (k = 0) of group 0 comes first and brings the
//     vertex's adjacency word (its middle cell is v).
// Coupling: the back issues items of vertex v only once the front has completed cells
//   0 .. min(v + G + 1, G^2 - 1) (every cell v reads); the front starts a cell of row fy
//   only while fy <= (the back's row) + 2, so it never overwrites a ring row the back still
//   reads (rows y-1 .. y+1 of the four).
// Cost: T = PH*DIM/M front items per projected cell and 3*DIM/M back items per swept
//   vertex. SKIP = 0: every cell and vertex, whatever the data: busy_o per channel with a
//   vertex is exactly (G^2 + G + 2)*T + 12 for PH = 3 (the back runs from cell G + 2 on, one
//   vertex per T cycles; docs/rtl-interfaces.md). SKIP = 1 (-skip): a cell with no vertex in
//   either channel costs the front 1 cycle (its first item; the next cycle stage f1 sees
//   both bit 4 clear and the front issues the next cell instead), a vertex without bit 4
//   costs the back 1 cycle likewise. SKIP = 2 (-sparse): and per group the back sweeps the
//   centre column, then dx = -1 / +1 only where an adjacency bit of that column (either
//   channel) is set. busy_o is then data-dependent (the slower engine at each point);
//   efgcn.cycle_model.proj_busy computes it exactly.
//
// Weights: $readmemh(PFILE) (efgcn.hwgen.proj_rom_text): NG*PH words, word g*PH + p holds
// lane i's TP weights W[g*M + i][p*TP + t] (9-bit two's complement, 0 past IN_DIM) at
// [9*(TP*i + t) +: 9]. $readmemh(CFILE) (efgcn.hwgen.const_rom_text): NG*3 words, word
// g*3 + k holds lane i's constants C[b][o] of column k, row dy, channel dt at
// [ACC_W*(7*i + 2*(dy+1) + dt) +: ACC_W] and Z[o] at [ACC_W*(7*i + 6) +: ACC_W].
//
// Pipelines (front items never stall once issued; the back shares one enable, en):
//   front: f0 issue (memory address) | f1 memory data: presence, adjacency-ring write, terms
//          | f2 u_sc_mac a | f3 u_sc_mac b | f4 phase sum, projection-ring write, cell done
//   back:  b0 issue (ring and constant reads) | b1 the column's 6 candidates per lane
//          | b2 their maximum | b3 running maximum (group end: into the requantiser)
//          | b4 requant product | b5 requant round/clamp, max with ZP, record register
// Back-pressure: out_valid_o && !out_ready_i freezes the back (en low); the front runs on
// until the ring is full (the row rule above), so nothing is lost and the order is kept.
// Channel handshakes, row overlap (open_o, rows_o; OVERLAP = 1: a cell of row y is read
// only while in_rows_i >= y + 1) and the empty-channel shortcut (EMPTY_BUSY = 2 cycles) are
// those of u_sync_conv: the same u_conv_chan (handshakes) and u_conv_record (record register,
// rows_o).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_proj_conv #(
  parameter int     G       = 8,                 // graph SIZE (power of two >= 2)
  parameter int     IN_DIM  = 8,
  parameter int     DIM     = 8,
  parameter int     BITS_IN = 8,                 // input code bits (producing layer)
  parameter int     BITS    = 8,                 // output code bits
  parameter int     M       = 1,                 // lanes (output neurons per item)
  parameter int     ACC_W   = 33,
  parameter longint MULT    = 64'd1,
  parameter int     SHIFT   = 32,
  parameter int     ZP_IN   = 0,                 // zero point of the input codes
  parameter int     ZP      = 0,                 // output zero point
  parameter int     PH      = 3,                 // phases per projection (IN_DIM / PH terms)
  parameter         PFILE   = "conv2_p.mem",
  parameter         CFILE   = "conv2_c.mem",
  parameter int     SKIP    = 0,                 // 1: absent cells/vertices 1 cycle; 2: and
                                                 // columns without a message not swept
  parameter bit     OVERLAP = 1'b0,              // 1: read only complete input rows
  parameter bit     PACK    = 1'b1               // u_sc_mac: two products per 9 x 27 multiply
) (
  input  wire logic                              clk_i,
  input  wire logic                              rst_i,

  input  wire logic                              in_valid_i,
  input  wire logic                              in_first_i,
  input  wire logic                              in_empty_i,
  output logic                                   in_done_o,
  output logic                                   rd_o,
  output logic      [2*$clog2(G)-1:0]            rd_addr_o,
  input  wire logic [18+BITS_IN*IN_DIM-1:0]      rd_cur_i,
  input  wire logic [18+BITS_IN*IN_DIM-1:0]      rd_prev_i,
  input  wire logic [$clog2(G+1)-1:0]            in_rows_i,

  output logic                                   out_valid_o,
  input  wire logic                              out_ready_i,
  output logic      [2*$clog2(G)-1:0]            out_addr_o,
  output logic      [17:0]                       out_adj_o,
  output logic      [BITS*DIM-1:0]               out_feat_o,

  output logic                                   close_valid_o,
  input  wire logic                              close_ready_i,
  output logic                                   close_first_o,
  output logic                                   open_o,
  output logic                                   open_first_o,
  output logic      [$clog2(G+1)-1:0]            rows_o,

  output logic                                   busy_o
);

  localparam int LG   = $clog2(G);
  localparam int AW   = 2 * LG;
  localparam int RW   = $clog2(G + 1);
  localparam int CNW  = AW + 1;                  // cell counts 0 .. G^2
  localparam int NG   = DIM / M;
  localparam int GW   = (NG > 1) ? $clog2(NG) : 1;
  localparam int TP   = (IN_DIM + PH - 1) / PH;  // terms per phase
  localparam int PW   = (PH > 1) ? $clog2(PH) : 1;
  localparam int PJW  = $clog2(IN_DIM * 65025 + 1) + 1;   // |Pf| <= IN_DIM * 255 * 255
  localparam int RNW  = 2 * PJW * M;             // ring word: lane i {prev, cur}
  localparam int PROW = 9 * TP * M;              // projection ROM word
  localparam int CROW = 7 * ACC_W * M;           // constant ROM word
  localparam int RA   = $clog2(G * NG);        // ring bank address
  localparam int FW   = BITS * DIM;
  localparam int QW   = BITS * M;
  localparam logic [LG-1:0] XMAX = LG'(G - 1);
  localparam logic [GW-1:0] GMAX = GW'(NG - 1);
  localparam logic [PW-1:0] PMAX = PW'(PH - 1);
  localparam logic [CNW-1:0] NCELL = CNW'(G * G);
  localparam logic signed [9:0] ZPI = 10'(ZP_IN);
  localparam logic [BITS-1:0]   ZPO = BITS'(ZP);
  localparam bit SKIP_C = (SKIP >= 1);           // absent cells / vertices: 1 cycle
  localparam bit SKIP_K = (SKIP >= 2);           // columns without a message: not swept

  initial begin
    if (G < 2 || (G & (G - 1)) != 0)
      $fatal(1, "u_proj_conv: G must be a power of two >= 2, got %0d (%m)", G);
    if (M < 1 || DIM % M != 0)
      $fatal(1, "u_proj_conv: M = %0d must divide DIM = %0d (%m)", M, DIM);
    if (BITS_IN < 1 || BITS_IN > 8 || BITS < 1 || BITS > 8)
      $fatal(1, "u_proj_conv: BITS_IN %0d and BITS %0d must be in 1..8 (%m)", BITS_IN, BITS);
    if (ZP_IN < 0 || ZP_IN >= (1 << BITS_IN) || ZP < 0 || ZP >= (1 << BITS))
      $fatal(1, "u_proj_conv: zero points %0d, %0d outside their codes (%m)", ZP_IN, ZP);
    if (SKIP < 0 || SKIP > 2)
      $fatal(1, "u_proj_conv: SKIP must be 0, 1 or 2, got %0d (%m)", SKIP);
    if (PH < 1 || PH > IN_DIM)
      $fatal(1, "u_proj_conv: PH = %0d must be in 1..IN_DIM = %0d (%m)", PH, IN_DIM);
    if (PJW + 1 > ACC_W)
      $fatal(1, "u_proj_conv: ACC_W = %0d too narrow for %0d-bit projections (%m)",
             ACC_W, PJW);
  end

  // ---- ROMs ----------------------------------------------------------------------------------
  logic [PROW-1:0] prom [NG*PH];
  logic [CROW-1:0] crom [NG*3];

  initial $readmemh(PFILE, prom);
  initial $readmemh(CFILE, crom);

  // ---- channel control ---------------------------------------------------------------------
  logic idle, run, first_q, empty_q, en, pipe_empty;
  logic fend_q, bend_q, b_last, b_end_skip;

  u_conv_chan u_chan (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (in_valid_i),
    .in_first_i    (in_first_i),
    .in_empty_i    (in_empty_i),
    .end_i         (b_last || b_end_skip),
    .pipe_empty_i  (pipe_empty),
    .close_ready_i (close_ready_i),
    .idle_o        (idle),
    .sweep_o       (run),
    .first_o       (first_q),
    .empty_o       (empty_q),
    .in_done_o     (in_done_o),
    .close_valid_o (close_valid_o),
    .busy_o        (busy_o),
    .open_o        (open_o)
  );

  assign close_first_o = first_q;
  assign open_first_o  = first_q;

  // ---- front: issue ------------------------------------------------------------------------
  logic [LG-1:0]  fx_q, fy_q, fxi, fyi;
  logic [GW-1:0]  fg_q, fgi;
  logic [PW-1:0]  fp_q, fpi;
  logic [4:1]     fv_q;                          // front stage valid bits
  logic [CNW-1:0] fdone_q;                       // cells completed (both rings written)
  logic [LG-1:0]  by_q;                          // the back's row (its counters)
  logic           f_first, f_skip, f_adv, f_skip_end, f_lead_ok, f_rows_ok, f_issue, f_last;

  // the item issued this cycle: the counters, or (SKIP: stage f1 holds the first item of a
  // cell without a vertex in either channel, the counters stand at its second item) the
  // next cell
  always_comb begin
    fxi = fx_q;
    fyi = fy_q;
    fgi = fg_q;
    fpi = fp_q;
    f_adv = f_skip && (NG * PH > 1);           // one item per cell: nothing to skip
    if (f_adv) begin
      fxi = fx_q + LG'(1);
      fyi = (fx_q == XMAX) ? fy_q + LG'(1) : fy_q;
      fgi = '0;
      fpi = '0;
    end
  end

  assign f_first    = (fgi == '0) && (fpi == '0);
  assign f_skip_end = f_adv && (fx_q == XMAX) && (fy_q == XMAX);
  // a cell's first item: its ring row is free (row <= the back's + 2) and (OVERLAP) its row
  // of the input channel is complete; the cell's other items follow unconditionally
  assign f_lead_ok  = bend_q || ({1'b0, fyi} <= {1'b0, by_q} + (LG+1)'(2));
  assign f_rows_ok  = !OVERLAP || (in_rows_i > RW'(fyi));
  assign f_issue    = run && !fend_q && !f_skip_end &&
                      (!f_first || (f_lead_ok && f_rows_ok));
  assign f_last     = (fgi == GMAX) && (fpi == PMAX) && (fxi == XMAX) && (fyi == XMAX);

  assign rd_o      = f_issue && f_first;
  assign rd_addr_o = {fyi, fxi};

  always_ff @(posedge clk_i) begin
    if (idle) begin
      fx_q <= '0;
      fy_q <= '0;
      fg_q <= '0;
      fp_q <= '0;
    end else if (f_issue) begin
      fx_q <= fxi;
      fy_q <= fyi;
      fg_q <= fgi;
      fp_q <= fpi + PW'(1);
      if (fpi == PMAX) begin
        fp_q <= '0;
        fg_q <= fgi + GW'(1);
        if (fgi == GMAX) begin
          fg_q <= '0;
          fx_q <= fxi + LG'(1);
          if (fxi == XMAX) fy_q <= fyi + LG'(1);
        end
      end
    end else if (f_skip) begin                 // skipped, the next cell not issued yet
      fx_q <= fxi;
      fy_q <= fyi;
      fg_q <= fgi;
      fp_q <= fpi;
    end
  end

  always_ff @(posedge clk_i) begin
    if (idle)                                    fend_q <= 1'b0;
    else if ((f_issue && f_last) || f_skip_end) fend_q <= 1'b1;
  end

  // ---- front: stage f1 (memory data) -------------------------------------------------------
  logic [LG-1:0] fx1, fy1;
  logic [GW-1:0] fg1;
  logic [PW-1:0] fp1;
  logic          ff1, fl1;
  logic [1:0]    pres1;                          // {prev, cur}: the cell's vertices
  logic          fw1;                            // an item that computes (not skipped)

  always_ff @(posedge clk_i) begin
    if (rst_i) fv_q <= '0;
    else       fv_q <= {fv_q[3:1], f_issue};
  end

  always_ff @(posedge clk_i) begin
    if (f_issue) begin
      fx1 <= fxi;
      fy1 <= fyi;
      fg1 <= fgi;
      fp1 <= fpi;
      ff1 <= f_first;
      fl1 <= (fgi == GMAX) && (fpi == PMAX);
    end
  end

  assign pres1  = {rd_prev_i[4], rd_cur_i[4]};   // prev: all-zero in a first channel
  assign f_skip = SKIP_C && fv_q[1] && ff1 && (pres1 == 2'b00);
  assign fw1    = fv_q[1] && !f_skip;

  // feature terms of phase fp1: code - ZP_IN in [-255, 255] (9 bits), 0 past IN_DIM; the
  // previous channel's are 0 in a first channel
  logic [9*TP-1:0] xa1, xb1;
  for (genvar t = 0; t < TP; t++) begin : g_term
    /* verilator lint_off UNUSEDSIGNAL */
    logic signed [9:0] da, db;
    /* verilator lint_on UNUSEDSIGNAL */
    logic [BITS_IN-1:0] ca, cb;
    always_comb begin
      ca = '0;
      cb = '0;
      for (int p = 0; p < PH; p++) begin
        if (PW'(p) == fp1 && p * TP + t < IN_DIM) begin
          ca = rd_cur_i[18 + BITS_IN*(p*TP + t) +: BITS_IN];
          cb = rd_prev_i[18 + BITS_IN*(p*TP + t) +: BITS_IN];
        end
      end
    end
    assign da = $signed(10'(ca)) - ZPI;
    assign db = $signed(10'(cb)) - ZPI;
    // past IN_DIM the weight is 0 (the ROM), so the term's value does not matter
    assign xa1[9*t +: 9] = da[8:0];
    assign xb1[9*t +: 9] = first_q ? 9'd0 : db[8:0];
  end

  // ---- front: stages f2..f4 ----------------------------------------------------------------
  logic [PROW-1:0] pw2;
  logic [9*TP-1:0] xa2, xb2;
  logic [4:2]      fw_p, fd_p;                   // stage s: computes / ends its cell
  logic [PW-1:0]   fp2, fp3, fp4;                // phase
  logic [GW-1:0]   fg2, fg3, fg4;
  logic [LG-1:0]   fx2, fx3, fx4, fy2, fy3, fy4;

  always_ff @(posedge clk_i) begin
    if (fw1) begin
      pw2 <= prom[int'(fg1) * PH + int'(fp1)];
      xa2 <= xa1;
      xb2 <= xb1;
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      fw_p <= '0;
      fd_p <= '0;
    end else begin
      fw_p <= {fw_p[3:2], fw1};
      fd_p <= {fd_p[3:2], fv_q[1] && (fl1 || f_skip)};
    end
  end

  always_ff @(posedge clk_i) begin
    {fp4, fp3, fp2} <= {fp3, fp2, fp1};
    {fg4, fg3, fg2} <= {fg3, fg2, fg1};
    {fx4, fx3, fx2} <= {fx3, fx2, fx1};
    {fy4, fy3, fy2} <= {fy3, fy2, fy1};
  end

  logic [RNW-1:0] pj4;                           // the group's projections (ring word)
  for (genvar i = 0; i < M; i++) begin : g_flane
    logic signed [ACC_W-1:0] sa, sb, psa_q, psb_q, ta, tb;
    u_sc_mac #(.K (TP), .ACC_W (ACC_W), .PACK (PACK)) u_mac (
      .clk_i  (clk_i),
      .en_i   (fw_p[2] || fw_p[3]),
      .w_i    (pw2[9*TP*i +: 9*TP]),
      .x_i    (xa2),
      .x2_i   (xb2),
      .b_i    (32'd0),
      .b2_i   (32'd0),
      .acc_o  (sa),
      .acc2_o (sb)
    );
    assign ta = (fp4 == '0) ? sa : psa_q + sa;
    assign tb = (fp4 == '0) ? sb : psb_q + sb;
    always_ff @(posedge clk_i) begin
      if (fw_p[4]) begin
        psa_q <= ta;
        psb_q <= tb;
      end
    end
    assign pj4[2*PJW*i +: 2*PJW] = {tb[PJW-1:0], ta[PJW-1:0]};
    logic unused_hi;
    assign unused_hi = ^{ta[ACC_W-1:PJW], tb[ACC_W-1:PJW]};
  end

  always_ff @(posedge clk_i) begin
    if (idle)         fdone_q <= '0;
    else if (fd_p[4])      fdone_q <= fdone_q + CNW'(1);
  end

  // ---- rings: 4 banks (grid rows mod 4) of projections and of presence/adjacency ---------
  // b_* (back) reads column bxr of every bank; the front writes one bank
  logic [LG-1:0]  bxr;
  logic [GW-1:0]  bgr;
  logic           b_rd;
  logic [RNW-1:0] ring_q [4];
  logic [18:0]    adjr_q [4];                    // {prev bit 4, cur adjacency}

  for (genvar r = 0; r < 4; r++) begin : g_bank
    logic [RNW-1:0] unused_a;
    efgcn_ram_dp #(.DEPTH (G * NG), .WIDTH (RNW), .STYLE ("block")) u_pj (
      .clk_i     (clk_i),
      .a_en_i    (fw_p[4] && fp4 == PMAX && 2'(fy4) == 2'(r)),
      .a_we_i    (1'b1),
      .a_addr_i  (RA'(int'(fx4) * NG + int'(fg4))),
      .a_wdata_i (pj4),
      .a_rdata_o (unused_a),
      .b_en_i    (b_rd),
      .b_addr_i  (RA'(int'(bxr) * NG + int'(bgr))),
      .b_rdata_o (ring_q[r])
    );
    // presence ring: small (G words); distributed RAM with its own read register
    (* ram_style = "distributed" *) logic [18:0] am [G];
    always_ff @(posedge clk_i) begin
      if (fv_q[1] && ff1 && 2'(fy1) == 2'(r)) am[fx1] <= {pres1[1], rd_cur_i[17:0]};
      if (b_rd) adjr_q[r] <= am[bxr];
    end
    logic unused_ua;
    assign unused_ua = ^unused_a;
  end

  // ---- back: issue ------------------------------------------------------------------------
  logic [LG-1:0] bx_q, bxi, byi;
  logic [GW-1:0] bg_q, bgi;
  logic [1:0]    bk_q, bki;
  logic [6:1]    bv_q;                           // 6: the record stage (out_valid_o)
  logic          b_skip, b_adv, b_ready, b_issue, b_le;
  logic [17:0]   badj_q, badjc;
  logic          need_m, need_p;                 // columns dx = -1 / +1 carry a message
  logic          bfe1;                           // stage b1: the vertex's first item
  logic [17:0]   badj1;
  logic [CNW-1:0] bneed;

  function automatic logic col_need(input logic [17:0] adj, input int dxi);
    return adj[4] && (adj[dxi] || adj[3 + dxi] || adj[6 + dxi] ||
                      adj[9 + dxi] || adj[12 + dxi] || adj[15 + dxi]);
  endfunction

  assign badjc  = (bv_q[1] && bfe1) ? badj1 : badj_q;
  assign need_m = col_need(badjc, 0);
  assign need_p = col_need(badjc, 2);

  always_comb begin
    bxi = bx_q;
    byi = by_q;
    bgi = bg_q;
    bki = bk_q;
    b_adv = b_skip;
    if (SKIP_K && !b_skip && bk_q != 2'd0) begin // next column with a message
      if (bk_q == 2'd1 && need_m) begin
        bki = 2'd1;
      end else if (need_p) begin
        bki = 2'd2;
      end else if (bg_q != GMAX) begin
        bgi = bg_q + GW'(1);
        bki = 2'd0;
      end else begin
        b_adv = 1'b1;
      end
    end
    if (b_adv) begin
      bxi = bx_q + LG'(1);
      byi = (bx_q == XMAX) ? by_q + LG'(1) : by_q;
      bgi = '0;
      bki = '0;
    end
  end

  // every cell vertex {byi, bxi} reads is complete: min(v + G + 2, G^2) cells
  always_comb begin
    logic [CNW:0] want;
    want  = (CNW+1)'({byi, bxi}) + (CNW+1)'(G + 2);
    bneed = (want > (CNW+1)'(NCELL)) ? NCELL : want[CNW-1:0];
  end

  // the last item of its group: k = 2, or (SKIP = 2) no column with a message after it (a
  // centre item is decided at stage b1, from the vertex's word)
  assign b_le       = SKIP_K ? ((bki == 2'd2) || (bki == 2'd1 && !need_p)) : (bki == 2'd2);
  assign b_end_skip = run && !bend_q && b_adv && en &&
                      (bx_q == XMAX) && (by_q == XMAX);
  assign en         = !out_valid_o || out_ready_i;
  assign b_ready    = fdone_q >= bneed;
  assign b_issue    = run && !bend_q && en && !b_end_skip && b_ready &&
                      !(b_adv && (bx_q == XMAX) && (by_q == XMAX));
  assign b_last     = b_issue && b_le && (bgi == GMAX) && (bxi == XMAX) && (byi == XMAX);
  assign b_rd       = b_issue;
  assign bxr        = bxi + ((bki == 2'd1) ? {LG{1'b1}} : (bki == 2'd2) ? LG'(1) : LG'(0));
  assign bgr        = bgi;

  always_ff @(posedge clk_i) begin
    if (idle)                      bend_q <= 1'b0;
    else if (b_last || b_end_skip) bend_q <= 1'b1;
  end

  always_ff @(posedge clk_i) begin
    if (idle) begin
      bx_q  <= '0;
      by_q  <= '0;
      bg_q  <= '0;
      bk_q  <= '0;
    end else if (b_issue) begin
      bx_q  <= bxi;
      by_q  <= byi;
      bg_q  <= bgi;
      bk_q  <= bki + 2'd1;
      if (bki == 2'd2) begin
        bk_q <= '0;
        bg_q <= bgi + GW'(1);
        if (bgi == GMAX) begin
          bg_q <= '0;
          bx_q <= bxi + LG'(1);
          if (bxi == XMAX) by_q <= byi + LG'(1);
        end
      end
    end else if ((b_skip || SKIP_K) && en) begin // skipped, the next item not issued yet
      bx_q  <= bxi;
      by_q  <= byi;
      bg_q  <= bgi;
      bk_q  <= bki;
    end
  end

  // ---- back: stage b1 (ring data) -> the column's candidates -------------------------------
  logic [LG-1:0]    bx1, by1;
  logic [GW-1:0]    bg1;
  logic [1:0]       bk1;
  logic             ble1, blg1, bfg1;
  logic [CROW-1:0]  c1;

  always_ff @(posedge clk_i) begin
    if (rst_i)   bv_q <= '0;
    else if (en) bv_q <= {bv_q[5:1], b_issue};
  end

  always_ff @(posedge clk_i) begin
    if (b_issue) begin
      bx1  <= bxi;
      by1  <= byi;
      bg1  <= bgi;
      bk1  <= bki;
      bfe1 <= (bgi == '0) && (bki == 2'd0);
      ble1 <= b_le;
      blg1 <= (bgi == GMAX);
      c1   <= crom[int'(bgi) * 3 + int'(bki)];
    end
  end
  assign bfg1 = (bk1 == 2'd0);

  // the three rows' banks: dy = -1, 0, +1 -> index 0, 1, 2
  logic [RNW-1:0] rp1 [3];
  logic [18:0]    rf1 [3];
  logic [2:0]     orow1;                         // row outside the grid
  logic           ocol1;                         // column outside the grid
  for (genvar d = 0; d < 3; d++) begin : g_row
    logic [1:0] ry;                            // ring bank of row y + d - 1 (mod 4)
    assign ry       = 2'(by1) + 2'(d) - 2'd1;
    assign rp1[d]   = ring_q[ry];
    assign rf1[d]   = adjr_q[ry];
    assign orow1[d] = (d == 0 && by1 == '0) || (d == 2 && by1 == XMAX);
  end
  assign ocol1 = (bk1 == 2'd1 && bx1 == '0) || (bk1 == 2'd2 && bx1 == XMAX);

  assign badj1  = bfe1 ? rf1[1][17:0] : badj_q;
  assign b_skip = SKIP_C && bv_q[1] && bfe1 && !rf1[1][4];

  always_ff @(posedge clk_i) begin
    if (en && bv_q[1] && bfe1) badj_q <= rf1[1][17:0];
  end

  // column k -> dx + 1
  logic [1:0] dxi1;
  assign dxi1 = (bk1 == 2'd1) ? 2'd0 : (bk1 == 2'd2) ? 2'd2 : 2'd1;

  logic [5:0]         cv1;                       // candidate j = 2*(dy+1) + dt counts
  logic [ACC_W*6*M-1:0] cd1;                     // candidate values, lane i at [6*ACC_W*i]
  for (genvar j = 0; j < 6; j++) begin : g_cand
    localparam int D  = j / 2;                   // dy + 1
    localparam int DT = j % 2;
    logic [4:0] bit_j;
    assign bit_j  = 5'(9 * DT + 3 * D) + 5'(dxi1);
    assign cv1[j] = badj1[4] && badj1[bit_j];
    for (genvar i = 0; i < M; i++) begin : g_l
      logic signed [PJW-1:0]   pv;
      logic signed [ACC_W-1:0] src, cst, zc;
      logic                    here, zero;
      assign pv   = rp1[D][2*PJW*i + PJW*DT +: PJW];
      assign here = (DT == 1) ? rf1[D][18] : rf1[D][4];
      assign zero = orow1[D] || ocol1 || (DT == 1 && first_q);
      assign cst  = c1[ACC_W*(7*i + j) +: ACC_W];
      assign zc   = c1[ACC_W*(7*i + 6) +: ACC_W];
      assign src  = zero ? '0 : here ? ACC_W'(pv) : zc;
      assign cd1[ACC_W*(6*i + j) +: ACC_W] = src + cst;
    end
  end

  // ---- back: b2 (column maximum), b3 (running maximum), b4/b5 (requantise, record) -------
  logic [5:0]           cv2;
  logic [ACC_W*6*M-1:0] cd2;
  logic [5:2]           ble_p, blg_p, bfg_p, bfe_p;
  logic [AW-1:0]        ba2, ba3, ba4, ba5;
  logic [17:0]          bj2, bj3, bj4, bj5;

  always_ff @(posedge clk_i) begin
    if (en) begin
      cv2   <= cv1;
      cd2   <= cd1;
      ble_p <= {ble_p[4:2], (SKIP_K && bfg1) ? (!col_need(badj1, 0) && !col_need(badj1, 2))
                                             : ble1};
      blg_p <= {blg_p[4:2], blg1};
      bfg_p <= {bfg_p[4:2], bfg1};
      bfe_p <= {bfe_p[4:2], bfe1};
      {ba5, ba4, ba3, ba2} <= {ba4, ba3, ba2, {by1, bx1}};
      {bj5, bj4, bj3, bj2} <= {bj4, bj3, bj2, badj1};
    end
  end

  logic         any2;
  logic [ACC_W*M-1:0] best2;
  assign any2 = (cv2 != '0);
  // the maximum of the counted candidates as a tree of 3 levels (pairs, then pairs of those)
  // rather than a chain of 6 compares; no candidate: the most negative value
  function automatic logic [ACC_W:0] max2(input logic [ACC_W:0] a, input logic [ACC_W:0] b);
    // {counts, value}: a counted value beats an uncounted one, else the larger
    if (!b[ACC_W]) return a;
    if (!a[ACC_W]) return b;
    return ($signed(b[ACC_W-1:0]) > $signed(a[ACC_W-1:0])) ? b : a;
  endfunction

  for (genvar i = 0; i < M; i++) begin : g_max6
    logic [ACC_W:0] c [6];
    logic [ACC_W:0] top;
    for (genvar j = 0; j < 6; j++) begin : g_c
      assign c[j] = {cv2[j], cd2[ACC_W*(6*i + j) +: ACC_W]};
    end
    assign top = max2(max2(max2(c[0], c[1]), max2(c[2], c[3])), max2(c[4], c[5]));
    assign best2[ACC_W*i +: ACC_W] = top[ACC_W] ? top[ACC_W-1:0] : {1'b1, {(ACC_W-1){1'b0}}};
  end

  logic [ACC_W*M-1:0] best3, run_q, fin3;
  logic               any3;
  always_ff @(posedge clk_i) begin
    if (en) begin
      best3 <= best2;
      any3  <= any2;
    end
  end

  logic [QW-1:0] q5;
  for (genvar i = 0; i < M; i++) begin : g_run
    logic signed [ACC_W-1:0] b, r, f;
    assign b = best3[ACC_W*i +: ACC_W];
    assign r = run_q[ACC_W*i +: ACC_W];
    // a group's first item (its centre) starts the maximum; no message keeps it
    assign f = bfg_p[3] ? b : (any3 && b > r) ? b : r;
    assign fin3[ACC_W*i +: ACC_W] = f;

    logic [BITS-1:0] q;
    efgcn_requant #(.ACC_W (ACC_W), .MULT (MULT), .SHIFT (SHIFT), .ZP (ZP), .BITS (BITS)) u_rq (
      .clk_i (clk_i),
      .en_i  (en),
      .acc_i (f),
      .q_o   (q)
    );
    assign q5[BITS*i +: BITS] = (q > ZPO) ? q : ZPO;
  end

  always_ff @(posedge clk_i) begin
    if (en && bv_q[3]) run_q <= fin3;
  end

  // the record and the output progress (rows_o: row overlap)
  u_conv_record #(.G (G), .FW (FW), .FQ (QW), .SKIP_V (SKIP_C)) u_rec (
    .clk_i       (clk_i),
    .rst_i       (rst_i),
    .clear_i     (idle),
    .full_i      (empty_q && !idle),
    .step_i      (en && bv_q[5]),
    .le_i        (ble_p[5]),
    .lg_i        (blg_p[5]),
    .fe_i        (bfe_p[5]),
    .addr_i      (ba5),
    .adj_i       (bj5),
    .grp_i       (q5),
    .out_valid_o (out_valid_o),
    .out_ready_i (out_ready_i),
    .out_addr_o  (out_addr_o),
    .out_adj_o   (out_adj_o),
    .out_feat_o  (out_feat_o),
    .rows_o      (rows_o)
  );

  assign pipe_empty = (bv_q == '0) && !out_valid_o && (fv_q == '0);

  logic unused_fd;
  assign unused_fd = ^{bg1, bfe_p[4:2], bfg_p[5], fy4};

endmodule

`resetall
