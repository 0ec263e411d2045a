// SPDX-License-Identifier: MIT
//
// Verilog-2001 wrapper of the EFGCN core for Vivado IP integrator (module reference).
//
// A module-reference top cannot be SystemVerilog (UG994 "Limitations of the Module Reference
// Feature"), so this file is plain Verilog-2001 and everything SystemVerilog sits below it:
// efgcn_axil_regs (AXI4-Lite -> the core's register port) and efgcn_top (the core).
//
// Interfaces, inferred by IP integrator from the X_INTERFACE_INFO attributes:
//   aclk     clock of every interface below (one clock domain)
//   aresetn  active-low reset from proc_sys_reset; synchronised to aclk and inverted once
//            here: the core sees a synchronous active-high reset (UG901)
//   s_axis   event beats in (64-bit, from the AXI DMA MM2S stream; no TKEEP/TLAST used)
//   m_axis   output grids (64-bit, TLAST ends each grid's burst; TKEEP all ones; to S2MM)
//   s_axil   status/control registers (AXI4-Lite, 32-bit data, 4 KiB window; the 64-word
//            register map of docs/rtl-interfaces.md at its start, SLVERR for unmapped
//            words, read-only writes and everything above the map)
// No FREQ_HZ is set on aclk: IP integrator propagates it from the PS clock, and a fixed
// value here would clash with the PS's actual frequency at validate_bd_design.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_ip_wrap #(
  parameter integer C_S_AXIL_ADDR_WIDTH = 12  // byte address bits of s_axil (4 KiB window)
) (
  (* X_INTERFACE_INFO = "xilinx.com:signal:clock:1.0 aclk CLK" *)
  (* X_INTERFACE_PARAMETER = "ASSOCIATED_BUSIF s_axis:m_axis:s_axil, ASSOCIATED_RESET aresetn" *)
  input  wire                           aclk,
  (* X_INTERFACE_INFO = "xilinx.com:signal:reset:1.0 aresetn RST" *)
  (* X_INTERFACE_PARAMETER = "POLARITY ACTIVE_LOW" *)
  input  wire                           aresetn,

  // events in
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 s_axis TDATA" *)
  input  wire [63:0]                    s_axis_tdata,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 s_axis TVALID" *)
  input  wire                           s_axis_tvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 s_axis TREADY" *)
  output wire                           s_axis_tready,

  // grids out
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 m_axis TDATA" *)
  output wire [63:0]                    m_axis_tdata,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 m_axis TKEEP" *)
  output wire [7:0]                     m_axis_tkeep,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 m_axis TLAST" *)
  output wire                           m_axis_tlast,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 m_axis TVALID" *)
  output wire                           m_axis_tvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:axis:1.0 m_axis TREADY" *)
  input  wire                           m_axis_tready,

  // status / control
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil AWADDR" *)
  (* X_INTERFACE_PARAMETER = "PROTOCOL AXI4LITE, DATA_WIDTH 32" *)
  input  wire [C_S_AXIL_ADDR_WIDTH-1:0] s_axil_awaddr,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil AWVALID" *)
  input  wire                           s_axil_awvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil AWREADY" *)
  output wire                           s_axil_awready,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil WDATA" *)
  input  wire [31:0]                    s_axil_wdata,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil WSTRB" *)
  input  wire [3:0]                     s_axil_wstrb,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil WVALID" *)
  input  wire                           s_axil_wvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil WREADY" *)
  output wire                           s_axil_wready,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil BRESP" *)
  output wire [1:0]                     s_axil_bresp,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil BVALID" *)
  output wire                           s_axil_bvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil BREADY" *)
  input  wire                           s_axil_bready,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil ARADDR" *)
  input  wire [C_S_AXIL_ADDR_WIDTH-1:0] s_axil_araddr,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil ARVALID" *)
  input  wire                           s_axil_arvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil ARREADY" *)
  output wire                           s_axil_arready,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil RDATA" *)
  output wire [31:0]                    s_axil_rdata,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil RRESP" *)
  output wire [1:0]                     s_axil_rresp,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil RVALID" *)
  output wire                           s_axil_rvalid,
  (* X_INTERFACE_INFO = "xilinx.com:interface:aximm:1.0 s_axil RREADY" *)
  input  wire                           s_axil_rready
);

  // ---- reset: aresetn (active low, from proc_sys_reset, already synchronous to aclk) is
  // registered twice and inverted once. The core holds reset from configuration until two
  // clocks after aresetn rises.
  // The initial value (configuration time) holds the core in reset before aresetn is seen.
  /* verilator lint_off PROCASSINIT */
  (* ASYNC_REG = "TRUE" *) reg [1:0] rst_sync_q = 2'b11;
  always @(posedge aclk) rst_sync_q <= {rst_sync_q[0], ~aresetn};
  /* verilator lint_on PROCASSINIT */
  wire rst;

  assign rst = rst_sync_q[1];

  // ---- AXI4-Lite -> register port ---------------------------------------------------------
  wire [5:0]  reg_addr;
  wire        reg_rd;
  wire [31:0] reg_rdata;
  wire        reg_wr;
  wire [31:0] reg_wdata;

  efgcn_axil_regs #(
    .ADDR_W     (C_S_AXIL_ADDR_WIDTH),
    .REG_ADDR_W (6)
  ) u_regs (
    .clk_i          (aclk),
    .rst_i          (rst),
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
    .reg_addr_o     (reg_addr),
    .reg_rd_o       (reg_rd),
    .reg_rdata_i    (reg_rdata),
    .reg_wr_o       (reg_wr),
    .reg_wdata_o    (reg_wdata)
  );

  // ---- the core ---------------------------------------------------------------------------
  assign m_axis_tkeep = 8'hFF;  // whole 64-bit beats only

  efgcn_top u_core (
    .clk_i         (aclk),
    .rst_i         (rst),
    .s_axis_tdata  (s_axis_tdata),
    .s_axis_tvalid (s_axis_tvalid),
    .s_axis_tready (s_axis_tready),
    .m_axis_tdata  (m_axis_tdata),
    .m_axis_tvalid (m_axis_tvalid),
    .m_axis_tready (m_axis_tready),
    .m_axis_tlast  (m_axis_tlast),
    .reg_addr_i    (reg_addr),
    .reg_rd_i      (reg_rd),
    .reg_rdata_o   (reg_rdata),
    .reg_wr_i      (reg_wr),
    .reg_wdata_i   (reg_wdata)
  );

endmodule

`resetall
