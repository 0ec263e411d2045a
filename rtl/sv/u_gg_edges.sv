// SPDX-License-Identifier: MIT
//
// Golden: golden/graph.py: edge_slots; test: tb/cocotb/test_u_generate_graph.py.
//
// u_gg_edges: edge generation of u_generate_graph (docs/contracts.md §4), the consumer of the
// input FIFO. Tokens are taken in order; EVENT tokens get their 29 slot records from the
// neighbourhood matrix (NM), CLOSE and RESET tokens pass through; every token leaves through
// a small output FIFO (tok_* = docs/rtl-interfaces.md), so tok_ready back-pressure is
// honoured and nothing is dropped: a token is only issued when the output FIFO is sure to
// have room for it (credit = free words minus tokens in flight).
//
// NM: BETA^2 words {tick mod 2^TICK_BITS, p, occupied}, split into NB = NM_BANKS banks (a
// power of two): cell (x, y) is in bank (x + A*y) mod NB (A = NM_BANK_A) at address
// {y, x >> log2(NB)} of that bank; each bank an inferred true dual-port RAM (u_gg_nm_ram,
// read latency 1). NB, A and the schedule come from efgcn.nm_schedule via efgcn_cfg_pkg.
//
// Schedule of one EVENT at (x0, y0) (II cycles, k = 0 .. II-1): the neighbour of slot s,
// offset (dx, dy), lies in physical bank (c_s + r) mod NB, with the slot's fixed virtual bank
// c_s = (dx + A*dy) mod NB and the event's rotation r = (x0 + A*y0) mod NB. So the schedule is
// static per virtual port vp = 2*c + p: at step k it reads slot NM_SCHED[vp*II + k] (or
// nothing); a rotation crossbar maps virtual bank c onto physical bank (c + r) mod NB, and
// the read data are rotated back in the E stage with the registered r. Virtual port
// NM_WR_PORT (bank 0) writes the event's own cell {tick, p, 1} at k = II-1 (it reads nothing
// then); the own-cell read (slot 14) comes earlier. Every virtual bank needs at most 2*II
// accesses per event (its reads, plus the write in bank 0):
//   NB = 1            : 29 reads + 1 write            -> II >= 15 (the paper; port 0 reads
//                       slots 0..13 then writes, port 1 reads slots 14..28, slot 14 at k = 0)
//   NB = 2,  A = 1    : banks {14 incl. write, 16}    -> II >= 8
//   NB = 4,  A = 1    : banks {8, 8, 6, 8}            -> II >= 4
//   NB = 8,  A = 3    : at most 4 per bank            -> II >= 2
// (A (x mod 2, y mod 2) banking does not reach II = 4: its (0,0) bank gets 9 reads + the
// write.) Read data come back at k+1 and are turned into slot records in the E stage (one
// cycle behind the issue stage; slot s is evaluated by its fixed virtual port NM_SLOT_VP[s] at
// step NM_SLOT_K[s]); the token is complete in the E stage of k = II-1 and pushed into the
// output FIFO then, while the next event (taken from the input FIFO in the cycle of the
// write) already issues its first reads: II cycles per event, sustained. The next event's
// reads come after the write, so a duplicate at the same pixel sees its predecessor (slot 14,
// dt 0). Within one cycle the ports of a bank touch distinct cells (distinct slots, and the
// write is to the own cell, whose read came earlier). Neighbours outside [0, BETA)^2 are
// absent (no read, record 0): clipping, no toroidal wrap.
//
// CLOSE: issued in one cycle. RESET: issued in one cycle (its token is pushed right away),
// then the NM is cleared, every port of every bank writing zeros, BETA^2/(2*NB) cycles,
// before the next token is taken (the input FIFO and through it the input are back-pressured
// meanwhile): no event sees stale data. rst_i starts the same clear (block RAM contents
// survive a reset).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_gg_edges
  import efgcn_cfg_pkg::*;
(
  input  wire logic                   clk_i,
  input  wire logic                   rst_i,

  // tokens from the input FIFO
  input  wire logic                   in_valid_i,
  output logic                        in_ready_o,
  input  wire logic [1:0]             in_kind_i,
  input  wire logic [BETA_W-1:0]      in_x_i,
  input  wire logic [BETA_W-1:0]      in_y_i,
  input  wire logic [TICK_BITS-1:0]   in_tick_i,
  input  wire logic                   in_p_i,

  // token stream (docs/rtl-interfaces.md)
  output logic                        tok_valid_o,
  input  wire logic                   tok_ready_i,
  output logic [1:0]                  tok_kind_o,
  output logic [BETA_W-1:0]           tok_x_o,
  output logic [BETA_W-1:0]           tok_y_o,
  output logic [TICK_BITS-1:0]        tok_tick_o,
  output logic                        tok_p_o,
  output logic [4*N_SLOTS-1:0]        tok_slots_o,

  output logic                        clearing_o  // the NM clear is running
);

  localparam int BW   = BETA_W;
  localparam int TB   = TICK_BITS;
  localparam int NS   = N_SLOTS;
  localparam int NB   = NM_BANKS;
  localparam int LNB  = $clog2(NB);
  localparam int RW   = (NB > 1) ? LNB : 1;     // rotation width
  localparam int NVP  = 2 * NB;                 // (virtual) ports: 2 per bank
  localparam int AW   = 2 * BW;                 // NM cell {y, x}
  localparam int BAW  = AW - LNB;               // address inside a bank {y, x >> log2(NB)}
  localparam int NMW  = TB + 2;                 // {tick, p, occupied}
  localparam int KW   = $clog2(II);
  localparam int CLW  = BAW - 1;                // clear counter: BETA^2/(2*NB) cycles
  localparam int OUT_DEPTH = 8;
  localparam int OCW  = $clog2(OUT_DEPTH) + 1;
  localparam int TOKW = 2 + 2 * BW + TB + 1;
  localparam int OUTW = TOKW + 4 * NS;

  localparam logic [1:0] TOK_EVENT = 2'd0, TOK_RESET = 2'd2;

  // Largest dt that a slot accepts: dx^2 + dy^2 + dt^2 <= 9 with dt <= 3 (contracts §4).
  function automatic logic [2*N_SLOTS-1:0] max_dt_table(input int n);
    logic [2*N_SLOTS-1:0] t;
    int dx, dy;
    logic [1:0] m;
    t = '0;
    for (int s = 0; s < n; s++) begin
      dx = int'($signed(SLOT_DX[3*s +: 3]));
      dy = int'($signed(SLOT_DY[3*s +: 3]));
      m = 2'd0;
      for (int d = 1; d <= 3; d++) begin
        if (dx * dx + dy * dy + d * d <= 9) m = 2'(d);
      end
      t[2*s +: 2] = m;
    end
    return t;
  endfunction
  localparam logic [2*N_SLOTS-1:0] MAX_DT = max_dt_table(N_SLOTS);

  initial begin
    if (II < 2)
      $fatal(1, "u_gg_edges: II = %0d, needs >= 2 (instance %m)", II);
    if (NB < 1 || (NB & (NB - 1)) != 0 || LNB >= BW)
      $fatal(1, "u_gg_edges: NM_BANKS = %0d must be a power of two below BETA (instance %m)",
             NB);
    if (NM_SCHED_W != 5 || NM_SLOT_VP_W != 5 || NM_SLOT_K_W != 8 ||
        $bits(NM_SCHED) != 5 * NVP * II || $bits(NM_SLOT_VP) != 5 * NS ||
        $bits(NM_SLOT_K) != 8 * NS || NM_WR_PORT < 0 || NM_WR_PORT > 1)
      $fatal(1, "u_gg_edges: NM schedule tables do not match II = %0d, NB = %0d (instance %m)",
             II, NB);
    if (SLOT_DX_W != 3 || SLOT_DY_W != 3)
      $fatal(1, "u_gg_edges: slot offset tables must be 3 bits per entry (instance %m)");
  end

  // ---- issue stage (R): the current token and its NM accesses -----------------------------
  logic              busy_q, last_issue, can_pop, pop, credit_ok, cur_event, own_we;
  logic [KW-1:0]     k_q;
  logic [1:0]        cur_kind_q;
  logic [BW-1:0]     cur_x_q, cur_y_q;
  logic [TB-1:0]     cur_tick_q;
  logic              cur_p_q;
  logic              clr_busy_q, clr_last;
  logic [CLW-1:0]    clr_cnt_q;
  logic [1:0]        inflight_q;              // issued tokens not yet in the output FIFO
  logic [OCW-1:0]    out_count;
  logic              push, out_s_ready;
  logic [RW-1:0]     rot;                     // r = (x0 + A*y0) mod NB

  assign cur_event  = (cur_kind_q == TOK_EVENT);
  assign last_issue = busy_q && (!cur_event || k_q == KW'(II - 1));
  assign own_we     = busy_q && cur_event && (k_q == KW'(II - 1));
  assign clr_last   = clr_busy_q && (clr_cnt_q == {CLW{1'b1}});
  assign credit_ok  = (32'(out_count) + 32'(inflight_q)) < 32'(OUT_DEPTH);
  assign can_pop    = credit_ok && (!busy_q || last_issue) && (!clr_busy_q || clr_last);
  assign in_ready_o = can_pop;
  assign pop        = in_valid_i && can_pop;
  assign clearing_o = clr_busy_q;
  assign rot        = (NB > 1) ? RW'(32'(cur_x_q) + 32'(NM_BANK_A) * 32'(cur_y_q)) : '0;

  // Virtual ports (2 per virtual bank): slot NM_SCHED[vp*II + k] at step k.
  logic [NVP-1:0]            v_rd, v_inr, v_en, v_we;
  logic [NVP-1:0][BAW-1:0]   v_addr;
  logic [NMW-1:0]            own_wdata;

  assign own_wdata = {cur_tick_q, cur_p_q, 1'b1};

  // (One generate block per port: Icarus re-runs an always_comb whose temporaries change
  // during its own evaluation, so no variable is shared between ports.)
  for (genvar gv = 0; gv < NVP; gv++) begin : g_issue
    logic [4:0]    s, s_tab;
    logic [BW:0]   nx, ny;
    assign s     = NM_SCHED[5 * (gv * II + int'(k_q)) +: 5];
    assign s_tab = (32'(s) < NS) ? s : '0;                 // keep the table index in range
    assign nx    = {1'b0, cur_x_q} + {{(BW-2){SLOT_DX[3*s_tab+2]}}, SLOT_DX[3*s_tab +: 3]};
    assign ny    = {1'b0, cur_y_q} + {{(BW-2){SLOT_DY[3*s_tab+2]}}, SLOT_DY[3*s_tab +: 3]};
    assign v_rd[gv]   = busy_q && cur_event && (32'(s) < NS);
    assign v_inr[gv]  = !nx[BW] && !ny[BW];                // 0 <= x+dx < BETA (and y)
    assign v_we[gv]   = (gv == NM_WR_PORT) && own_we;
    assign v_en[gv]   = v_we[gv] || (v_rd[gv] && v_inr[gv]);
    assign v_addr[gv] = v_we[gv] ? {cur_y_q, cur_x_q[BW-1:LNB]} : {ny[BW-1:0], nx[BW-1:LNB]};
  end

  // Physical ports: port p of bank b serves virtual port 2*((b - r) mod NB) + p; the clear
  // writes zeros through every port (port p: the half {p, clr_cnt} of its bank).
  logic [NVP-1:0]            p_en, p_we;
  logic [NVP-1:0][BAW-1:0]   p_addr;
  logic [NVP-1:0][NMW-1:0]   p_wdata, p_rdata;

  for (genvar gq = 0; gq < NVP; gq++) begin : g_port
    logic [RW-1:0] vc;
    int            vp;
    assign vc = (NB > 1) ? RW'(gq / 2) - rot : '0;
    assign vp = 2 * int'(vc) + (gq % 2);
    assign p_en[gq]    = clr_busy_q || v_en[vp];
    assign p_we[gq]    = clr_busy_q || v_we[vp];
    assign p_addr[gq]  = clr_busy_q ? {1'((gq % 2) != 0), clr_cnt_q} : v_addr[vp];
    assign p_wdata[gq] = clr_busy_q ? '0 : own_wdata;
  end

  for (genvar gb = 0; gb < NB; gb++) begin : g_bank
    u_gg_nm_ram #(.WIDTH(NMW), .AW(BAW)) u_nm (
      .clk_i     (clk_i),
      .a_en_i    (p_en[2*gb]),
      .a_we_i    (p_we[2*gb]),
      .a_addr_i  (p_addr[2*gb]),
      .a_wdata_i (p_wdata[2*gb]),
      .a_rdata_o (p_rdata[2*gb]),
      .b_en_i    (p_en[2*gb+1]),
      .b_we_i    (p_we[2*gb+1]),
      .b_addr_i  (p_addr[2*gb+1]),
      .b_wdata_i (p_wdata[2*gb+1]),
      .b_rdata_o (p_rdata[2*gb+1])
    );
`ifndef SYNTHESIS
    // the schedule never lets the two ports of a bank touch one cell with a write
    always @(posedge clk_i) begin
      if (!rst_i && p_en[2*gb] && p_en[2*gb+1] && (p_we[2*gb] || p_we[2*gb+1]))
        assert (p_addr[2*gb] != p_addr[2*gb+1])
          else $error("u_gg_edges: port collision in NM bank %0d", gb);
    end
`endif
  end

  always_ff @(posedge clk_i) begin
    if (pop) begin
      cur_kind_q <= in_kind_i;
      cur_x_q    <= in_x_i;
      cur_y_q    <= in_y_i;
      cur_tick_q <= in_tick_i;
      cur_p_q    <= in_p_i;
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      busy_q     <= 1'b0;
      k_q        <= '0;
      clr_busy_q <= 1'b1;                             // clear the NM after every reset
      clr_cnt_q  <= '0;
      inflight_q <= '0;
    end else begin
      if (pop) begin
        busy_q <= 1'b1;
        k_q    <= '0;
      end else if (last_issue) begin
        busy_q <= 1'b0;
      end else if (busy_q) begin
        k_q <= k_q + KW'(1);
      end
      if (pop && in_kind_i == TOK_RESET) begin
        clr_busy_q <= 1'b1;
        clr_cnt_q  <= '0;
      end else if (clr_busy_q) begin
        clr_cnt_q <= clr_cnt_q + CLW'(1);
        if (clr_last) clr_busy_q <= 1'b0;
      end
      inflight_q <= inflight_q + 2'(pop) - 2'(push);
    end
  end

  // ---- evaluation stage (E): read data -> slot records, token complete -> output FIFO ------
  logic                      e_last_q, e_act_q;
  logic [KW-1:0]             e_k_q;
  logic [RW-1:0]             e_rot_q;
  logic [NVP-1:0]            e_inr_q;
  logic [1:0]                e_kind_q;
  logic [BW-1:0]             e_x_q, e_y_q;
  logic [TB-1:0]             e_tick_q;
  logic                      e_p_q;
  logic [4*NS-1:0]           rec_q, rec_d;

  // The E-stage fields are read only with e_act_q or e_last_q, both set from a busy cycle,
  // and rec_d differs from rec_q only with e_act_q: clock enables, so idle cycles copy nothing
  always_ff @(posedge clk_i) begin
    e_act_q <= busy_q && cur_event;
    if (busy_q) begin
      e_k_q    <= k_q;
      e_rot_q  <= rot;
      e_inr_q  <= v_inr;
      e_kind_q <= cur_kind_q;
      e_x_q    <= cur_x_q;
      e_y_q    <= cur_y_q;
      e_tick_q <= cur_tick_q;
      e_p_q    <= cur_p_q;
    end
    if (e_act_q) rec_q <= rec_d;
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) e_last_q <= 1'b0;
    else       e_last_q <= last_issue;
  end

  // Per virtual port: the word it read (rotated back from bank (c + r) mod NB), its age
  // dtm = (tick - t_stored) mod 2^TB and whether the cell is in range and occupied.
  logic [NVP-1:0][TB-1:0]    v_dtm;
  logic [NVP-1:0]            v_occ, v_pol;

  for (genvar gv = 0; gv < NVP; gv++) begin : g_eval
    logic [RW-1:0]  pc;
    int             pq;
    logic [NMW-1:0] w;
    assign pc = (NB > 1) ? RW'(gv / 2) + e_rot_q : '0;
    assign pq = 2 * int'(pc) + (gv % 2);
    assign w  = p_rdata[pq];
    assign v_dtm[gv] = e_tick_q - w[NMW-1:2];
    assign v_occ[gv] = e_inr_q[gv] && w[0];
    assign v_pol[gv] = w[1];
  end

  // Slot record {pol, dt[1:0], connected}: connected iff the stored cell is occupied and
  // dtm <= the slot's largest dt (dtm <= 3, dx^2+dy^2+dtm^2 <= 9). Slot s is evaluated by its
  // virtual port NM_SLOT_VP[s] in the E stage of step NM_SLOT_K[s] (every slot once per
  // event, clipped ones with 0); otherwise its register keeps its value.
  for (genvar gs = 0; gs < NS; gs++) begin : g_rec
    localparam int VP = int'(NM_SLOT_VP[5*gs +: 5]);
    localparam int KS = int'(NM_SLOT_K[8*gs +: 8]);
    logic hit, conn;
    assign hit  = e_act_q && (32'(e_k_q) == KS);
    assign conn = v_occ[VP] && (v_dtm[VP] <= TB'(MAX_DT[2*gs +: 2]));
    assign rec_d[4*gs +: 4] = !hit ? rec_q[4*gs +: 4] :
                              conn ? {v_pol[VP], v_dtm[VP][1:0], 1'b1} : 4'd0;
  end

  // Output FIFO: {kind, x, y, tick, p, slots}; non-EVENT fields 0.
  logic [OUTW-1:0] push_data, out_data;
  always_comb begin
    push = e_last_q;
    if (e_kind_q == TOK_EVENT)
      push_data = {e_kind_q, e_x_q, e_y_q, e_tick_q, e_p_q, rec_d};
    else
      push_data = {e_kind_q, {(OUTW - 2){1'b0}}};
  end

  efgcn_fifo #(.WIDTH(OUTW), .DEPTH(OUT_DEPTH)) u_out_fifo (
    .clk_i     (clk_i),
    .rst_i     (rst_i),
    .s_valid_i (push),
    .s_ready_o (out_s_ready),
    .s_data_i  (push_data),
    .m_valid_o (tok_valid_o),
    .m_ready_i (tok_ready_i),
    .m_data_o  (out_data),
    .count_o   (out_count)
  );

  assign {tok_kind_o, tok_x_o, tok_y_o, tok_tick_o, tok_p_o, tok_slots_o} = out_data;

`ifndef SYNTHESIS
  always @(posedge clk_i) begin
    if (!rst_i) begin
      assert (!push || out_s_ready)
        else $error("u_gg_edges: output FIFO overflow (credit error)");
      assert (!(clr_busy_q && busy_q && cur_event))
        else $error("u_gg_edges: event issued during the NM clear");
    end
  end
`endif

endmodule

`resetall
