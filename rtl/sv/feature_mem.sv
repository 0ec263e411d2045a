// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: Channel (cur, prev); test: tb/cocotb/test_feature_mem.py.
//
// Feature memory between two layers: three blocks of DEPTH x WIDTH (paper "Memory
// management", reference-hw §7), with a rotating pointer p = 0, 1, 2:
//
//   block W = p        : the producer writes the temporal channel being built (port A,
//                        read-modify-write or plain writes)
//   block C = p - 1    : the newest complete channel   -> consumer c_cur_o  (port B)
//   block P = p - 2    : the channel before it          -> consumer c_prev_o (port B)
//
// Channel protocol (docs/rtl-interfaces.md):
//   * close (close_valid_i/close_ready_o/close_first_i): the producer's channel in W is
//     complete (every write of it was issued in an earlier cycle). The handshake is the
//     switch: p advances, so W becomes C, C becomes P and the (cleared) old P becomes the
//     new W; ch_valid_o rises with ch_first_o = close_first_i.
//   * done (ch_done_i, a pulse while ch_valid_o): the consumer has finished every read of
//     the channel. ch_valid_o falls and block P, no longer needed, is cleared right away
//     (consumer-driven clear): DEPTH cycles of zero writes on its port A, in parallel with
//     the producer writing W through W's port A. A block that received no producer write
//     since its last clear is all-zero already and is not cleared again (0 cycles).
//   * empty (silence, docs/contracts.md "Silence"): each block has a "written" flag, set by
//     any producer write (p_we_i) while it is W and cleared when its clear starts (reset:
//     all clear). Producers write only existing vertices (adjacency bit 4 set; FM5: cells
//     of existing conv5 vertices), so a closed channel whose block was never written holds
//     no vertex: ch_empty_o = that, for the closed channel C only (ch_valid_o from the
//     close). During an OVERLAP early start (the channel still open) ch_empty_o is 0: the
//     producer opens only on channels it will write, and a consumer sweeping an open
//     channel in full is exact anyway. The consumer may then skip its sweep (O(1) cycles).
//   * close_ready_o = no closed channel waiting (ch_valid_o low, OVERLAP: not counting an
//     early start) && P cleared && init done. A close before that is an
//     overrun (the consumer did not finish the previous channel within the channel period):
//     the producer is held (back-pressure, results stay exact), overrun_o is set (sticky
//     until rst_i) and overrun_cnt_o counts the closes that had to wait (once per close).
//   * first: ch_first_o = the current channel is the first of its segment, so its
//     predecessor is empty; c_prev_o then reads all-zero words whatever block P holds.
//     (A conv must still give missing-predecessor messages zero input terms rather than
//     subtract its zero point from these zero codes: golden sync_conv(prev=None).)
//
// Consumer reads: c_rd_i with c_addr_i, data on c_cur_o/c_prev_o one cycle later, held
// while c_rd_i is low. Producer reads: p_rd_i, data on p_rdata_o one cycle later, in that
// cycle only (a write may change it: block RAM is read-first); a cycle does a read or a
// write (p_we_i wins).
// Row overlap (OVERLAP = 1, efgcn_cfg_pkg::OVERLAP, config suffix -overlap; FM2..FM4): the
// consumer may start channel n while the producer still writes it in W. The producer
// reports p_open_i (it is building a channel in W, from its sweep start until its close
// handshake), p_open_first_i (that channel's first flag) and p_rows_i (rows 0..p_rows_i-1
// of it are complete: every write issued in an earlier cycle, none will follow). Whenever
// no closed channel waits (ch_valid low before: the consumer is done with n-1) and the
// producer is open, ch_valid_o is high with ch_first_o = p_open_first_i: the consumer may
// start. Its reads while the channel is still open (ch_valid_q low) go to cur = W and
// prev = C (n-1); once the close of n rotates the pointer (possibly mid-sweep) they go to
// cur = C and prev = P as usual, the same two channels. ch_rows_o = ROWS once closed, else
// min(p_rows_i, ROWS-1): a consumer reads only complete rows and cannot finish (ch_done_i)
// before the close. The close rules are unchanged (close(n) needs done(n-1) and block P
// cleared), so the triple buffer and the overrun count keep their meaning. With
// OVERLAP = 0 the p_open/p_rows inputs are unused and ch_rows_o is ROWS.
// Reset: the pointer returns to 0 and, for DEPTH cycles (init_o high), all three blocks are
// cleared; close_ready_o is low meanwhile. The producer must not access the memory while
// init_o is high (upstream clears take longer: the neighbourhood matrix has 16x the words);
// an access then sets the sticky error flag init_err_o instead of passing silently.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module feature_mem #(
  parameter int DEPTH = 64,          // words per block (SIZE^2)
  parameter int WIDTH = 82,          // bits per word (18-bit adjacency + BITS*DIM)
  parameter     STYLE = "block",     // efgcn_ram_dp: "block" | "ultra" | "distributed"
  parameter bit OVERLAP = 1'b0,      // 1: early reads of the open channel (see above)
  parameter int ROWS  = 8            // rows per channel (SIZE; DEPTH = ROWS^2 for OVERLAP)
) (
  input  wire logic                     clk_i,
  input  wire logic                     rst_i,

  // producer (block W)
  input  wire logic [$clog2(DEPTH)-1:0] p_addr_i,
  input  wire logic                     p_rd_i,
  output logic      [WIDTH-1:0]         p_rdata_o,
  input  wire logic                     p_we_i,
  input  wire logic [WIDTH-1:0]         p_wdata_i,
  input  wire logic                     close_valid_i,
  output logic                          close_ready_o,
  input  wire logic                     close_first_i,
  input  wire logic                     p_open_i,         // OVERLAP: producer progress
  input  wire logic                     p_open_first_i,
  input  wire logic [$clog2(ROWS+1)-1:0] p_rows_i,

  // consumer (blocks C and P)
  output logic                          ch_valid_o,
  output logic                          ch_first_o,
  output logic      [$clog2(ROWS+1)-1:0] ch_rows_o,      // complete rows of the channel
  output logic                          ch_empty_o,     // closed channel never written
  input  wire logic                     ch_done_i,
  input  wire logic                     c_rd_i,
  input  wire logic [$clog2(DEPTH)-1:0] c_addr_i,
  output logic      [WIDTH-1:0]         c_cur_o,
  output logic      [WIDTH-1:0]         c_prev_o,

  // status
  output logic                          init_o,
  output logic                          init_err_o,
  output logic                          overrun_o,
  output logic      [31:0]              overrun_cnt_o
);

  localparam int AW = $clog2(DEPTH);
  localparam int RW = $clog2(ROWS + 1);
  localparam logic [AW-1:0] LAST = AW'(DEPTH - 1);
  localparam logic [RW-1:0] RMAX = RW'(ROWS);

  initial begin
    if (DEPTH < 2) $fatal(1, "feature_mem: DEPTH must be >= 2, got %0d (%m)", DEPTH);
    if (OVERLAP && (ROWS < 2 || ROWS * ROWS != DEPTH))
      $fatal(1, "feature_mem: OVERLAP needs DEPTH = ROWS^2, got %0d, %0d (%m)", DEPTH, ROWS);
  end

  // ---- control -------------------------------------------------------------------------------
  logic [1:0]    ptr_q;               // block W
  logic          init_q, clr_q, chv_q, first_q, counted_q, ovr_q, ierr_q;
  logic [AW-1:0] clr_addr_q;
  logic [31:0]   ovr_cnt_q;
  logic          switch_go, done_go, blocked, clearing;
  logic [2:0]    wr_q;                // per block: a producer write since its last clear
  logic [1:0]    c_ptr, p_ptr;        // blocks C and P
  logic          p_dirty;

  assign c_ptr   = (ptr_q == 2'd0) ? 2'd2 : ptr_q - 2'd1;
  assign p_ptr   = (ptr_q == 2'd2) ? 2'd0 : ptr_q + 2'd1;
  assign p_dirty = wr_q[p_ptr];

  assign clearing      = init_q || clr_q;
  assign close_ready_o = !init_q && !clr_q && !chv_q;
  assign switch_go     = close_valid_i && close_ready_o;
  assign done_go       = ch_done_i && chv_q;
  assign blocked       = close_valid_i && !close_ready_o && !init_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      ptr_q      <= 2'd0;
      init_q     <= 1'b1;
      clr_q      <= 1'b0;
      clr_addr_q <= '0;
      chv_q      <= 1'b0;
      first_q    <= 1'b0;
      counted_q  <= 1'b0;
      ovr_q      <= 1'b0;
      ovr_cnt_q  <= '0;
      ierr_q     <= 1'b0;
      wr_q       <= '0;
    end else begin
      if (clearing) begin
        clr_addr_q <= (clr_addr_q == LAST) ? '0 : clr_addr_q + AW'(1);
        if (clr_addr_q == LAST) begin
          init_q <= 1'b0;
          clr_q  <= 1'b0;
        end
      end
      if (done_go) begin              // never while clearing: chv_q is low then
        chv_q      <= 1'b0;
        clr_q      <= p_dirty;        // a clean block P is all-zero already
        clr_addr_q <= '0;
        wr_q[p_ptr] <= 1'b0;
      end
      if (p_we_i && !init_q) wr_q[ptr_q] <= 1'b1;
      if (switch_go) begin
        ptr_q     <= (ptr_q == 2'd2) ? 2'd0 : ptr_q + 2'd1;
        chv_q     <= 1'b1;
        first_q   <= close_first_i;
        counted_q <= 1'b0;
      end
      if (blocked && !counted_q) begin
        counted_q <= 1'b1;
        ovr_q     <= 1'b1;
        ovr_cnt_q <= ovr_cnt_q + 32'd1;
      end
      if (init_q && (p_rd_i || p_we_i)) ierr_q <= 1'b1;
    end
  end

  // early: no closed channel waits, so a consumer read targets the producer's open channel
  logic early;
  assign early = OVERLAP && !chv_q;

  assign ch_valid_o    = chv_q || (early && p_open_i && !init_q);
  assign ch_first_o    = early ? p_open_first_i : first_q;
  assign ch_empty_o    = chv_q && !wr_q[c_ptr];
  assign ch_rows_o     = !early ? RMAX : (p_rows_i >= RMAX) ? RMAX - RW'(1) : p_rows_i;
  assign init_o        = init_q;
  assign init_err_o    = ierr_q;
  assign overrun_o     = ovr_q;
  assign overrun_cnt_o = ovr_cnt_q;

  // ---- blocks --------------------------------------------------------------------------------
  logic [WIDTH-1:0] a_rdata [3];
  logic [WIDTH-1:0] b_rdata [3];

  for (genvar i = 0; i < 3; i++) begin : g_blk
    localparam logic [1:0] W_PTR = 2'(i);            // p when this block is W
    localparam logic [1:0] P_PTR = 2'((i + 2) % 3);  // p when this block is P
    logic is_w, zero_it, a_en, a_we;
    logic [AW-1:0] a_addr;
    logic [WIDTH-1:0] a_wdata;

    assign is_w    = (ptr_q == W_PTR);
    assign zero_it = init_q || (clr_q && ptr_q == P_PTR);
    assign a_en    = zero_it || (is_w && (p_rd_i || p_we_i));
    assign a_we    = zero_it || (is_w && p_we_i);
    assign a_addr  = zero_it ? clr_addr_q : p_addr_i;
    assign a_wdata = zero_it ? '0 : p_wdata_i;

    efgcn_ram_dp #(
      .DEPTH (DEPTH),
      .WIDTH (WIDTH),
      .STYLE (STYLE)
    ) u_ram (
      .clk_i     (clk_i),
      .a_en_i    (a_en),
      .a_we_i    (a_we),
      .a_addr_i  (a_addr),
      .a_wdata_i (a_wdata),
      .a_rdata_o (a_rdata[i]),
      .b_en_i    (c_rd_i),
      .b_addr_i  (c_addr_i),
      .b_rdata_o (b_rdata[i])
    );
  end

  // Roles at the read: open channel (early) cur = W, prev = C; closed cur = C, prev = P.
  logic [1:0] cur_sel, prev_sel;
  logic       p_take, prev_zero_q;
  assign cur_sel  = early ? ptr_q : c_ptr;
  assign prev_sel = early ? c_ptr : p_ptr;
  assign p_take   = p_rd_i && !p_we_i;

  always_ff @(posedge clk_i) begin
    if (c_rd_i) prev_zero_q <= early ? p_open_first_i : first_q;
  end

  // STYLE is untyped (Icarus 11 has no `parameter string`): zero-extended against the longer
  // literal, which keeps the comparison exact
  /* verilator lint_off WIDTHEXPAND */
  if (STYLE == "distributed") begin : g_out_reg
    // asynchronous block reads: mux by the roles now, then one register per output
    // (3 x WIDTH flip-flops, where per-block read registers would take 6 x WIDTH)
    logic [WIDTH-1:0] p_q, cur_q, prev_q;
    always_ff @(posedge clk_i) begin
      if (p_take) p_q <= a_rdata[ptr_q];
      if (c_rd_i) begin
        cur_q  <= b_rdata[cur_sel];
        prev_q <= b_rdata[prev_sel];
      end
    end
    assign p_rdata_o = p_q;
    assign c_cur_o   = cur_q;
    assign c_prev_o  = prev_zero_q ? '0 : prev_q;
  end else begin : g_out_mux
    /* verilator lint_on WIDTHEXPAND */
    // registered block reads: the role selects are registered with the reads, so the data
    // mux matches the read's cycle
    logic [1:0] p_sel_q, cur_sel_q, prev_sel_q;
    always_ff @(posedge clk_i) begin
      if (p_take) p_sel_q <= ptr_q;
      if (c_rd_i) begin
        cur_sel_q  <= cur_sel;
        prev_sel_q <= prev_sel;
      end
    end
    always_comb begin
      p_rdata_o = a_rdata[0];
      c_cur_o   = b_rdata[0];
      c_prev_o  = b_rdata[0];
      for (int i = 1; i < 3; i++) begin
        if (p_sel_q == 2'(i))    p_rdata_o = a_rdata[i];
        if (cur_sel_q == 2'(i))  c_cur_o   = b_rdata[i];
        if (prev_sel_q == 2'(i)) c_prev_o  = b_rdata[i];
      end
      if (prev_zero_q) c_prev_o = '0;
    end
  end

endmodule

`resetall
