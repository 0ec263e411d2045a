// SPDX-License-Identifier: MIT
//
// Test harness for u_sync_pool (tb/cocotb/test_u_sync_pool.py): the pool writing by
// read-modify-write into the next feature memory (pool2: FM3 with adjacency; final pool:
// FM5, features only), whose consumer port the testbench reads.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module tb_u_sync_pool #(
  parameter int G_IN   = 8,
  parameter int FACTOR = 2,
  parameter int BITS   = 8,
  parameter int DIM    = 8,
  parameter int ADJ    = 1,
  localparam int AWI   = 2 * $clog2(G_IN),
  localparam int AWO   = 2 * ($clog2(G_IN) - $clog2(FACTOR)),
  localparam int WW    = 18 * ADJ + BITS * DIM
) (
  input  wire logic                clk_i,
  input  wire logic                rst_i,
  input  wire logic                s_valid_i,
  output logic                     s_ready_o,
  input  wire logic [AWI-1:0]      s_addr_i,
  input  wire logic [17:0]         s_adj_i,
  input  wire logic [BITS*DIM-1:0] s_feat_i,
  input  wire logic                s_close_valid_i,
  output logic                     s_close_ready_o,
  input  wire logic                s_close_first_i,
  input  wire logic                s_open_i,
  input  wire logic                s_open_first_i,
  input  wire logic [$clog2(G_IN+1)-1:0] s_rows_i,
  output logic                     open_o,
  output logic                     open_first_o,
  output logic [$clog2(G_IN/FACTOR+1)-1:0] rows_o,
  output logic                     ch_valid_o,
  output logic                     ch_first_o,
  input  wire logic                ch_done_i,
  input  wire logic                c_rd_i,
  input  wire logic [AWO-1:0]      c_addr_i,
  output logic [WW-1:0]            c_cur_o,
  output logic                     align_err_o,
  output logic                     init_o,
  output logic                     init_err_o,
  output logic                     overrun_o,
  output logic [31:0]              overrun_cnt_o
);

  logic [AWO-1:0] m_addr;
  logic           m_rd, m_we, cl_valid, cl_ready, cl_first;
  logic [WW-1:0]  m_rdata, m_wdata, c_prev;
  logic [$clog2(G_IN/FACTOR+1)-1:0] fm_rows;

  u_sync_pool #(.G_IN(G_IN), .FACTOR(FACTOR), .BITS(BITS), .DIM(DIM), .ADJ(ADJ)) u_pool (
    .clk_i(clk_i), .rst_i(rst_i), .s_valid_i(s_valid_i), .s_ready_o(s_ready_o),
    .s_addr_i(s_addr_i), .s_adj_i(s_adj_i), .s_feat_i(s_feat_i),
    .s_close_valid_i(s_close_valid_i), .s_close_ready_o(s_close_ready_o),
    .s_close_first_i(s_close_first_i), .s_open_i(s_open_i), .s_open_first_i(s_open_first_i),
    .s_rows_i(s_rows_i), .open_o(open_o), .open_first_o(open_first_o), .rows_o(rows_o),
    .mem_addr_o(m_addr), .mem_rd_o(m_rd),
    .mem_rdata_i(m_rdata), .mem_we_o(m_we), .mem_wdata_o(m_wdata),
    .close_valid_o(cl_valid), .close_ready_i(cl_ready), .close_first_o(cl_first),
    .align_err_o(align_err_o));

  feature_mem #(.DEPTH((G_IN / FACTOR) * (G_IN / FACTOR)), .WIDTH(WW), .STYLE("block")) u_fm (
    .clk_i(clk_i), .rst_i(rst_i), .p_addr_i(m_addr), .p_rd_i(m_rd), .p_rdata_o(m_rdata),
    .p_we_i(m_we), .p_wdata_i(m_wdata), .close_valid_i(cl_valid), .close_ready_o(cl_ready),
    .close_first_i(cl_first), .p_open_i(1'b0), .p_open_first_i(1'b0), .p_rows_i('0),
    .ch_rows_o(fm_rows), .ch_valid_o(ch_valid_o), .ch_first_o(ch_first_o),
    .ch_done_i(ch_done_i), .c_rd_i(c_rd_i), .c_addr_i(c_addr_i), .c_cur_o(c_cur_o),
    .c_prev_o(c_prev), .init_o(init_o), .init_err_o(init_err_o), .overrun_o(overrun_o),
    .overrun_cnt_o(overrun_cnt_o));

  logic unused;
  assign unused = ^{c_prev, fm_rows};

endmodule

`resetall
