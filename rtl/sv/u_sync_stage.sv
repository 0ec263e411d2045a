// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: sync_conv (+ pool_channels); test: tb/cocotb/test_efgcn_top.py.
//
// u_sync_stage: one synchronous layer L (2..5) of EFGCN: its input feature memory FM(L-1),
// the channel-driven conv L, and after conv3 / conv5 the pool (pool2 2x2x2 / final pool
// P_OUT), writing into the producer port of the next feature memory (efgcn_top's links).
// Its parts have their own tests: test_feature_mem.py, test_u_sync_conv.py, test_u_sync_pool.py.
//
//   s_* (FM(L-1) producer port) -> feature_mem FM(L-1) -> u_sync_conv conv L
//     -> [u_sync_pool: L = 3 pool2 (adjacency kept), L = 5 final pool (features only)]
//     -> m_* (producer port of FM L; m_init_i: that memory is in its reset clear)
//
// Every per-layer value comes from the generated packages' layer tables (efgcn.hwgen:
// L_*, FM_*, entry l = layer l) and the weight file names WFILE<l> (string parameters:
// yosys-slang's $readmemh takes no slice of a packed table). Schedules (efgcn_cfg_pkg): SKIP_EMPTY for every conv;
// OVERLAP for conv3..5 and FM2..FM4 (FM1 is written event by event, so conv2 reads it only
// once closed). The conv's records wait while the next memory clears (m_init_i), as the
// pools' inputs do: nothing reaches a memory during its clear. Overrun: FM(L-1)'s count is
// conv L's (overrun_cnt_o, efgcn.regmap OVERRUN_CONV<L>).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_sync_stage
  import efgcn_cfg_pkg::*;
  import efgcn_params_pkg::*;
#(
  parameter int L = 2                                // conv layer, 2..5
) (
  input  wire logic                                  clk_i,
  input  wire logic                                  rst_i,

  // FM(L-1) producer port (the event half or the stage before)
  input  wire logic [2*$clog2(L_SIZE[32*L +: 32])-1:0] s_addr_i,
  input  wire logic                                  s_rd_i,
  output logic      [FM_WIDTH[32*(L-1) +: 32]-1:0]    s_rdata_o,
  input  wire logic                                  s_we_i,
  input  wire logic [FM_WIDTH[32*(L-1) +: 32]-1:0]    s_wdata_i,
  input  wire logic                                  s_close_valid_i,
  output logic                                       s_close_ready_o,
  input  wire logic                                  s_close_first_i,
  input  wire logic                                  s_open_i,
  input  wire logic                                  s_open_first_i,
  input  wire logic [$clog2(L_SIZE[32*L +: 32]+1)-1:0] s_rows_i,
  output logic                                       s_init_o,

  // producer port of the next feature memory (FM L)
  output logic      [2*$clog2(L_SIZE[32*L +: 32] / ((L == 3) ? 2 : (L == 5) ? P_OUT : 1))-1:0]
                                                     m_addr_o,
  output logic                                       m_rd_o,
  input  wire logic [FM_WIDTH[32*L +: 32]-1:0]        m_rdata_i,
  output logic                                       m_we_o,
  output logic      [FM_WIDTH[32*L +: 32]-1:0]        m_wdata_o,
  output logic                                       m_close_valid_o,
  input  wire logic                                  m_close_ready_i,
  output logic                                       m_close_first_o,
  output logic                                       m_open_o,
  output logic                                       m_open_first_o,
  output logic      [$clog2(L_SIZE[32*L +: 32] / ((L == 3) ? 2 : (L == 5) ? P_OUT : 1)+1)-1:0]
                                                     m_rows_o,
  input  wire logic                                  m_init_i,

  // status (efgcn_top: idle, internal error, OVERRUN_CONV<L>)
  output logic                                       busy_o,
  output logic                                       err_o,
  output logic      [31:0]                           overrun_cnt_o
);

  localparam int  G       = L_SIZE[32*L +: 32];       // graph SIZE of conv L
  localparam int  FACTOR  = (L == 3) ? 2 : (L == 5) ? P_OUT : 1;
  localparam bit  POOL    = (L == 3) || (L == 5);     // the final pool also drops adjacency
  localparam int  DIM     = L_DIM[32*L +: 32];
  localparam int  BITS    = L_BITS[32*L +: 32];
  localparam int  BITS_IN = L_BITS[32*(L-1) +: 32];
  localparam bit  OV      = (L == 2) ? 1'b0 : OVERLAP;
  localparam int  WI      = FM_WIDTH[32*(L-1) +: 32];

  initial begin
    if (L < 2 || L > 5)
      $fatal(1, "u_sync_stage: L must be 2..5, got %0d (%m)", L);
    if (FM_DEPTH[32*(L-1) +: 32] != G * G || WI != 18 + BITS_IN * L_IN_DIM[32*L +: 32] ||
        FM_WIDTH[32*L +: 32] != 18 * (L == 5 ? 0 : 1) + BITS * DIM)
      $fatal(1, "u_sync_stage: feature memories do not match layer %0d (%m)", L);
  end

  // ---- FM(L-1) -> conv L -----------------------------------------------------------------
  logic                        ch_valid, ch_first, ch_empty, ch_done, c_rd, fm_init, fm_ierr,
                               fm_ovf;
  logic [2*$clog2(G)-1:0]      c_addr;
  logic [WI-1:0]               c_cur, c_prev;
  logic [$clog2(G+1)-1:0]      ch_rows;

  feature_mem #(
    .DEPTH   (FM_DEPTH[32*(L-1) +: 32]),
    .WIDTH   (WI),
    .STYLE   (FM_ULTRA[L-1] ? "ultra" : "block"),
    .OVERLAP (OV),
    .ROWS    (G)
  ) u_fm (
    .clk_i          (clk_i),
    .rst_i          (rst_i),
    .p_addr_i       (s_addr_i),
    .p_rd_i         (s_rd_i),
    .p_rdata_o      (s_rdata_o),
    .p_we_i         (s_we_i),
    .p_wdata_i      (s_wdata_i),
    .close_valid_i  (s_close_valid_i),
    .close_ready_o  (s_close_ready_o),
    .close_first_i  (s_close_first_i),
    .p_open_i       (s_open_i),
    .p_open_first_i (s_open_first_i),
    .p_rows_i       (s_rows_i),
    .ch_valid_o     (ch_valid),
    .ch_first_o     (ch_first),
    .ch_rows_o      (ch_rows),
    .ch_empty_o     (ch_empty),
    .ch_done_i      (ch_done),
    .c_rd_i         (c_rd),
    .c_addr_i       (c_addr),
    .c_cur_o        (c_cur),
    .c_prev_o       (c_prev),
    .init_o         (fm_init),
    .init_err_o     (fm_ierr),
    .overrun_o      (fm_ovf),
    .overrun_cnt_o  (overrun_cnt_o)
  );
  assign s_init_o = fm_init;

  logic                   r_valid, r_ready, r_cv, r_cr, r_cf, r_open, r_ofirst, c_busy;
  logic [2*$clog2(G)-1:0] r_addr;
  logic [17:0]            r_adj;
  logic [BITS*DIM-1:0]    r_feat;
  logic [$clog2(G+1)-1:0] r_rows;

  if (PROJECT) begin : g_conv              // -proj: by projection (u_proj_conv)
    u_proj_conv #(
      .G       (G),
      .IN_DIM  (L_IN_DIM[32*L +: 32]),
      .DIM     (DIM),
      .BITS_IN (BITS_IN),
      .BITS    (BITS),
      .M       (L_M[32*L +: 32]),
      .ACC_W   (L_ACC_W[32*L +: 32]),
      .MULT    (L_MULT[64*L +: 64]),
      .SHIFT   (L_SHIFT[32*L +: 32]),
      .ZP_IN   (L_ZP[32*(L-1) +: 32]),
      .ZP      (L_ZP[32*L +: 32]),
      .PFILE   ((L == 2) ? PFILE2 : (L == 3) ? PFILE3 : (L == 4) ? PFILE4 : PFILE5),
      .CFILE   ((L == 2) ? CFILE2 : (L == 3) ? CFILE3 : (L == 4) ? CFILE4 : CFILE5),
      .SKIP    (SKIP_EMPTY),
      .OVERLAP (OV)
    ) u_conv (
      .clk_i         (clk_i),
      .rst_i         (rst_i),
      .in_valid_i    (ch_valid),
      .in_first_i    (ch_first),
      .in_empty_i    (ch_empty),
      .in_done_o     (ch_done),
      .rd_o          (c_rd),
      .rd_addr_o     (c_addr),
      .rd_cur_i      (c_cur),
      .rd_prev_i     (c_prev),
      .in_rows_i     (ch_rows),
      .out_valid_o   (r_valid),
      .out_ready_i   (r_ready),
      .out_addr_o    (r_addr),
      .out_adj_o     (r_adj),
      .out_feat_o    (r_feat),
      .close_valid_o (r_cv),
      .close_ready_i (r_cr),
      .close_first_o (r_cf),
      .open_o        (r_open),
      .open_first_o  (r_ofirst),
      .rows_o        (r_rows),
      .busy_o        (c_busy)
    );
  end else begin : g_conv
    u_sync_conv #(
      .G       (G),
      .IN_DIM  (L_IN_DIM[32*L +: 32]),
      .DIM     (DIM),
      .BITS_IN (BITS_IN),
      .BITS    (BITS),
      .M       (L_M[32*L +: 32]),
      .ACC_W   (L_ACC_W[32*L +: 32]),
      .MULT    (L_MULT[64*L +: 64]),
      .SHIFT   (L_SHIFT[32*L +: 32]),
      .ZP_IN   (L_ZP[32*(L-1) +: 32]),
      .ZP      (L_ZP[32*L +: 32]),
      .POS     (L_POS[18*L +: 18]),
      .DTC     (L_DTC[18*L +: 18]),
      .WFILE   ((L == 2) ? WFILE2 : (L == 3) ? WFILE3 : (L == 4) ? WFILE4 : WFILE5),
      .SKIP    (SKIP_EMPTY),
      .PAIR    (L_PAIR[L]),
      .OVERLAP (OV)
    ) u_conv (
      .clk_i         (clk_i),
      .rst_i         (rst_i),
      .in_valid_i    (ch_valid),
      .in_first_i    (ch_first),
      .in_empty_i    (ch_empty),
      .in_done_o     (ch_done),
      .rd_o          (c_rd),
      .rd_addr_o     (c_addr),
      .rd_cur_i      (c_cur),
      .rd_prev_i     (c_prev),
      .in_rows_i     (ch_rows),
      .out_valid_o   (r_valid),
      .out_ready_i   (r_ready),
      .out_addr_o    (r_addr),
      .out_adj_o     (r_adj),
      .out_feat_o    (r_feat),
      .close_valid_o (r_cv),
      .close_ready_i (r_cr),
      .close_first_o (r_cf),
      .open_o        (r_open),
      .open_first_o  (r_ofirst),
      .rows_o        (r_rows),
      .busy_o        (c_busy)
    );
  end

  // ---- conv L -> FM L: plain writes into the cleared block, or the pool's RMW ------------
  if (POOL) begin : g_pool
    logic p_ready, p_aerr;

    u_sync_pool #(
      .G_IN   (G),
      .FACTOR (FACTOR),
      .BITS   (BITS),
      .DIM    (DIM),
      .ADJ    ((L == 5) ? 0 : 1)
    ) u_pool (
      .clk_i           (clk_i),
      .rst_i           (rst_i),
      .s_valid_i       (r_valid && !m_init_i),
      .s_ready_o       (p_ready),
      .s_addr_i        (r_addr),
      .s_adj_i         (r_adj),
      .s_feat_i        (r_feat),
      .s_close_valid_i (r_cv),
      .s_close_ready_o (r_cr),
      .s_close_first_i (r_cf),
      .s_open_i        (r_open),
      .s_open_first_i  (r_ofirst),
      .s_rows_i        (r_rows),
      .mem_addr_o      (m_addr_o),
      .mem_rd_o        (m_rd_o),
      .mem_rdata_i     (m_rdata_i),
      .mem_we_o        (m_we_o),
      .mem_wdata_o     (m_wdata_o),
      .close_valid_o   (m_close_valid_o),
      .close_ready_i   (m_close_ready_i),
      .close_first_o   (m_close_first_o),
      .open_o          (m_open_o),
      .open_first_o    (m_open_first_o),
      .rows_o          (m_rows_o),
      .align_err_o     (p_aerr)
    );
    assign r_ready = p_ready && !m_init_i;
    assign busy_o  = c_busy || r_valid || ch_valid || fm_init || m_close_valid_o || !p_ready;
    assign err_o   = fm_ierr || p_aerr;
  end else begin : g_plain
    assign r_ready         = !m_init_i;
    assign m_addr_o        = r_addr;
    assign m_rd_o          = 1'b0;
    assign m_we_o          = r_valid && !m_init_i;
    assign m_wdata_o       = {r_feat, r_adj};
    assign m_close_valid_o = r_cv;
    assign r_cr            = m_close_ready_i;
    assign m_close_first_o = r_cf;
    assign m_open_o        = r_open;
    assign m_open_first_o  = r_ofirst;
    assign m_rows_o        = r_rows;
    assign busy_o          = c_busy || r_valid || ch_valid || fm_init;
    assign err_o           = fm_ierr;

    logic unused_plain;
    assign unused_plain = ^m_rdata_i;
  end

  logic unused_ok;
  assign unused_ok = fm_ovf;   // sticky flag; the count is what efgcn_top reports

endmodule

`resetall
