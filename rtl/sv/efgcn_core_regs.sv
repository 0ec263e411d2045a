// SPDX-License-Identifier: MIT
//
// Golden: golden/pipeline.py: Counters (map: efgcn/regmap.py); test: tb/cocotb/test_efgcn_top.py.
//
// efgcn_core_regs: efgcn_top's status and control: the 64-bit status counters, the idle
// detector and the register port (efgcn_axil_regs bridges AXI-Lite to it).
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

module efgcn_core_regs
  import efgcn_cfg_pkg::*;
(
  input  wire logic             clk_i,
  input  wire logic             rst_i,

  input  wire logic [N_CNT-1:0] cnt_src_i,   // bit 0 of each block's counter, CNT_* order
  input  wire logic             busy_i,      // something in flight this cycle
  input  wire logic             err_i,       // an internal error this cycle (sticky flag)
  input  wire logic             in_ready_i,  // s_axis_tready (STATUS bit 1)

  input  wire logic [5:0]       reg_addr_i,
  input  wire logic             reg_rd_i,
  output logic [31:0]           reg_rdata_o,
  input  wire logic             reg_wr_i,
  input  wire logic [31:0]      reg_wdata_i
);

  localparam int IDLE_QUIET = BETA * BETA / 2 + 4 * II + 64;   // efgcn.config idle_quiet_cycles
  localparam int QW = $clog2(IDLE_QUIET + 1);

  initial begin
    if (REGMAP_ADDR_W != 6 || CNT_W != 64 || REG_CNT_BASE % 2 != 0)
      $fatal(1, "efgcn_core_regs: register map (efgcn.regmap) does not fit the 6-bit port (%m)");
  end

  // Counters (efgcn.regmap): the blocks' own 32-bit counters are only event sources here.
  // Each moves by at most one per cycle, so its bit 0 toggles exactly when it counts: inc[k]
  // is that toggle, and the 64-bit counter cnt_q (never wraps: 2^64 cycles at 250 MHz is
  // 2,300 years) counts it. The register words read the shadow snap_q.
  logic [N_CNT-1:0]       cnt_lsb_q, inc;
  logic [CNT_W*N_CNT-1:0] cnt_q, snap_q;
  logic [CNT_W-1:0]       preset_q, cnt_load;
  logic [4:0]             ovr_flags_q;
  logic                   ctrl_wr, ctrl_clr_ovr, ctrl_snap, ctrl_clr, ctrl_preset;

  assign inc = cnt_src_i ^ cnt_lsb_q;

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
      cnt_lsb_q <= cnt_src_i;
      for (int k = 0; k < N_CNT; k++) begin
        if (ctrl_clr || ctrl_preset)
          cnt_q[CNT_W*k +: CNT_W] <= cnt_load + CNT_W'(inc[k]);
        else if (inc[k])                   // a clock enable: no 64-bit add in idle cycles
          cnt_q[CNT_W*k +: CNT_W] <= cnt_q[CNT_W*k +: CNT_W] + CNT_W'(1);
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

  // Idle: nothing in flight (busy_i) for IDLE_QUIET cycles since the last input beat.
  logic          err_q;
  logic [QW-1:0] quiet_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      quiet_q <= '0;
      err_q   <= 1'b0;
    end else begin
      if (busy_i)                          quiet_q <= '0;
      else if (quiet_q != QW'(IDLE_QUIET)) quiet_q <= quiet_q + QW'(1);
      if (err_i) err_q <= 1'b1;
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
      rmux = {29'd0, err_q, !in_ready_i, quiet_q == QW'(IDLE_QUIET)};
    else if (reg_addr_i == 6'(REG_CNT_PRESET_LO)) rmux = preset_q[31:0];
    else if (reg_addr_i == 6'(REG_CNT_PRESET_HI)) rmux = preset_q[63:32];
    else                                          rmux = 32'd0;   // CTRL, unmapped
  end

  always_ff @(posedge clk_i) begin
    if (rst_i)         rdata_q <= '0;
    else if (reg_rd_i) rdata_q <= rmux;
  end

  assign reg_rdata_o = rdata_q;

endmodule

`resetall
