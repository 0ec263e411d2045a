// SPDX-License-Identifier: MIT
//
// Simulation top for tb/cocotb/test_efgcn_axil_regs.py: efgcn_axil_regs in front of a small
// model of efgcn_top's register port. The model keeps 64 words (word 0 is the read-only ID
// 0xEFC0_0001, the others read back what was written; reset sets them to 0x5A00_0000 + word) and
// answers a read exactly one cycle after reg_rd with the addressed word; in every other
// cycle its read data is a poison value, so a bridge that samples in the wrong cycle fails.
// The register port is brought out so that the test can watch every access. The bridge keeps
// its default decode masks (REGMAP_RD/REGMAP_WR of the generated efgcn_cfg_pkg, compiled
// first): the model answers every word, the bridge decides which accesses reach it.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_axil_regs_tb #(
  parameter int ADDR_W = 8
) (
  input  wire logic              clk_i,
  input  wire logic              rst_i,

  input  wire logic [ADDR_W-1:0] s_axil_awaddr,
  input  wire logic [2:0]        s_axil_awprot,   // not used by the bridge; the BFM drives it
  input  wire logic              s_axil_awvalid,
  output logic                   s_axil_awready,
  input  wire logic [31:0]       s_axil_wdata,
  input  wire logic [3:0]        s_axil_wstrb,
  input  wire logic              s_axil_wvalid,
  output logic                   s_axil_wready,
  output logic [1:0]             s_axil_bresp,
  output logic                   s_axil_bvalid,
  input  wire logic              s_axil_bready,
  input  wire logic [ADDR_W-1:0] s_axil_araddr,
  input  wire logic [2:0]        s_axil_arprot,
  input  wire logic              s_axil_arvalid,
  output logic                   s_axil_arready,
  output logic [31:0]            s_axil_rdata,
  output logic [1:0]             s_axil_rresp,
  output logic                   s_axil_rvalid,
  input  wire logic              s_axil_rready,

  // the register port, for the test's monitor
  output logic [5:0]             reg_addr_o,
  output logic                   reg_rd_o,
  output logic [31:0]            reg_rdata_o,
  output logic                   reg_wr_o,
  output logic [31:0]            reg_wdata_o
);

  localparam logic [31:0] ID     = 32'hEFC0_0001;
  localparam logic [31:0] POISON = 32'hDEAD_BEEF;

  logic unused_prot;
  assign unused_prot = ^{s_axil_awprot, s_axil_arprot};

  efgcn_axil_regs #(
    .ADDR_W     (ADDR_W),
    .REG_ADDR_W (6)
  ) u_dut (
    .clk_i          (clk_i),
    .rst_i          (rst_i),
    .s_axil_awaddr  (s_axil_awaddr),
    .s_axil_awvalid (s_axil_awvalid),
    .s_axil_awready (s_axil_awready),
    .s_axil_wdata   (s_axil_wdata),
    .s_axil_wstrb   (s_axil_wstrb),
    .s_axil_wvalid  (s_axil_wvalid),
    .s_axil_wready  (s_axil_wready),
    .s_axil_bresp   (s_axil_bresp),
    .s_axil_bvalid  (s_axil_bvalid),
    .s_axil_bready  (s_axil_bready),
    .s_axil_araddr  (s_axil_araddr),
    .s_axil_arvalid (s_axil_arvalid),
    .s_axil_arready (s_axil_arready),
    .s_axil_rdata   (s_axil_rdata),
    .s_axil_rresp   (s_axil_rresp),
    .s_axil_rvalid  (s_axil_rvalid),
    .s_axil_rready  (s_axil_rready),
    .reg_addr_o     (reg_addr_o),
    .reg_rd_o       (reg_rd_o),
    .reg_rdata_i    (reg_rdata_o),
    .reg_wr_o       (reg_wr_o),
    .reg_wdata_o    (reg_wdata_o)
  );

  // ---- register-file model of efgcn_top's register port ---------------------------------
  logic [31:0] regs_q [64];
  logic [31:0] rdata_q;

  initial rdata_q = POISON;

  assign reg_rdata_o = rdata_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin                 // efgcn_top's counters reset with the core
      for (int i = 0; i < 64; i++) regs_q[i] <= 32'h5A00_0000 + i;
    end else if (reg_wr_o && reg_addr_o != 6'd0) begin
      regs_q[reg_addr_o] <= reg_wdata_o;
    end
  end

  always_ff @(posedge clk_i) begin
    if (reg_rd_o) rdata_q <= (reg_addr_o == 6'd0) ? ID : regs_q[reg_addr_o];
    else          rdata_q <= POISON;
  end

endmodule

`resetall
