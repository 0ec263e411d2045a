// SPDX-License-Identifier: MIT
//
// efgcn_top: the whole EFGCN accelerator core (docs/rtl-interfaces.md "efgcn_top"), one clock,
// synchronous active-high reset; the Vivado wrapper (rtl/wrap/efgcn_ip_wrap.v) adds AXI-Lite
// and aresetn. Parameterised only by the generated packages (efgcn_cfg_pkg, efgcn_params_pkg)
// and the weight files conv<l>_w.mem (efgcn.hwgen), read by name from the working directory.
//
//   s_axis (64-bit beats: EVENT / ADVANCE / RESET, contracts §2)
//     -> u_generate_graph  normalise, input FIFO, neighbourhood matrix, CLOSE/RESET tokens
//     -> u_async_conv      conv1, event by event
//     -> u_maxpool         pool1 4x4x4, read-modify-write into FM1 (block being written)
//     -> FM1 -> u_sync_conv conv2 -> FM2 -> u_sync_conv conv3 -> u_sync_pool pool2 2x2x2
//     -> FM3 -> u_sync_conv conv4 -> FM4 -> u_sync_conv conv5 -> u_sync_pool final (P_OUT)
//     -> FM5 (16 cells) -> out_serialise -> m_axis (one burst of 2*DIM5 beats per grid, tlast)
//
// Schedule options (efgcn_cfg_pkg, config suffixes; outputs identical in every mode):
// SKIP_EMPTY (-skip): conv2..5 spend 1 cycle on an absent vertex instead of 9*DIM/M.
// OVERLAP (-overlap): conv3, conv4, conv5 start a channel while its producer still builds it
// (FM2: conv2 -> conv3, FM3: pool2 -> conv4, FM4: conv4 -> conv5), reading only rows the
// producer finished (open/first/rows progress, feature_mem "row overlap"). FM1 (event-driven
// pool1) and FM5 (final pool -> output) keep the close-then-read schedule.
//
// Every feature_mem (FM1..FM5) is triple-buffered with the channel handshake of
// feature_mem.sv: a producer's close waits (back-pressure, never overwrite) until its
// consumer has finished the channel before last; such a wait is an overrun of the consumer
// (it did not finish within one channel period) and is counted: FMn's count is the overrun
// of the stage that reads FMn (FM1 -> conv2, ..., FM4 -> conv5, FM5 -> output). Output
// back-pressure on m_axis therefore holds the whole chain and, once the input FIFO is full,
// s_axis_tready; nothing is dropped anywhere. A context RESET is handled by the event half
// (flush to the end of the output period, NM clear); it reaches the sync half only as the
// `first` flag of the next channel (no predecessor), so the feature memories need no clear
// of their own (each block is cleared before it is written again).
//
// Register port: word address reg_addr_i; reg_rd_i -> reg_rdata_o the next cycle; reg_wr_i
// with reg_wdata_i writes. The map is efgcn.regmap (REG_*, CNT_*, CTRL_* of efgcn_cfg_pkg;
// table in docs/rtl-interfaces.md); efgcn_axil_regs answers SLVERR outside it:
//   ID, CONFIG {BETA_W[3:0], II[7:0], DIM5[11:0], 8'b0};
//   12 status counters, 64-bit, LO/HI word pairs from REG_CNT_BASE in CNT_* order: EVENTS_IN,
//        REFUSED_MALFORMED/SENSOR/BACKWARDS, CHANNELS_CLOSED, GRIDS_OUT, RESETS,
//        OVERRUN_CONV2..5, OVERRUN_OUT (closes that had to wait). The words read a shadow
//        that CTRL_SNAPSHOT fills from all live counters in one edge;
//   OVERRUN_FLAGS (sticky; bit l-2 = conv l late, bit 4 = output; CTRL bit 0 clears);
//   STATUS: bit 0 idle (nothing in flight: every stream and channel handshake quiet,
//        no sweep running, the output drained, and no input beat taken for IDLE_QUIET
//        cycles, which covers the event half's internal latency and its NM clear after a
//        RESET), bit 1 input back-pressured (s_axis_tready low), bit 2 internal error
//        (sticky: a feature memory accessed during its reset clear, or a pool2/final-pool
//        group that did not start on an output-period boundary; never expected);
//   CTRL (write only, reads 0): CLEAR_OVERRUN_FLAGS, SNAPSHOT, CLEAR_COUNTERS (live and
//        shadow to 0), PRESET_COUNTERS (live and shadow to CNT_PRESET);
//   CNT_PRESET_LO/HI (read/write). Unmapped words read 0.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_top
  import efgcn_cfg_pkg::*;
  import efgcn_params_pkg::*;
(
  input  wire logic        clk_i,
  input  wire logic        rst_i,

  input  wire logic [63:0] s_axis_tdata,
  input  wire logic        s_axis_tvalid,
  output logic             s_axis_tready,

  output logic [63:0]      m_axis_tdata,
  output logic             m_axis_tvalid,
  input  wire logic        m_axis_tready,
  output logic             m_axis_tlast,

  input  wire logic [5:0]  reg_addr_i,
  input  wire logic        reg_rd_i,
  output logic [31:0]      reg_rdata_o,
  input  wire logic        reg_wr_i,
  input  wire logic [31:0] reg_wdata_i
);

  localparam int A1 = 2 * $clog2(SIZE2);        // FM1/FM2 address (SIZE2 = SIZE3 = BETA/4)
  localparam int A3 = 2 * $clog2(SIZE4);        // FM3/FM4 address (BETA/8)
  localparam int W1 = 18 + BITS1 * DIM1;
  localparam int W2 = 18 + BITS2 * DIM2;
  localparam int W3 = 18 + BITS3 * DIM3;
  localparam int W4 = 18 + BITS4 * DIM4;
  localparam int W5 = BITS5 * DIM5;
  localparam int IDLE_QUIET = BETA * BETA / 2 + 4 * II + 64;
  localparam int QW = $clog2(IDLE_QUIET + 1);

  initial begin
    if (FM1_DEPTH != (1 << A1) || FM2_DEPTH != (1 << A1) || FM3_DEPTH != (1 << A3) ||
        FM4_DEPTH != (1 << A3) || FM5_DEPTH != 16)
      $fatal(1, "efgcn_top: feature memory depths do not match the graph sizes (%m)");
    if (FM1_WIDTH != W1 || FM2_WIDTH != W2 || FM3_WIDTH != W3 || FM4_WIDTH != W4 ||
        FM5_WIDTH != W5)
      $fatal(1, "efgcn_top: feature memory widths do not match the layers (%m)");
    if (SIZE3 != SIZE2 || SIZE5 != SIZE4 || SIZE2 != 2 * SIZE4 || SIZE5 != 4 * P_OUT)
      $fatal(1, "efgcn_top: graph sizes %0d/%0d/%0d/%0d, P_OUT %0d are inconsistent (%m)",
             SIZE2, SIZE3, SIZE4, SIZE5, P_OUT);
    if (REGMAP_ADDR_W != 6 || CNT_W != 64 || REG_CNT_BASE % 2 != 0)
      $fatal(1, "efgcn_top: register map (efgcn.regmap) does not fit the 6-bit port (%m)");
  end

  // ==== event half ===========================================================================
  logic                  g_valid, g_ready, g_p;
  logic [1:0]            g_kind;
  logic [BETA_W-1:0]     g_x, g_y;
  logic [TICK_BITS-1:0]  g_tick;
  logic [4*N_SLOTS-1:0]  g_slots;
  logic [31:0]           cnt_events, cnt_ref_mal, cnt_ref_sen, cnt_ref_bwd, cnt_closes,
                         cnt_resets;

  u_generate_graph u_gg (
    .clk_i                 (clk_i),
    .rst_i                 (rst_i),
    .s_axis_tdata          (s_axis_tdata),
    .s_axis_tvalid         (s_axis_tvalid),
    .s_axis_tready         (s_axis_tready),
    .tok_valid             (g_valid),
    .tok_ready             (g_ready),
    .tok_kind              (g_kind),
    .tok_x                 (g_x),
    .tok_y                 (g_y),
    .tok_tick              (g_tick),
    .tok_p                 (g_p),
    .tok_slots             (g_slots),
    .cnt_events            (cnt_events),
    .cnt_refused_malformed (cnt_ref_mal),
    .cnt_refused_sensor    (cnt_ref_sen),
    .cnt_refused_backwards (cnt_ref_bwd),
    .cnt_closes            (cnt_closes),
    .cnt_resets            (cnt_resets)
  );

  logic                  c_valid, c_ready, c_p;
  logic [1:0]            c_kind;
  logic [BETA_W-1:0]     c_x, c_y;
  logic [TICK_BITS-1:0]  c_tick;
  logic [4*N_SLOTS-1:0]  c_slots;
  logic [BITS1*DIM1-1:0] c_feat;

  u_async_conv u_conv1 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .s_tok_valid_i (g_valid),
    .s_tok_ready_o (g_ready),
    .s_tok_kind_i  (g_kind),
    .s_tok_x_i     (g_x),
    .s_tok_y_i     (g_y),
    .s_tok_tick_i  (g_tick),
    .s_tok_p_i     (g_p),
    .s_tok_slots_i (g_slots),
    .m_tok_valid_o (c_valid),
    .m_tok_ready_i (c_ready),
    .m_tok_kind_o  (c_kind),
    .m_tok_x_o     (c_x),
    .m_tok_y_o     (c_y),
    .m_tok_tick_o  (c_tick),
    .m_tok_p_o     (c_p),
    .m_tok_slots_o (c_slots),
    .m_tok_feat_o  (c_feat)
  );

  logic [A1-1:0] p1_addr;
  logic          p1_rd, p1_we, p1_cv, p1_cr, p1_cf;
  logic [W1-1:0] p1_rdata, p1_wdata;

  u_maxpool #(
    .MODE (1)
  ) u_pool1 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .s_tok_valid_i (c_valid),
    .s_tok_ready_o (c_ready),
    .s_tok_kind_i  (c_kind),
    .s_tok_x_i     (c_x),
    .s_tok_y_i     (c_y),
    .s_tok_tick_i  (c_tick),
    .s_tok_p_i     (c_p),
    .s_tok_slots_i (c_slots),
    .s_tok_feat_i  (c_feat),
    .mem_addr_o    (p1_addr),
    .mem_rd_o      (p1_rd),
    .mem_rdata_i   (p1_rdata),
    .mem_we_o      (p1_we),
    .mem_wdata_o   (p1_wdata),
    .close_valid_o (p1_cv),
    .close_ready_i (p1_cr),
    .close_first_o (p1_cf)
  );

  // ==== sync half ============================================================================
  // Per feature memory n: consumer side chv/chf/done/crd, status. One scalar per port
  // connection: Icarus 11 mis-drives unpacked-array elements and bit-selects of one vector
  // that several output ports drive (conv2 then never saw its memory reads).
  logic          fm1_init, fm2_init, fm3_init, fm4_init, fm5_init;
  logic          fm1_ierr, fm2_ierr, fm3_ierr, fm4_ierr, fm5_ierr;
  logic          fm1_chv, fm2_chv, fm3_chv, fm4_chv, fm5_chv;
  // closed channel never written (no vertex): the conv skips its sweep (O(1), "Silence")
  logic          fm1_empty, fm2_empty, fm3_empty, fm4_empty, fm5_empty;
  logic          fm1_chf, fm2_chf, fm3_chf, fm4_chf, fm5_chf;
  logic          fm1_done, fm2_done, fm3_done, fm4_done, fm5_done;
  logic          fm1_crd, fm2_crd, fm3_crd, fm4_crd, fm5_crd;
  logic          fm1_ovf, fm2_ovf, fm3_ovf, fm4_ovf, fm5_ovf;
  logic [31:0]   fm_ovr1, fm_ovr2, fm_ovr3, fm_ovr4, fm_ovr5;
  logic [159:0]  fm_ovr;             // count n at [32*(n-1) +: 32]
  // row-overlap progress (complete rows) per producer and memory
  localparam int R1 = $clog2(SIZE2 + 1);
  localparam int R3 = $clog2(SIZE4 + 1);
  logic [R1-1:0] fm1_rows, fm2_rows, c2_rows, c3_rows;
  logic [R3-1:0] fm3_rows, fm4_rows, p2_rows, c4_rows, c5_rows;
  logic [2:0]    fm5_rows, pf_rows;
  logic          c2_open, c2_ofirst, c3_open, c3_ofirst, p2_open, p2_ofirst, c4_open,
                 c4_ofirst, c5_open, c5_ofirst, pf_open, pf_ofirst;
  assign fm_ovr = {fm_ovr5, fm_ovr4, fm_ovr3, fm_ovr2, fm_ovr1};

  // ---- FM1: pool1 -> conv2 -------------------------------------------------------------------
  logic [A1-1:0] fm1_caddr;
  logic [W1-1:0] fm1_cur, fm1_prev;

  feature_mem #(
    .DEPTH (FM1_DEPTH),
    .WIDTH (FM1_WIDTH),
    .STYLE   (FM1_STYLE),
    .OVERLAP (1'b0),
    .ROWS    (SIZE2)
  ) u_fm1 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .p_addr_i      (p1_addr),
    .p_rd_i        (p1_rd),
    .p_rdata_o     (p1_rdata),
    .p_we_i        (p1_we),
    .p_wdata_i     (p1_wdata),
    .close_valid_i (p1_cv),
    .close_ready_o (p1_cr),
    .close_first_i (p1_cf),
    .p_open_i      (1'b0),
    .p_open_first_i (1'b0),
    .p_rows_i      ('0),
    .ch_valid_o    (fm1_chv),
    .ch_first_o    (fm1_chf),
    .ch_rows_o     (fm1_rows),
    .ch_empty_o    (fm1_empty),
    .ch_done_i     (fm1_done),
    .c_rd_i        (fm1_crd),
    .c_addr_i      (fm1_caddr),
    .c_cur_o       (fm1_cur),
    .c_prev_o      (fm1_prev),
    .init_o        (fm1_init),
    .init_err_o    (fm1_ierr),
    .overrun_o     (fm1_ovf),
    .overrun_cnt_o (fm_ovr1)
  );

  // ---- conv2 -> FM2 (records are plain writes into the cleared block) -----------------------
  logic                  c2_v, c2_cv, c2_cr, c2_cf, c2_busy;
  logic [A1-1:0]         c2_addr;
  logic [17:0]           c2_adj;
  logic [BITS2*DIM2-1:0] c2_feat;

  u_sync_conv #(
    .G       (SIZE2),
    .IN_DIM  (IN_DIM2),
    .DIM     (DIM2),
    .BITS_IN (BITS1),
    .BITS    (BITS2),
    .M       (M2),
    .ACC_W   (ACC_W2),
    .MULT    (MULT2),
    .SHIFT   (SHIFT2),
    .ZP_IN   (ZP1),
    .ZP      (ZP2),
    .POS     (POS2),
    .DTC     (DTC2),
    .WFILE   ("conv2_w.mem"),
    .SKIP    (SKIP_EMPTY),
    .OVERLAP (1'b0)
  ) u_conv2 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (fm1_chv),
    .in_first_i    (fm1_chf),
    .in_empty_i    (fm1_empty),
    .in_done_o     (fm1_done),
    .rd_o          (fm1_crd),
    .rd_addr_o     (fm1_caddr),
    .rd_cur_i      (fm1_cur),
    .rd_prev_i     (fm1_prev),
    .in_rows_i     (fm1_rows),
    .out_valid_o   (c2_v),
    .out_ready_i   (!fm2_init),
    .out_addr_o    (c2_addr),
    .out_adj_o     (c2_adj),
    .out_feat_o    (c2_feat),
    .close_valid_o (c2_cv),
    .close_ready_i (c2_cr),
    .close_first_o (c2_cf),
    .open_o        (c2_open),
    .open_first_o  (c2_ofirst),
    .rows_o        (c2_rows),
    .busy_o        (c2_busy)
  );

  logic [A1-1:0] fm2_caddr;
  logic [W2-1:0] fm2_cur, fm2_prev, fm2_prd;

  feature_mem #(
    .DEPTH (FM2_DEPTH),
    .WIDTH (FM2_WIDTH),
    .STYLE   (FM2_STYLE),
    .OVERLAP (OVERLAP),
    .ROWS    (SIZE3)
  ) u_fm2 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .p_addr_i      (c2_addr),
    .p_rd_i        (1'b0),
    .p_rdata_o     (fm2_prd),
    .p_we_i        (c2_v && !fm2_init),
    .p_wdata_i     ({c2_feat, c2_adj}),
    .close_valid_i (c2_cv),
    .close_ready_o (c2_cr),
    .close_first_i (c2_cf),
    .p_open_i      (c2_open),
    .p_open_first_i (c2_ofirst),
    .p_rows_i      (c2_rows),
    .ch_valid_o    (fm2_chv),
    .ch_first_o    (fm2_chf),
    .ch_rows_o     (fm2_rows),
    .ch_empty_o    (fm2_empty),
    .ch_done_i     (fm2_done),
    .c_rd_i        (fm2_crd),
    .c_addr_i      (fm2_caddr),
    .c_cur_o       (fm2_cur),
    .c_prev_o      (fm2_prev),
    .init_o        (fm2_init),
    .init_err_o    (fm2_ierr),
    .overrun_o     (fm2_ovf),
    .overrun_cnt_o (fm_ovr2)
  );

  // ---- conv3 -> pool2 -> FM3 -----------------------------------------------------------------
  logic                  c3_v, c3_r, c3_cv, c3_cr, c3_cf, c3_busy;
  logic [A1-1:0]         c3_addr;
  logic [17:0]           c3_adj;
  logic [BITS3*DIM3-1:0] c3_feat;

  u_sync_conv #(
    .G       (SIZE3),
    .IN_DIM  (IN_DIM3),
    .DIM     (DIM3),
    .BITS_IN (BITS2),
    .BITS    (BITS3),
    .M       (M3),
    .ACC_W   (ACC_W3),
    .MULT    (MULT3),
    .SHIFT   (SHIFT3),
    .ZP_IN   (ZP2),
    .ZP      (ZP3),
    .POS     (POS3),
    .DTC     (DTC3),
    .WFILE   ("conv3_w.mem"),
    .SKIP    (SKIP_EMPTY),
    .OVERLAP (OVERLAP)
  ) u_conv3 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (fm2_chv),
    .in_first_i    (fm2_chf),
    .in_empty_i    (fm2_empty),
    .in_done_o     (fm2_done),
    .rd_o          (fm2_crd),
    .rd_addr_o     (fm2_caddr),
    .rd_cur_i      (fm2_cur),
    .rd_prev_i     (fm2_prev),
    .in_rows_i     (fm2_rows),
    .out_valid_o   (c3_v),
    .out_ready_i   (c3_r),
    .out_addr_o    (c3_addr),
    .out_adj_o     (c3_adj),
    .out_feat_o    (c3_feat),
    .close_valid_o (c3_cv),
    .close_ready_i (c3_cr),
    .close_first_o (c3_cf),
    .open_o        (c3_open),
    .open_first_o  (c3_ofirst),
    .rows_o        (c3_rows),
    .busy_o        (c3_busy)
  );

  logic [A3-1:0] p2_addr;
  logic          p2_rd, p2_we, p2_cv, p2_cr, p2_cf, p2_aerr, p2_ready;
  logic [W3-1:0] p2_rdata, p2_wdata;

  u_sync_pool #(
    .G_IN   (SIZE3),
    .FACTOR (2),
    .BITS   (BITS3),
    .DIM    (DIM3),
    .ADJ    (1)
  ) u_pool2 (
    .clk_i           (clk_i),
    .rst_i           (rst_i),
    .s_valid_i       (c3_v && !fm3_init),
    .s_ready_o       (p2_ready),
    .s_addr_i        (c3_addr),
    .s_adj_i         (c3_adj),
    .s_feat_i        (c3_feat),
    .s_close_valid_i (c3_cv),
    .s_close_ready_o (c3_cr),
    .s_close_first_i (c3_cf),
    .s_open_i        (c3_open),
    .s_open_first_i  (c3_ofirst),
    .s_rows_i        (c3_rows),
    .mem_addr_o      (p2_addr),
    .mem_rd_o        (p2_rd),
    .mem_rdata_i     (p2_rdata),
    .mem_we_o        (p2_we),
    .mem_wdata_o     (p2_wdata),
    .close_valid_o   (p2_cv),
    .close_ready_i   (p2_cr),
    .close_first_o   (p2_cf),
    .open_o          (p2_open),
    .open_first_o    (p2_ofirst),
    .rows_o          (p2_rows),
    .align_err_o     (p2_aerr)
  );
  assign c3_r = p2_ready && !fm3_init;

  logic [A3-1:0] fm3_caddr;
  logic [W3-1:0] fm3_cur, fm3_prev;

  feature_mem #(
    .DEPTH (FM3_DEPTH),
    .WIDTH (FM3_WIDTH),
    .STYLE   (FM3_STYLE),
    .OVERLAP (OVERLAP),
    .ROWS    (SIZE4)
  ) u_fm3 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .p_addr_i      (p2_addr),
    .p_rd_i        (p2_rd),
    .p_rdata_o     (p2_rdata),
    .p_we_i        (p2_we),
    .p_wdata_i     (p2_wdata),
    .close_valid_i (p2_cv),
    .close_ready_o (p2_cr),
    .close_first_i (p2_cf),
    .p_open_i      (p2_open),
    .p_open_first_i (p2_ofirst),
    .p_rows_i      (p2_rows),
    .ch_valid_o    (fm3_chv),
    .ch_first_o    (fm3_chf),
    .ch_rows_o     (fm3_rows),
    .ch_empty_o    (fm3_empty),
    .ch_done_i     (fm3_done),
    .c_rd_i        (fm3_crd),
    .c_addr_i      (fm3_caddr),
    .c_cur_o       (fm3_cur),
    .c_prev_o      (fm3_prev),
    .init_o        (fm3_init),
    .init_err_o    (fm3_ierr),
    .overrun_o     (fm3_ovf),
    .overrun_cnt_o (fm_ovr3)
  );

  // ---- conv4 -> FM4 --------------------------------------------------------------------------
  logic                  c4_v, c4_cv, c4_cr, c4_cf, c4_busy;
  logic [A3-1:0]         c4_addr;
  logic [17:0]           c4_adj;
  logic [BITS4*DIM4-1:0] c4_feat;

  u_sync_conv #(
    .G       (SIZE4),
    .IN_DIM  (IN_DIM4),
    .DIM     (DIM4),
    .BITS_IN (BITS3),
    .BITS    (BITS4),
    .M       (M4),
    .ACC_W   (ACC_W4),
    .MULT    (MULT4),
    .SHIFT   (SHIFT4),
    .ZP_IN   (ZP3),
    .ZP      (ZP4),
    .POS     (POS4),
    .DTC     (DTC4),
    .WFILE   ("conv4_w.mem"),
    .SKIP    (SKIP_EMPTY),
    .OVERLAP (OVERLAP)
  ) u_conv4 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (fm3_chv),
    .in_first_i    (fm3_chf),
    .in_empty_i    (fm3_empty),
    .in_done_o     (fm3_done),
    .rd_o          (fm3_crd),
    .rd_addr_o     (fm3_caddr),
    .rd_cur_i      (fm3_cur),
    .rd_prev_i     (fm3_prev),
    .in_rows_i     (fm3_rows),
    .out_valid_o   (c4_v),
    .out_ready_i   (!fm4_init),
    .out_addr_o    (c4_addr),
    .out_adj_o     (c4_adj),
    .out_feat_o    (c4_feat),
    .close_valid_o (c4_cv),
    .close_ready_i (c4_cr),
    .close_first_o (c4_cf),
    .open_o        (c4_open),
    .open_first_o  (c4_ofirst),
    .rows_o        (c4_rows),
    .busy_o        (c4_busy)
  );

  logic [A3-1:0] fm4_caddr;
  logic [W4-1:0] fm4_cur, fm4_prev, fm4_prd;

  feature_mem #(
    .DEPTH (FM4_DEPTH),
    .WIDTH (FM4_WIDTH),
    .STYLE   (FM4_STYLE),
    .OVERLAP (OVERLAP),
    .ROWS    (SIZE5)
  ) u_fm4 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .p_addr_i      (c4_addr),
    .p_rd_i        (1'b0),
    .p_rdata_o     (fm4_prd),
    .p_we_i        (c4_v && !fm4_init),
    .p_wdata_i     ({c4_feat, c4_adj}),
    .close_valid_i (c4_cv),
    .close_ready_o (c4_cr),
    .close_first_i (c4_cf),
    .p_open_i      (c4_open),
    .p_open_first_i (c4_ofirst),
    .p_rows_i      (c4_rows),
    .ch_valid_o    (fm4_chv),
    .ch_first_o    (fm4_chf),
    .ch_rows_o     (fm4_rows),
    .ch_empty_o    (fm4_empty),
    .ch_done_i     (fm4_done),
    .c_rd_i        (fm4_crd),
    .c_addr_i      (fm4_caddr),
    .c_cur_o       (fm4_cur),
    .c_prev_o      (fm4_prev),
    .init_o        (fm4_init),
    .init_err_o    (fm4_ierr),
    .overrun_o     (fm4_ovf),
    .overrun_cnt_o (fm_ovr4)
  );

  // ---- conv5 -> final pool -> FM5 ------------------------------------------------------------
  logic                  c5_v, c5_r, c5_cv, c5_cr, c5_cf, c5_busy;
  logic [A3-1:0]         c5_addr;
  logic [17:0]           c5_adj;
  logic [BITS5*DIM5-1:0] c5_feat;

  u_sync_conv #(
    .G       (SIZE5),
    .IN_DIM  (IN_DIM5),
    .DIM     (DIM5),
    .BITS_IN (BITS4),
    .BITS    (BITS5),
    .M       (M5),
    .ACC_W   (ACC_W5),
    .MULT    (MULT5),
    .SHIFT   (SHIFT5),
    .ZP_IN   (ZP4),
    .ZP      (ZP5),
    .POS     (POS5),
    .DTC     (DTC5),
    .WFILE   ("conv5_w.mem"),
    .SKIP    (SKIP_EMPTY),
    .OVERLAP (OVERLAP)
  ) u_conv5 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .in_valid_i    (fm4_chv),
    .in_first_i    (fm4_chf),
    .in_empty_i    (fm4_empty),
    .in_done_o     (fm4_done),
    .rd_o          (fm4_crd),
    .rd_addr_o     (fm4_caddr),
    .rd_cur_i      (fm4_cur),
    .rd_prev_i     (fm4_prev),
    .in_rows_i     (fm4_rows),
    .out_valid_o   (c5_v),
    .out_ready_i   (c5_r),
    .out_addr_o    (c5_addr),
    .out_adj_o     (c5_adj),
    .out_feat_o    (c5_feat),
    .close_valid_o (c5_cv),
    .close_ready_i (c5_cr),
    .close_first_o (c5_cf),
    .open_o        (c5_open),
    .open_first_o  (c5_ofirst),
    .rows_o        (c5_rows),
    .busy_o        (c5_busy)
  );

  logic [3:0]    pf_addr;
  logic          pf_rd, pf_we, pf_cv, pf_cr, pf_cf, pf_aerr, pf_ready;
  logic [W5-1:0] pf_rdata, pf_wdata;

  u_sync_pool #(
    .G_IN   (SIZE5),
    .FACTOR (P_OUT),
    .BITS   (BITS5),
    .DIM    (DIM5),
    .ADJ    (0)
  ) u_poolf (
    .clk_i           (clk_i),
    .rst_i           (rst_i),
    .s_valid_i       (c5_v && !fm5_init),
    .s_ready_o       (pf_ready),
    .s_addr_i        (c5_addr),
    .s_adj_i         (c5_adj),
    .s_feat_i        (c5_feat),
    .s_close_valid_i (c5_cv),
    .s_close_ready_o (c5_cr),
    .s_close_first_i (c5_cf),
    .s_open_i        (c5_open),
    .s_open_first_i  (c5_ofirst),
    .s_rows_i        (c5_rows),
    .mem_addr_o      (pf_addr),
    .mem_rd_o        (pf_rd),
    .mem_rdata_i     (pf_rdata),
    .mem_we_o        (pf_we),
    .mem_wdata_o     (pf_wdata),
    .close_valid_o   (pf_cv),
    .close_ready_i   (pf_cr),
    .close_first_o   (pf_cf),
    .open_o          (pf_open),
    .open_first_o    (pf_ofirst),
    .rows_o          (pf_rows),
    .align_err_o     (pf_aerr)
  );
  assign c5_r = pf_ready && !fm5_init;

  logic [W5-1:0] fm5_cur, fm5_prev;
  logic [3:0]    fm5_caddr;

  feature_mem #(
    .DEPTH (FM5_DEPTH),
    .WIDTH (FM5_WIDTH),
    .STYLE   (FM5_STYLE),
    .OVERLAP (1'b0),
    .ROWS    (4)
  ) u_fm5 (
    .clk_i         (clk_i),
    .rst_i         (rst_i),
    .p_addr_i      (pf_addr),
    .p_rd_i        (pf_rd),
    .p_rdata_o     (pf_rdata),
    .p_we_i        (pf_we),
    .p_wdata_i     (pf_wdata),
    .close_valid_i (pf_cv),
    .close_ready_o (pf_cr),
    .close_first_i (pf_cf),
    .p_open_i      (1'b0),
    .p_open_first_i (1'b0),
    .p_rows_i      ('0),
    .ch_valid_o    (fm5_chv),
    .ch_first_o    (fm5_chf),
    .ch_rows_o     (fm5_rows),
    .ch_empty_o    (fm5_empty),
    .ch_done_i     (fm5_done),
    .c_rd_i        (fm5_crd),
    .c_addr_i      (fm5_caddr),
    .c_cur_o       (fm5_cur),
    .c_prev_o      (fm5_prev),
    .init_o        (fm5_init),
    .init_err_o    (fm5_ierr),
    .overrun_o     (fm5_ovf),
    .overrun_cnt_o (fm_ovr5)
  );

  // ---- output serialiser ---------------------------------------------------------------------
  // tdata/tlast are forced to 0 while tvalid is low: the serialiser's FIFO words are
  // uninitialised RAM before the first grid, and nothing undefined should leave the core.
  logic [31:0] cnt_grids;
  logic [63:0] o_data;
  logic        o_last;

  assign m_axis_tdata = m_axis_tvalid ? o_data : 64'd0;
  assign m_axis_tlast = m_axis_tvalid && o_last;

  out_serialise #(
    .DIM  (DIM5),
    .BITS (BITS5),
    .ZP   (ZP5)
  ) u_out (
    .clk_i           (clk_i),
    .rst_i           (rst_i),
    .ch_valid_i      (fm5_chv),
    .ch_done_o       (fm5_done),
    .rd_o            (fm5_crd),
    .rd_addr_o       (fm5_caddr),
    .rd_data_i       (fm5_cur),
    .m_axis_tdata_o  (o_data),
    .m_axis_tvalid_o (m_axis_tvalid),
    .m_axis_tready_i (m_axis_tready),
    .m_axis_tlast_o  (o_last),
    .cnt_bursts_o    (cnt_grids)
  );

  // ==== status ===============================================================================
  // Counters (efgcn.regmap): the blocks' own 32-bit counters are only event sources here.
  // Each moves by at most one per cycle, so its bit 0 toggles exactly when it counts: inc[k]
  // is that toggle, and the 64-bit counter cnt_q (never wraps: 2^64 cycles at 250 MHz is
  // 2,300 years) counts it. The register words read the shadow snap_q.
  logic [N_CNT-1:0]       cnt_src, cnt_lsb_q, inc;
  logic [CNT_W*N_CNT-1:0] cnt_q, snap_q;
  logic [CNT_W-1:0]       preset_q, cnt_load;
  logic [4:0]             ovr_flags_q;
  logic                   ctrl_wr, ctrl_clr_ovr, ctrl_snap, ctrl_clr, ctrl_preset;

  assign cnt_src[CNT_EVENTS_IN]         = cnt_events[0];
  assign cnt_src[CNT_REFUSED_MALFORMED] = cnt_ref_mal[0];
  assign cnt_src[CNT_REFUSED_SENSOR]    = cnt_ref_sen[0];
  assign cnt_src[CNT_REFUSED_BACKWARDS] = cnt_ref_bwd[0];
  assign cnt_src[CNT_CHANNELS_CLOSED]   = cnt_closes[0];
  assign cnt_src[CNT_GRIDS_OUT]         = cnt_grids[0];
  assign cnt_src[CNT_RESETS]            = cnt_resets[0];
  assign cnt_src[CNT_OVERRUN_CONV2]     = fm_ovr1[0];
  assign cnt_src[CNT_OVERRUN_CONV3]     = fm_ovr2[0];
  assign cnt_src[CNT_OVERRUN_CONV4]     = fm_ovr3[0];
  assign cnt_src[CNT_OVERRUN_CONV5]     = fm_ovr4[0];
  assign cnt_src[CNT_OVERRUN_OUT]       = fm_ovr5[0];
  assign inc = cnt_src ^ cnt_lsb_q;

  assign ctrl_wr      = reg_wr_i && (reg_addr_i == 6'(REG_CTRL));
  assign ctrl_clr_ovr = ctrl_wr && reg_wdata_i[CTRL_CLEAR_OVERRUN_FLAGS];
  assign ctrl_snap    = ctrl_wr && reg_wdata_i[CTRL_SNAPSHOT];
  assign ctrl_clr     = ctrl_wr && reg_wdata_i[CTRL_CLEAR_COUNTERS];
  assign ctrl_preset  = ctrl_wr && reg_wdata_i[CTRL_PRESET_COUNTERS];
  assign cnt_load     = ctrl_preset ? preset_q : '0;   // preset wins over clear

  // A clear/preset keeps that cycle's increment (counted after it); a snapshot in the same
  // write takes the values before it. Sticky overrun flags: set by an increment, cleared by
  // CTRL bit 0 (an increment in the same cycle wins, so no overrun is ever hidden).
  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      cnt_lsb_q   <= '0;
      cnt_q       <= '0;
      snap_q      <= '0;
      preset_q    <= '0;
      ovr_flags_q <= '0;
    end else begin
      cnt_lsb_q <= cnt_src;
      for (int k = 0; k < N_CNT; k++) begin
        if (ctrl_clr || ctrl_preset)
          cnt_q[CNT_W*k +: CNT_W] <= cnt_load + CNT_W'(inc[k]);
        else
          cnt_q[CNT_W*k +: CNT_W] <= cnt_q[CNT_W*k +: CNT_W] + CNT_W'(inc[k]);
        if (ctrl_snap)                     snap_q[CNT_W*k +: CNT_W] <= cnt_q[CNT_W*k +: CNT_W];
        else if (ctrl_clr || ctrl_preset)  snap_q[CNT_W*k +: CNT_W] <= cnt_load;
      end
      if (reg_wr_i && reg_addr_i == 6'(REG_CNT_PRESET_LO)) preset_q[31:0]  <= reg_wdata_i;
      if (reg_wr_i && reg_addr_i == 6'(REG_CNT_PRESET_HI)) preset_q[63:32] <= reg_wdata_i;
      for (int n = 0; n < 5; n++) begin
        if (inc[CNT_OVERRUN_CONV2 + n]) ovr_flags_q[n] <= 1'b1;
        else if (ctrl_clr_ovr)         ovr_flags_q[n] <= 1'b0;
      end
    end
  end

  // Idle: every visible handshake quiet for IDLE_QUIET cycles since the last input beat.
  logic          busy_now, err_q;
  logic [QW-1:0] quiet_q;

  assign busy_now = (s_axis_tvalid && s_axis_tready) || g_valid || c_valid || p1_cv ||
                    c2_busy || c3_busy || c4_busy || c5_busy || c2_v || c3_v || c4_v || c5_v ||
                    p2_cv || pf_cv || !p2_ready || !pf_ready || m_axis_tvalid ||
                    fm1_chv || fm2_chv || fm3_chv || fm4_chv || fm5_chv ||
                    fm1_init || fm2_init || fm3_init || fm4_init || fm5_init;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      quiet_q <= '0;
      err_q   <= 1'b0;
    end else begin
      if (busy_now)                        quiet_q <= '0;
      else if (quiet_q != QW'(IDLE_QUIET)) quiet_q <= quiet_q + QW'(1);
      if (fm1_ierr || fm2_ierr || fm3_ierr || fm4_ierr || fm5_ierr || p2_aerr || pf_aerr)
        err_q <= 1'b1;
    end
  end

  // ---- register read -------------------------------------------------------------------------
  localparam logic [31:0] CONFIG_WORD = {4'(BETA_W), 8'(II), 12'(DIM5), 8'd0};
  localparam logic [5:0]  CNT_LO = 6'(REG_CNT_BASE);
  localparam logic [5:0]  CNT_HI = 6'(REG_CNT_BASE + 2 * N_CNT);   // first word after
  logic [31:0] rdata_q, rmux;
  logic [5:0]  cnt_word;                                          // word - REG_CNT_BASE
  logic [CNT_W-1:0] cnt_sel;

  assign cnt_word = reg_addr_i - CNT_LO;
  assign cnt_sel  = snap_q[CNT_W * 32'(cnt_word[5:1]) +: CNT_W];

  always_comb begin
    if (reg_addr_i >= CNT_LO && reg_addr_i < CNT_HI)
      rmux = cnt_word[0] ? cnt_sel[63:32] : cnt_sel[31:0];
    else if (reg_addr_i == 6'(REG_ID))            rmux = REGMAP_CORE_ID;
    else if (reg_addr_i == 6'(REG_CONFIG))        rmux = CONFIG_WORD;
    else if (reg_addr_i == 6'(REG_OVERRUN_FLAGS)) rmux = {27'd0, ovr_flags_q};
    else if (reg_addr_i == 6'(REG_STATUS))
      rmux = {29'd0, err_q, !s_axis_tready, quiet_q == QW'(IDLE_QUIET)};
    else if (reg_addr_i == 6'(REG_CNT_PRESET_LO)) rmux = preset_q[31:0];
    else if (reg_addr_i == 6'(REG_CNT_PRESET_HI)) rmux = preset_q[63:32];
    else                                          rmux = 32'd0;   // CTRL, unmapped
  end

  always_ff @(posedge clk_i) begin
    if (rst_i)         rdata_q <= '0;
    else if (reg_rd_i) rdata_q <= rmux;
  end

  assign reg_rdata_o = rdata_q;

  logic unused_ok;
  assign unused_ok = ^{cnt_events[31:1], cnt_ref_mal[31:1], cnt_ref_sen[31:1],
                       cnt_ref_bwd[31:1], cnt_closes[31:1], cnt_resets[31:1], cnt_grids[31:1],
                       fm_ovr, fm2_prd, fm4_prd, fm5_prev, fm1_ovf, fm2_ovf,
                       fm3_ovf, fm4_ovf, fm5_ovf, fm5_chf, fm5_empty, fm5_rows, pf_rows, pf_open,
                       pf_ofirst};

endmodule

`resetall
