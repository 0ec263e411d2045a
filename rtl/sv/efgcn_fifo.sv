// SPDX-License-Identifier: MIT
//
// Golden: none (a FIFO keeps order); test: tb/cocotb/test_efgcn_fifo.py.
//
// Synchronous first-word-fall-through FIFO, valid/ready on both sides.
//
// Storage is a plain array with a registered, enabled read (block RAM with a read enable);
// that read register is the output stage, so the head word is prefetched into it as soon as
// it is free. count_o counts every word held (memory + output register), at most DEPTH.
// s_ready_o depends on registers only (no combinational path from m_ready_i): at full, a
// push in the same cycle as a pop is refused and accepted one cycle later.
// Latency: a word pushed into an empty FIFO is valid on m_*_o two cycles later. With
// DEPTH >= 4 it streams one word per cycle; DEPTH = 2 sustains two words per three cycles.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_fifo #(
  parameter int WIDTH = 8,  // data bits per word
  parameter int DEPTH = 16  // words, a power of two >= 2
) (
  input  wire logic             clk_i,
  input  wire logic             rst_i,    // synchronous, active high: empties the FIFO

  input  wire logic             s_valid_i,
  output logic                  s_ready_o,
  input  wire logic [WIDTH-1:0] s_data_i,

  output logic                  m_valid_o,
  input  wire logic             m_ready_i,
  output logic [WIDTH-1:0]      m_data_o,

  output logic [$clog2(DEPTH):0] count_o  // words held, 0..DEPTH
);

  localparam int AW = $clog2(DEPTH);
  localparam int CW = AW + 1;
  localparam logic [CW-1:0] FULL = CW'(DEPTH);

  initial begin
    if (WIDTH < 1) $fatal(1, "efgcn_fifo: WIDTH must be >= 1, got %0d (instance %m)", WIDTH);
    if (DEPTH < 2 || (DEPTH & (DEPTH - 1)) != 0)
      $fatal(1, "efgcn_fifo: DEPTH must be a power of two >= 2, got %0d (instance %m)", DEPTH);
  end

  logic [WIDTH-1:0] mem_q [DEPTH];  // no reset: lets it map to block RAM
  logic [WIDTH-1:0] out_data_q;     // the RAM's read register
  logic [AW-1:0]    wr_ptr_q, wr_ptr_d, rd_ptr_q, rd_ptr_d;
  logic [CW-1:0]    count_q, count_d;
  logic             out_valid_q, out_valid_d;
  logic             push, pop, rd_en;

  assign s_ready_o = (count_q != FULL);
  assign m_valid_o = out_valid_q;
  assign m_data_o  = out_data_q;
  assign count_o   = count_q;

  assign push = s_valid_i && s_ready_o;
  assign pop  = out_valid_q && m_ready_i;
  // Read the next word when the memory holds one (count beyond the output register) and the
  // output register is empty or being emptied. A word is never read in the cycle it is
  // written: the memory part is non-empty only from the cycle after the write.
  assign rd_en = (count_q != {{AW{1'b0}}, out_valid_q}) && (!out_valid_q || pop);

  always_comb begin
    wr_ptr_d    = push  ? wr_ptr_q + AW'(1) : wr_ptr_q;
    rd_ptr_d    = rd_en ? rd_ptr_q + AW'(1) : rd_ptr_q;
    out_valid_d = rd_en || (out_valid_q && !pop);
    count_d     = count_q + CW'(push) - CW'(pop);
  end

  always_ff @(posedge clk_i) begin
    if (push) mem_q[wr_ptr_q] <= s_data_i;
  end

  always_ff @(posedge clk_i) begin
    if (rd_en) out_data_q <= mem_q[rd_ptr_q];
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      wr_ptr_q    <= '0;
      rd_ptr_q    <= '0;
      count_q     <= '0;
      out_valid_q <= 1'b0;
    end else begin
      wr_ptr_q    <= wr_ptr_d;
      rd_ptr_q    <= rd_ptr_d;
      count_q     <= count_d;
      out_valid_q <= out_valid_d;
    end
  end

endmodule

`resetall
