// SPDX-License-Identifier: MIT
//
// Golden: efgcn/regmap.py (the map; no golden function); test: tb/cocotb/test_efgcn_axil_regs.py.
//
// AXI4-Lite slave (32-bit data) bridging to efgcn_top's simple register port.
//
// Register port (docs/rtl-interfaces.md, efgcn_top): reg_addr_o is a word address; a read
// is a one-cycle reg_rd_o pulse and reg_rdata_i is taken exactly one cycle later; a write is
// a one-cycle reg_wr_o pulse with reg_addr_o/reg_wdata_o. Never both in the same cycle.
//
// AXI side:
// * AW and W are independent: each has a one-entry holding register (awready / wready are
//   high while it is empty), in any order and any distance apart. A write is issued to the
//   register port once both are held and the B channel is free; B then stays valid until
//   bready. One write in flight at a time.
// * AR has a one-entry holding register; the read is issued once the R channel is free; R
//   stays valid, with its data and response stable, until rready. One read in flight at a time.
// * A write and a read that both wait for the register port take turns (round robin), so
//   neither can starve the other.
// * Every ready/valid output and every register-port output depends on registers only: no
//   combinational path from any AXI input to an output.
// * Responses (the register map efgcn.regmap, as RD_MAP/WR_MAP: bit w = word w; defaults
//   REGMAP_RD/REGMAP_WR of the generated efgcn_cfg_pkg): a read of a word in RD_MAP and a
//   write of a word in WR_MAP answer OKAY. Every other access answers SLVERR and never
//   reaches the register port: a read returns 0, a write changes nothing. That covers
//   unmapped words, writes of read-only words, and every address above the 2^REG_ADDR_W-word
//   map (any bit above REG_ADDR_W + 2 set): the map does not repeat through the window the
//   master assigns, the rest of the window answers SLVERR.
// * Byte strobes: the register port has no byte enables. A write with at least one strobe
//   bit set writes the whole word, unstrobed bytes as zero; a write with wstrb = 0 writes
//   nothing (answered OKAY on a writable word, SLVERR elsewhere).
// * Addresses: byte address bits [1:0] are ignored (word access).
//
// Throughput (valid and ready held high; tb pins_throughput): a write every 2 cycles, a read
// every 3, a write plus a read every 3 when both stream. AR handshake -> rvalid: 3 cycles;
// AW/W handshake -> bvalid: 2 cycles; the same for SLVERR answers. Status registers need no
// more.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module efgcn_axil_regs
  import efgcn_cfg_pkg::*;
#(
  parameter int ADDR_W     = 8,              // AXI byte-address bits, >= REG_ADDR_W + 2
  parameter int REG_ADDR_W = REGMAP_ADDR_W,  // register word-address bits (efgcn_top: 6)
  parameter logic [(1 << REG_ADDR_W)-1:0] RD_MAP = REGMAP_RD,  // readable words
  parameter logic [(1 << REG_ADDR_W)-1:0] WR_MAP = REGMAP_WR   // writable words
) (
  input  wire logic                  clk_i,
  input  wire logic                  rst_i,           // synchronous, active high

  // AXI4-Lite slave
  input  wire logic [ADDR_W-1:0]     s_axil_awaddr,
  input  wire logic                  s_axil_awvalid,
  output logic                       s_axil_awready,
  input  wire logic [31:0]           s_axil_wdata,
  input  wire logic [3:0]            s_axil_wstrb,
  input  wire logic                  s_axil_wvalid,
  output logic                       s_axil_wready,
  output logic [1:0]                 s_axil_bresp,
  output logic                       s_axil_bvalid,
  input  wire logic                  s_axil_bready,
  input  wire logic [ADDR_W-1:0]     s_axil_araddr,
  input  wire logic                  s_axil_arvalid,
  output logic                       s_axil_arready,
  output logic [31:0]                s_axil_rdata,
  output logic [1:0]                 s_axil_rresp,
  output logic                       s_axil_rvalid,
  input  wire logic                  s_axil_rready,

  // register port (efgcn_top reg_*_i)
  output logic [REG_ADDR_W-1:0]      reg_addr_o,
  output logic                       reg_rd_o,
  input  wire logic [31:0]           reg_rdata_i,     // valid the cycle after reg_rd_o
  output logic                       reg_wr_o,
  output logic [31:0]                reg_wdata_o
);

  localparam logic [1:0] RESP_OKAY   = 2'b00;
  localparam logic [1:0] RESP_SLVERR = 2'b10;

  initial begin
    if (REG_ADDR_W < 1)
      $fatal(1, "efgcn_axil_regs: REG_ADDR_W must be >= 1, got %0d (instance %m)", REG_ADDR_W);
    if (ADDR_W < REG_ADDR_W + 2)
      $fatal(1, "efgcn_axil_regs: ADDR_W %0d < REG_ADDR_W + 2 = %0d (instance %m)", ADDR_W,
             REG_ADDR_W + 2);
  end

  // ---- state ----------------------------------------------------------------------------
  logic                  aw_full_q, aw_full_d;    // AW holding register occupied
  logic [REG_ADDR_W-1:0] aw_addr_q, aw_addr_d;
  logic                  aw_err_q, aw_err_d;      // the held write answers SLVERR
  logic                  w_full_q, w_full_d;      // W holding register occupied
  logic [31:0]           w_data_q, w_data_d;      // strobed bytes, others zero
  logic                  w_any_q, w_any_d;        // at least one strobe bit was set
  logic                  b_valid_q, b_valid_d;
  logic                  b_err_q, b_err_d;
  logic                  ar_full_q, ar_full_d;    // AR holding register occupied
  logic [REG_ADDR_W-1:0] ar_addr_q, ar_addr_d;
  logic                  ar_err_q, ar_err_d;      // the held read answers SLVERR
  logic                  rd_wait_q, rd_wait_d;    // a read was issued last cycle
  logic                  rd_werr_q, rd_werr_d;    // ... and it answers SLVERR
  logic                  r_valid_q, r_valid_d;
  logic                  r_err_q, r_err_d;
  logic [31:0]           r_data_q, r_data_d;
  logic                  last_rd_q, last_rd_d;    // the register port last went to a read

  logic                  aw_take, w_take, ar_take;
  logic                  wr_req, rd_req, wr_go, rd_go;
  logic [31:0]           strb_mask;
  logic [REG_ADDR_W-1:0] aw_word, ar_word;
  logic                  aw_above, ar_above;      // an address bit above the map is set
  logic                  aw_ok, ar_ok;

  // The two lowest address bits are ignored (see the header).
  logic unused_addr_bits;
  assign unused_addr_bits = ^{s_axil_awaddr[1:0], s_axil_araddr[1:0]};

  // ---- AXI outputs: registers only --------------------------------------------------------
  assign s_axil_awready = !aw_full_q;
  assign s_axil_wready  = !w_full_q;
  assign s_axil_bvalid  = b_valid_q;
  assign s_axil_bresp   = b_err_q ? RESP_SLVERR : RESP_OKAY;
  assign s_axil_arready = !ar_full_q;
  assign s_axil_rvalid  = r_valid_q;
  assign s_axil_rdata   = r_data_q;
  assign s_axil_rresp   = r_err_q ? RESP_SLVERR : RESP_OKAY;

  assign aw_take = s_axil_awvalid && s_axil_awready;
  assign w_take  = s_axil_wvalid && s_axil_wready;
  assign ar_take = s_axil_arvalid && s_axil_arready;

  // ---- register-port arbitration: one access per cycle, round robin ------------------------
  assign wr_req = aw_full_q && w_full_q && !b_valid_q;
  assign rd_req = ar_full_q && !rd_wait_q && !r_valid_q;
  assign wr_go  = wr_req && (!rd_req || last_rd_q);
  assign rd_go  = rd_req && !wr_go;

  assign reg_wr_o    = wr_go && w_any_q && !aw_err_q;
  assign reg_rd_o    = rd_go && !ar_err_q;
  assign reg_addr_o  = wr_go ? aw_addr_q : ar_addr_q;
  assign reg_wdata_o = w_data_q;

  assign aw_word = s_axil_awaddr[REG_ADDR_W+1:2];
  assign ar_word = s_axil_araddr[REG_ADDR_W+1:2];
  assign aw_above = (s_axil_awaddr >> (REG_ADDR_W + 2)) != '0;
  assign ar_above = (s_axil_araddr >> (REG_ADDR_W + 2)) != '0;
  assign aw_ok = !aw_above && WR_MAP[aw_word];
  assign ar_ok = !ar_above && RD_MAP[ar_word];
  assign strb_mask = {{8{s_axil_wstrb[3]}}, {8{s_axil_wstrb[2]}}, {8{s_axil_wstrb[1]}},
                      {8{s_axil_wstrb[0]}}};

  always_comb begin
    aw_full_d = aw_full_q;
    aw_addr_d = aw_addr_q;
    aw_err_d  = aw_err_q;
    w_full_d  = w_full_q;
    w_data_d  = w_data_q;
    w_any_d   = w_any_q;
    b_valid_d = b_valid_q;
    b_err_d   = b_err_q;
    ar_full_d = ar_full_q;
    ar_addr_d = ar_addr_q;
    ar_err_d  = ar_err_q;
    rd_wait_d = rd_go;
    rd_werr_d = rd_go && ar_err_q;
    r_valid_d = r_valid_q;
    r_err_d   = r_err_q;
    r_data_d  = r_data_q;
    last_rd_d = last_rd_q;

    // write path: fill the holding registers, issue, answer
    if (aw_take) begin
      aw_full_d = 1'b1;
      aw_addr_d = aw_word;
      aw_err_d  = !aw_ok;
    end
    if (w_take) begin
      w_full_d = 1'b1;
      w_data_d = s_axil_wdata & strb_mask;
      w_any_d  = |s_axil_wstrb;
    end
    if (wr_go) begin         // aw_take/w_take are impossible now: both registers are full
      aw_full_d = 1'b0;
      w_full_d  = 1'b0;
      b_valid_d = 1'b1;      // b_valid_q was low (wr_req)
      b_err_d   = aw_err_q;
      last_rd_d = 1'b0;
    end else if (s_axil_bready) begin
      b_valid_d = 1'b0;
    end

    // read path: fill the holding register, issue, capture one cycle later, answer
    if (ar_take) begin       // ar_full_q is low, so rd_go is low
      ar_full_d = 1'b1;
      ar_addr_d = ar_word;
      ar_err_d  = !ar_ok;
    end
    if (rd_go) begin
      ar_full_d = 1'b0;
      last_rd_d = 1'b1;
    end
    if (rd_wait_q) begin     // r_valid_q is low: it was low at rd_go and nothing set it
      r_valid_d = 1'b1;
      r_data_d  = rd_werr_q ? 32'd0 : reg_rdata_i;
      r_err_d   = rd_werr_q;
    end else if (s_axil_rready) begin
      r_valid_d = 1'b0;
    end
  end

  // data registers: no reset needed (qualified by the *_full / *_valid flags)
  always_ff @(posedge clk_i) begin
    w_data_q <= w_data_d;
    r_data_q <= r_data_d;
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      aw_full_q <= 1'b0;
      aw_addr_q <= '0;
      aw_err_q  <= 1'b0;
      w_full_q  <= 1'b0;
      w_any_q   <= 1'b0;
      b_valid_q <= 1'b0;
      b_err_q   <= 1'b0;
      ar_full_q <= 1'b0;
      ar_addr_q <= '0;
      ar_err_q  <= 1'b0;
      rd_wait_q <= 1'b0;
      rd_werr_q <= 1'b0;
      r_valid_q <= 1'b0;
      r_err_q   <= 1'b0;
      last_rd_q <= 1'b0;
    end else begin
      aw_full_q <= aw_full_d;
      aw_addr_q <= aw_addr_d;
      aw_err_q  <= aw_err_d;
      w_full_q  <= w_full_d;
      w_any_q   <= w_any_d;
      b_valid_q <= b_valid_d;
      b_err_q   <= b_err_d;
      ar_full_q <= ar_full_d;
      ar_addr_q <= ar_addr_d;
      ar_err_q  <= ar_err_d;
      rd_wait_q <= rd_wait_d;
      rd_werr_q <= rd_werr_d;
      r_valid_q <= r_valid_d;
      r_err_q   <= r_err_d;
      last_rd_q <= last_rd_d;
    end
  end

endmodule

`resetall
