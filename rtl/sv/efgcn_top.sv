// SPDX-License-Identifier: MIT
//
// Golden: golden/pipeline.py: run; test: tb/cocotb/test_efgcn_top.py (stages: docs/stages.md).
//
// efgcn_top: the whole EFGCN accelerator core (docs/rtl-interfaces.md "efgcn_top"), one clock,
// synchronous active-high reset; the Vivado wrapper (rtl/wrap/efgcn_ip_wrap.v) adds AXI-Lite
// and aresetn. Parameterised only by the generated packages (efgcn_cfg_pkg, efgcn_params_pkg)
// and the weight files they name (efgcn.hwgen: WFILE<l> = conv<l>_w.mem, read by that name,
// so from the simulator's or tool's working directory).
//
//   s_axis (64-bit beats: EVENT / ADVANCE / RESET, contracts §2)
//     -> u_event_half      graph generation, conv1 event by event, pool1 4x4x4 -> FM1
//     -> u_sync_stage 2    FM1 -> conv2                  -> FM2
//     -> u_sync_stage 3    FM2 -> conv3 -> pool2 2x2x2   -> FM3
//     -> u_sync_stage 4    FM3 -> conv4                  -> FM4
//     -> u_sync_stage 5    FM4 -> conv5 -> final pool    -> FM5 (16 cells)
//     -> out_serialise     m_axis (one burst of 2*DIM5 beats per grid, tlast)
// g_link[b] holds the producer port of FM b (b = 1..5): the event half drives link 1,
// stage l reads link l-1 (FM l-1 lives in it) and drives link l, the output reads link 5.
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
// Status and registers: efgcn_core_regs (the 64-bit counters of efgcn.regmap, idle, error
// flags, the register port; efgcn_axil_regs answers SLVERR outside the map).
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

  initial begin
    if (SIZE3 != SIZE2 || SIZE5 != SIZE4 || SIZE2 != 2 * SIZE4 || SIZE5 != 4 * P_OUT ||
        FM_DEPTH[32*1 +: 32] != SIZE2 * SIZE2 || FM_DEPTH[32*5 +: 32] != 16 ||
        FM_WIDTH[32*1 +: 32] != 18 + BITS1 * DIM1)
      $fatal(1, "efgcn_top: sizes %0d/%0d/%0d/%0d, P_OUT %0d or FM1/FM5 inconsistent (%m)",
             SIZE2, SIZE3, SIZE4, SIZE5, P_OUT);
  end

  // ==== links: the producer port of each feature memory ====================================
  for (genvar b = 1; b <= 5; b++) begin : g_link
    localparam int AW = $clog2(FM_DEPTH[32*b +: 32]);     // FM b: rows^2 cells, rows 2^(AW/2)
    logic [AW-1:0]                   addr;
    logic [FM_WIDTH[32*b +: 32]-1:0] rdata, wdata;
    logic [$clog2((1 << (AW / 2)) + 1)-1:0] rows;
    logic rd, we, close_valid, close_ready, close_first, open, open_first, init;
  end

  // ==== event half: input beats -> FM1 =======================================================
  logic        ev_busy;
  logic [31:0] cnt_events, cnt_ref_mal, cnt_ref_sen, cnt_ref_bwd, cnt_closes, cnt_resets;

  u_event_half u_event (
    .clk_i                   (clk_i),
    .rst_i                   (rst_i),
    .s_axis_tdata            (s_axis_tdata),
    .s_axis_tvalid           (s_axis_tvalid),
    .s_axis_tready           (s_axis_tready),
    .mem_addr_o              (g_link[1].addr),
    .mem_rd_o                (g_link[1].rd),
    .mem_rdata_i             (g_link[1].rdata),
    .mem_we_o                (g_link[1].we),
    .mem_wdata_o             (g_link[1].wdata),
    .close_valid_o           (g_link[1].close_valid),
    .close_ready_i           (g_link[1].close_ready),
    .close_first_o           (g_link[1].close_first),
    .busy_o                  (ev_busy),
    .cnt_events_o            (cnt_events),
    .cnt_refused_malformed_o (cnt_ref_mal),
    .cnt_refused_sensor_o    (cnt_ref_sen),
    .cnt_refused_backwards_o (cnt_ref_bwd),
    .cnt_closes_o            (cnt_closes),
    .cnt_resets_o            (cnt_resets)
  );
  // pool1 writes event by event: FM1 is read only once closed (no row overlap)
  assign g_link[1].open       = 1'b0;
  assign g_link[1].open_first = 1'b0;
  assign g_link[1].rows       = '0;

  // ==== sync half: conv2..conv5 with their input memories and the pools ======================
  logic [5:2] st_busy, st_err, st_ovr;     // per stage: busy, internal error, overrun count bit 0

  for (genvar l = 2; l <= 5; l++) begin : g_stage
    logic        busy, err;
    logic [31:0] ovr;                      // FM(l-1)'s overrun count = conv l late

    u_sync_stage #(
      .L (l)
    ) u_stage (
      .clk_i           (clk_i),
      .rst_i           (rst_i),
      .s_addr_i        (g_link[l-1].addr),
      .s_rd_i          (g_link[l-1].rd),
      .s_rdata_o       (g_link[l-1].rdata),
      .s_we_i          (g_link[l-1].we),
      .s_wdata_i       (g_link[l-1].wdata),
      .s_close_valid_i (g_link[l-1].close_valid),
      .s_close_ready_o (g_link[l-1].close_ready),
      .s_close_first_i (g_link[l-1].close_first),
      .s_open_i        (g_link[l-1].open),
      .s_open_first_i  (g_link[l-1].open_first),
      .s_rows_i        (g_link[l-1].rows),
      .s_init_o        (g_link[l-1].init),
      .m_addr_o        (g_link[l].addr),
      .m_rd_o          (g_link[l].rd),
      .m_rdata_i       (g_link[l].rdata),
      .m_we_o          (g_link[l].we),
      .m_wdata_o       (g_link[l].wdata),
      .m_close_valid_o (g_link[l].close_valid),
      .m_close_ready_i (g_link[l].close_ready),
      .m_close_first_o (g_link[l].close_first),
      .m_open_o        (g_link[l].open),
      .m_open_first_o  (g_link[l].open_first),
      .m_rows_o        (g_link[l].rows),
      .m_init_i        (g_link[l].init),
      .busy_o          (busy),
      .err_o           (err),
      .overrun_cnt_o   (ovr)
    );
    assign st_busy[l] = busy;
    assign st_err[l]  = err;
    assign st_ovr[l]  = ovr[0];

    logic unused_ovr;
    assign unused_ovr = ^ovr[31:1];
  end

  // ==== output: FM5 -> out_serialise -> m_axis ===============================================
  logic                     fm5_chv, fm5_chf, fm5_empty, fm5_done, fm5_crd, fm5_init, fm5_ierr,
                            fm5_ovf;
  logic [3:0]               fm5_caddr;
  logic [2:0]               fm5_rows;
  logic [FM5_WIDTH-1:0]     fm5_cur, fm5_prev;
  logic [31:0]              fm_ovr5;

  feature_mem #(
    .DEPTH   (FM5_DEPTH),
    .WIDTH   (FM5_WIDTH),
    .STYLE   (FM5_STYLE),
    .OVERLAP (1'b0),
    .ROWS    (4)
  ) u_fm5 (
    .clk_i          (clk_i),
    .rst_i          (rst_i),
    .p_addr_i       (g_link[5].addr),
    .p_rd_i         (g_link[5].rd),
    .p_rdata_o      (g_link[5].rdata),
    .p_we_i         (g_link[5].we),
    .p_wdata_i      (g_link[5].wdata),
    .close_valid_i  (g_link[5].close_valid),
    .close_ready_o  (g_link[5].close_ready),
    .close_first_i  (g_link[5].close_first),
    .p_open_i       (g_link[5].open),         // unused: FM5 is read once closed
    .p_open_first_i (g_link[5].open_first),
    .p_rows_i       (g_link[5].rows),
    .ch_valid_o     (fm5_chv),
    .ch_first_o     (fm5_chf),
    .ch_rows_o      (fm5_rows),
    .ch_empty_o     (fm5_empty),
    .ch_done_i      (fm5_done),
    .c_rd_i         (fm5_crd),
    .c_addr_i       (fm5_caddr),
    .c_cur_o        (fm5_cur),
    .c_prev_o       (fm5_prev),
    .init_o         (fm5_init),
    .init_err_o     (fm5_ierr),
    .overrun_o      (fm5_ovf),
    .overrun_cnt_o  (fm_ovr5)
  );
  assign g_link[5].init = fm5_init;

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

  // ==== status and registers (efgcn_core_regs) ==============================================
  // The blocks' own 32-bit counters are event sources: bit 0 toggles exactly when one counts.
  logic [N_CNT-1:0] cnt_src;
  logic             busy_now;

  assign cnt_src[CNT_EVENTS_IN]         = cnt_events[0];
  assign cnt_src[CNT_REFUSED_MALFORMED] = cnt_ref_mal[0];
  assign cnt_src[CNT_REFUSED_SENSOR]    = cnt_ref_sen[0];
  assign cnt_src[CNT_REFUSED_BACKWARDS] = cnt_ref_bwd[0];
  assign cnt_src[CNT_CHANNELS_CLOSED]   = cnt_closes[0];
  assign cnt_src[CNT_GRIDS_OUT]         = cnt_grids[0];
  assign cnt_src[CNT_RESETS]            = cnt_resets[0];
  assign cnt_src[CNT_OVERRUN_CONV2]     = st_ovr[2];
  assign cnt_src[CNT_OVERRUN_CONV3]     = st_ovr[3];
  assign cnt_src[CNT_OVERRUN_CONV4]     = st_ovr[4];
  assign cnt_src[CNT_OVERRUN_CONV5]     = st_ovr[5];
  assign cnt_src[CNT_OVERRUN_OUT]       = fm_ovr5[0];

  // in flight: every visible handshake, sweep, memory clear and the output
  assign busy_now = (s_axis_tvalid && s_axis_tready) || ev_busy || (|st_busy) ||
                    m_axis_tvalid || fm5_chv || fm5_init;

  efgcn_core_regs u_regs (
    .clk_i       (clk_i),
    .rst_i       (rst_i),
    .cnt_src_i   (cnt_src),
    .busy_i      (busy_now),
    .err_i       ((|st_err) || fm5_ierr),
    .in_ready_i  (s_axis_tready),
    .reg_addr_i  (reg_addr_i),
    .reg_rd_i    (reg_rd_i),
    .reg_rdata_o (reg_rdata_o),
    .reg_wr_i    (reg_wr_i),
    .reg_wdata_i (reg_wdata_i)
  );

  logic unused_ok;
  assign unused_ok = ^{cnt_events[31:1], cnt_ref_mal[31:1], cnt_ref_sen[31:1],
                       cnt_ref_bwd[31:1], cnt_closes[31:1], cnt_resets[31:1], cnt_grids[31:1],
                       fm_ovr5[31:1], fm5_prev, fm5_ovf, fm5_chf, fm5_empty, fm5_rows,
                       g_link[1].init};   // pool1 needs no wait: the NM clear is longer

endmodule

`resetall
