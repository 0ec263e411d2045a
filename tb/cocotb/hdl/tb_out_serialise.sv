// SPDX-License-Identifier: MIT
//
// Test harness for out_serialise (tb/cocotb/test_out_serialise.py): the final feature memory
// (feature_mem, 16 cells x BITS*DIM, no adjacency) and the serialiser reading it, with the
// AXI-Stream port named m_axis_* for cocotbext-axi.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module tb_out_serialise #(
  parameter int DIM  = 8,
  parameter int BITS = 8,
  parameter int ZP   = 0
) (
  input  wire logic                clk_i,
  input  wire logic                rst_i,
  input  wire logic [3:0]          p_addr_i,
  input  wire logic                p_we_i,
  input  wire logic [BITS*DIM-1:0] p_wdata_i,
  input  wire logic                close_valid_i,
  output logic                     close_ready_o,
  input  wire logic                close_first_i,
  output logic [63:0]              m_axis_tdata,
  output logic                     m_axis_tvalid,
  input  wire logic                m_axis_tready,
  output logic                     m_axis_tlast,
  output logic [31:0]              cnt_bursts_o,
  output logic                     init_o,
  output logic                     init_err_o,
  output logic                     overrun_o,
  output logic [31:0]              overrun_cnt_o
);

  logic                ch_valid, ch_first, ch_done, c_rd;
  logic [3:0]          c_addr;
  logic [BITS*DIM-1:0] c_cur, c_prev, p_rdata;

  feature_mem #(.DEPTH(16), .WIDTH(BITS*DIM), .STYLE("block")) u_fm (
    .clk_i(clk_i), .rst_i(rst_i), .p_addr_i(p_addr_i), .p_rd_i(1'b0), .p_rdata_o(p_rdata),
    .p_we_i(p_we_i), .p_wdata_i(p_wdata_i), .close_valid_i(close_valid_i),
    .close_ready_o(close_ready_o), .close_first_i(close_first_i), .ch_valid_o(ch_valid),
    .p_open_i(1'b0), .p_open_first_i(1'b0), .p_rows_i('0), .ch_rows_o(),
    .ch_first_o(ch_first), .ch_done_i(ch_done), .c_rd_i(c_rd), .c_addr_i(c_addr),
    .c_cur_o(c_cur), .c_prev_o(c_prev), .init_o(init_o), .init_err_o(init_err_o),
    .overrun_o(overrun_o), .overrun_cnt_o(overrun_cnt_o));

  out_serialise #(.DIM(DIM), .BITS(BITS), .ZP(ZP)) u_ser (
    .clk_i(clk_i), .rst_i(rst_i), .ch_valid_i(ch_valid), .ch_done_o(ch_done), .rd_o(c_rd),
    .rd_addr_o(c_addr), .rd_data_i(c_cur), .m_axis_tdata_o(m_axis_tdata),
    .m_axis_tvalid_o(m_axis_tvalid), .m_axis_tready_i(m_axis_tready),
    .m_axis_tlast_o(m_axis_tlast), .cnt_bursts_o(cnt_bursts_o));

  logic unused;
  assign unused = ^{ch_first, c_prev, p_rdata};

endmodule

`resetall
