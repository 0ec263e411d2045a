// SPDX-License-Identifier: MIT
//
// Golden: golden/stream.py: normalise_beats; test: tb/cocotb/test_u_generate_graph.py.
//
// u_gg_normalise: the input stage of u_generate_graph (docs/contracts.md §2-§4).
//
// Input beats (64-bit AXI-Stream) -> token stream (EVENT / CLOSE / RESET) in the order of the
// golden `efgcn.golden.stream.normalise_beats(...).tokens`; refused beats produce no token
// and are counted. Three pipeline registers, valid/ready between them (a stage takes a new
// beat when it is empty or hands its beat on in the same cycle), one beat per cycle in the
// common case:
//
//   IN  the input register. Decode: kind, MALFORMED (kind 3 or reserved bits set),
//       OUT_OF_SENSOR, extended time: d = (ts - now) mod 2^32, BACKWARDS if d >= 2^31, the
//       first timed beat of a segment starts the timeline (now := ts whatever it is).
//       xn = floor(x*BETA/SENSOR_W) (and yn) by an exact constant reciprocal multiply.
//       Refused beats are counted and dropped here.
//   S2  tick arithmetic: tick = floor(now*BETA/TW) kept incrementally as (tick, rem) with
//       now*BETA = tick*TW + rem. A forward step d adds acc = rem + d*BETA: if d*BETA < 3*TW
//       (decided in IN, so acc < 4*TW) one cycle with two compares; otherwise (and for the
//       start of a segment, acc = ts*BETA) a restoring divide by the constant TW, one quotient
//       bit per cycle (Q_W + 1 cycles). Exact for every d < 2^31 and every start ts < 2^32.
//   S3  channels: keeps the open pool1 channel. Before a timed beat it emits one CLOSE token
//       per channel passed (one per cycle, holding the beat and so back-pressuring the input
//       meanwhile), then the EVENT token (ADVANCE emits none). The first timed beat of a
//       segment opens the first channel of its output period, k0*(BETA/16). RESET: if
//       started, CLOSE every channel up to the end of the current output period, then the
//       RESET token; the core is unstarted again.
//
// Only the low 32 bits of `now` are kept: the contract's 48-bit `now` is needed for nothing
// but d (32-bit) and the tick, which is kept incrementally (its counter is wide enough that
// every channel difference of one beat is exact modulo its width).
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_gg_normalise
  import efgcn_cfg_pkg::*;
(
  input  wire logic                 clk_i,
  input  wire logic                 rst_i,

  input  wire logic [63:0]          s_axis_tdata,
  input  wire logic                 s_axis_tvalid,
  output logic                      s_axis_tready,

  // Token stream towards the input FIFO. Non-EVENT fields are 0.
  output logic                      tok_valid_o,
  input  wire logic                 tok_ready_i,
  output logic [1:0]                tok_kind_o,   // 0 EVENT, 1 CLOSE, 2 RESET
  output logic [BETA_W-1:0]         tok_x_o,
  output logic [BETA_W-1:0]         tok_y_o,
  output logic [TICK_BITS-1:0]      tok_tick_o,
  output logic                      tok_p_o,

  output logic [31:0]               cnt_events_o,            // accepted EVENT beats
  output logic [31:0]               cnt_refused_malformed_o,
  output logic [31:0]               cnt_refused_sensor_o,
  output logic [31:0]               cnt_refused_backwards_o
);

  // ---- widths and constants -----------------------------------------------------------------
  localparam int BW    = BETA_W;
  localparam int TB    = TICK_BITS;
  localparam int TW    = TIME_WINDOW_US;
  localparam int TW_W  = $clog2(TW + 1);      // 2^(TW_W-1) <= TW < 2^TW_W
  localparam int ACC_W = 32 + BW;             // rem + d*BETA (d < 2^31) and ts*BETA fit
  localparam int Q_W   = ACC_W - TW_W + 1;    // any acc < 2^ACC_W <= TW * 2^Q_W
  localparam int DCW   = $clog2(Q_W + 1);
  localparam int FW    = TW_W + 2;            // fast path: acc < 4*TW < 2^FW
  localparam int TCW   = Q_W + 2;             // tick counter: one beat's step < 2^Q_W ticks
  localparam int CHW   = TCW - 2;             // pool1 channel = tick / 4
  localparam int PB    = $clog2(TICKS_PER_OUTPUT) - 2;  // log2(channels per output period)

  localparam logic [FW-1:0]    TW_F1 = FW'(TW);
  localparam logic [FW-1:0]    TW_F2 = FW'(2 * TW);
  localparam logic [FW-1:0]    TW_F3 = FW'(3 * TW);
  localparam logic [63:0]      TW3_64 = 64'(TW) * 64'd3;

  // Exact floor(c * BETA / S) for every 12-bit c by a reciprocal multiply: with
  // n = c*BETA < 2^N, N = 12 + BW, L = ceil(log2 S), SH = N + L, M = ceil(2^SH / S):
  // floor(n / S) = floor(n * M / 2^SH) (Granlund-Montgomery); M < 2^(N+2).
  localparam int CN   = 12 + BW;
  localparam int CM_W = CN + 2;
  localparam int XSH  = CN + $clog2(SENSOR_W);
  localparam int YSH  = CN + $clog2(SENSOR_H);
  localparam logic [63:0] XM64 = ((64'd1 << XSH) + 64'(SENSOR_W) - 64'd1) / 64'(SENSOR_W);
  localparam logic [63:0] YM64 = ((64'd1 << YSH) + 64'(SENSOR_H) - 64'd1) / 64'(SENSOR_H);
  localparam logic [CM_W-1:0] XM = XM64[CM_W-1:0];
  localparam logic [CM_W-1:0] YM = YM64[CM_W-1:0];

  localparam logic [1:0] KIND_EVENT = 2'd0, KIND_ADVANCE = 2'd1, KIND_RESET = 2'd2;
  localparam logic [1:0] TOK_EVENT = 2'd0, TOK_CLOSE = 2'd1, TOK_RESET = 2'd2;

  initial begin
    if (BW < 5 || (1 << BW) != BETA)
      $fatal(1, "u_gg_normalise: BETA must be a power of two >= 32 (instance %m)");
    if (TICKS_PER_OUTPUT != BETA / 4)
      $fatal(1, "u_gg_normalise: TICKS_PER_OUTPUT must be BETA/4 (instance %m)");
    if (TW < 1 || SENSOR_W < 1 || SENSOR_H < 1 || SENSOR_W > 4095 || SENSOR_H > 4095)
      $fatal(1, "u_gg_normalise: bad TIME_WINDOW_US or sensor size (instance %m)");
    if (TCW <= TB || CHW <= PB)
      $fatal(1, "u_gg_normalise: tick counter narrower than TICK_BITS (instance %m)");
  end

  // ---- stage IN: input register and decode ------------------------------------------------
  logic        run_q;          // 0 during reset: tready stays low
  logic        in_valid_q;
  logic [63:0] in_data_q;
  logic        in_done;        // the IN beat leaves (taken by S2 or dropped) this cycle
  logic        s2_ready;

  logic [1:0]  in_kind;
  logic        in_malformed, in_sensor_bad, in_backwards, in_timed, in_reset, in_event;
  logic        in_pass, in_start, in_fast;
  logic [31:0] in_ts, in_d, in_step;
  logic [11:0] in_x, in_y;
  logic        started_q;      // timeline started (IN's view)
  logic [31:0] now_q;          // extended time, low 32 bits

  // Refused beats wait for s2_ready like accepted ones: it keeps the arithmetic out of the
  // tready path (they are dropped, never stored).
  assign in_done       = in_valid_q && s2_ready;
  assign s_axis_tready = run_q && (!in_valid_q || in_done);

  always_comb begin
    in_kind       = in_data_q[63:62];
    in_ts         = in_data_q[31:0];
    in_x          = in_data_q[43:32];
    in_y          = in_data_q[55:44];
    in_malformed  = (in_kind == 2'd3) || (in_data_q[61:57] != 5'd0);
    in_reset      = !in_malformed && (in_kind == KIND_RESET);
    in_event      = !in_malformed && (in_kind == KIND_EVENT);
    in_sensor_bad = in_event && ((in_x >= 12'(SENSOR_W)) || (in_y >= 12'(SENSOR_H)));
    in_timed      = (in_event && !in_sensor_bad) || (!in_malformed && in_kind == KIND_ADVANCE);
    in_d          = in_ts - now_q;                  // (ts - now) mod 2^32
    in_start      = in_timed && !started_q;
    in_backwards  = in_timed && started_q && in_d[31];
    in_pass       = in_reset || (in_timed && !in_backwards);
    in_step       = in_start ? in_ts : in_d;        // BETA * in_step is added to now*BETA
    in_fast       = (64'({in_step, {BW{1'b0}}}) < TW3_64);
  end

  // Normalised coordinates (used for EVENT beats only; x < SENSOR_W there).
  logic [12+CM_W-1:0] xprod, yprod;
  logic [BW-1:0]      in_xn, in_yn;
  assign xprod = (12+CM_W)'(in_x) * (12+CM_W)'(XM);
  assign yprod = (12+CM_W)'(in_y) * (12+CM_W)'(YM);
  assign in_xn = xprod[XSH-BW +: BW];
  assign in_yn = yprod[YSH-BW +: BW];

  always_ff @(posedge clk_i) begin
    if (s_axis_tready && s_axis_tvalid) in_data_q <= s_axis_tdata;
  end

  logic [31:0] cnt_ev_q, cnt_mal_q, cnt_sen_q, cnt_bwd_q;
  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      run_q      <= 1'b0;
      in_valid_q <= 1'b0;
      started_q  <= 1'b0;
      now_q      <= '0;
      cnt_ev_q   <= '0;
      cnt_mal_q  <= '0;
      cnt_sen_q  <= '0;
      cnt_bwd_q  <= '0;
    end else begin
      run_q <= 1'b1;
      if (s_axis_tready) in_valid_q <= s_axis_tvalid;
      if (in_done) begin
        if (in_timed && !in_backwards) begin
          now_q     <= in_ts;                       // now += d
          started_q <= 1'b1;
        end
        if (in_reset) started_q <= 1'b0;
        if (in_malformed) cnt_mal_q <= cnt_mal_q + 32'd1;
        if (in_sensor_bad) cnt_sen_q <= cnt_sen_q + 32'd1;
        if (in_backwards) cnt_bwd_q <= cnt_bwd_q + 32'd1;
        if (in_event && in_pass) cnt_ev_q <= cnt_ev_q + 32'd1;
      end
    end
  end

  assign cnt_events_o            = cnt_ev_q;
  assign cnt_refused_malformed_o = cnt_mal_q;
  assign cnt_refused_sensor_o    = cnt_sen_q;
  assign cnt_refused_backwards_o = cnt_bwd_q;

  // ---- stage S2: tick and remainder --------------------------------------------------------
  logic             s2_valid_q, s2_start_q, s2_fast_q, s2_p_q;
  logic [1:0]       s2_kind_q;
  logic [31:0]      s2_step_q;
  logic [BW-1:0]    s2_x_q, s2_y_q;
  logic [TCW-1:0]   tick_q, tick_new;
  logic [TW_W-1:0]  rem_q;
  logic             s2_done, s3_ready, s2_timed, s2_res_ok;

  logic [ACC_W-1:0] acc;
  logic [FW-1:0]    acc_f;
  logic [1:0]       q_fast;
  logic [FW-1:0]    r_fast;
  logic [Q_W-1:0]   q_sel;
  logic [TW_W-1:0]  r_sel;

  logic             div_busy_q, div_done_q;
  logic [DCW-1:0]   div_cnt_q;
  logic [TW_W-1:0]  div_rem_q, div_rem_d;
  logic [Q_W-1:0]   div_quo_q;
  logic [TW_W:0]    div_t;
  logic             div_ge, div_load;

  assign s2_timed  = (s2_kind_q != KIND_RESET);
  assign s2_res_ok = !s2_timed || s2_fast_q || div_done_q;
  assign s2_done   = s2_valid_q && s2_res_ok && s3_ready;
  assign s2_ready  = !s2_valid_q || s2_done;

  always_comb begin
    acc = (s2_start_q ? ACC_W'(0) : ACC_W'(rem_q)) + ACC_W'({s2_step_q, {BW{1'b0}}});
    // fast path (s2_fast_q): acc < 4*TW, so FW bits hold it
    acc_f = FW'(acc);
    if (acc_f >= TW_F3) begin
      q_fast = 2'd3;
      r_fast = acc_f - TW_F3;
    end else if (acc_f >= TW_F2) begin
      q_fast = 2'd2;
      r_fast = acc_f - TW_F2;
    end else if (acc_f >= TW_F1) begin
      q_fast = 2'd1;
      r_fast = acc_f - TW_F1;
    end else begin
      q_fast = 2'd0;
      r_fast = acc_f;
    end
    q_sel    = s2_fast_q ? Q_W'(q_fast) : div_quo_q;
    r_sel    = s2_fast_q ? TW_W'(r_fast) : div_rem_q;
    tick_new = (s2_start_q ? TCW'(0) : tick_q) + TCW'(q_sel);
    // one restoring-division step: shift the next dividend bit in, subtract TW if it fits
    div_t     = {div_rem_q, div_quo_q[Q_W-1]};
    div_ge    = (div_t >= (TW_W+1)'(TW));
    div_rem_d = div_ge ? TW_W'(div_t - (TW_W+1)'(TW)) : TW_W'(div_t);
    div_load  = s2_valid_q && s2_timed && !s2_fast_q && !div_busy_q && !div_done_q;
  end

  always_ff @(posedge clk_i) begin
    if (s2_ready) begin
      s2_kind_q  <= in_kind;
      s2_start_q <= in_start;
      s2_fast_q  <= in_fast;
      s2_step_q  <= in_step;
      s2_x_q     <= in_xn;
      s2_y_q     <= in_yn;
      s2_p_q     <= in_data_q[56];
    end
    if (div_load) begin
      div_rem_q <= TW_W'(acc[ACC_W-1:Q_W]);        // < 2^(TW_W-1) <= TW
      div_quo_q <= acc[Q_W-1:0];
    end else if (div_busy_q) begin
      div_rem_q <= div_rem_d;
      div_quo_q <= {div_quo_q[Q_W-2:0], div_ge};
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      s2_valid_q <= 1'b0;
      div_busy_q <= 1'b0;
      div_done_q <= 1'b0;
      div_cnt_q  <= '0;
      tick_q     <= '0;
      rem_q      <= '0;
    end else begin
      if (s2_ready) s2_valid_q <= in_done && in_pass;
      if (div_load) begin
        div_busy_q <= 1'b1;
        div_cnt_q  <= DCW'(Q_W);
      end else if (div_busy_q) begin
        div_cnt_q <= div_cnt_q - DCW'(1);
        if (div_cnt_q == DCW'(1)) begin
          div_busy_q <= 1'b0;
          div_done_q <= 1'b1;
        end
      end
      if (s2_done) begin
        div_done_q <= 1'b0;
        if (s2_timed) begin
          tick_q <= tick_new;
          rem_q  <= r_sel;
        end
      end
    end
  end

  // ---- stage S3: channels, CLOSE tokens ----------------------------------------------------
  logic             s3_valid_q, s3_p_q, s3_done, started3_q, need_close, out_fire;
  logic [1:0]       s3_kind_q;
  logic [BW-1:0]    s3_x_q, s3_y_q;
  logic [TCW-1:0]   s3_tick_q;
  logic [CHW-1:0]   open_chan_q, s3_chan;

  assign s3_chan    = s3_tick_q[TCW-1:2];
  // RESET while started: flush (close the open channel, repeat to the end of its period)
  assign need_close = (s3_kind_q == KIND_RESET) ? started3_q : (open_chan_q != s3_chan);
  assign tok_valid_o = s3_valid_q && (need_close || s3_kind_q != KIND_ADVANCE);
  assign out_fire    = tok_valid_o && tok_ready_i;
  assign s3_done     = s3_valid_q && !need_close && (s3_kind_q == KIND_ADVANCE || tok_ready_i);
  assign s3_ready    = !s3_valid_q || s3_done;

  always_comb begin
    tok_kind_o = TOK_CLOSE;
    tok_x_o    = '0;
    tok_y_o    = '0;
    tok_tick_o = '0;
    tok_p_o    = 1'b0;
    if (!need_close) begin
      if (s3_kind_q == KIND_RESET) begin
        tok_kind_o = TOK_RESET;
      end else begin
        tok_kind_o = TOK_EVENT;
        tok_x_o    = s3_x_q;
        tok_y_o    = s3_y_q;
        tok_tick_o = s3_tick_q[TB-1:0];
        tok_p_o    = s3_p_q;
      end
    end
  end

  always_ff @(posedge clk_i) begin
    if (s3_ready) begin
      s3_kind_q <= s2_kind_q;
      s3_x_q    <= s2_x_q;
      s3_y_q    <= s2_y_q;
      s3_p_q    <= s2_p_q;
      s3_tick_q <= tick_new;
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      s3_valid_q  <= 1'b0;
      started3_q  <= 1'b0;
      open_chan_q <= '0;
    end else begin
      if (s3_ready) s3_valid_q <= s2_done;
      if (out_fire && need_close) begin
        open_chan_q <= open_chan_q + CHW'(1);
        if (s3_kind_q == KIND_RESET && open_chan_q[PB-1:0] == {PB{1'b1}})
          started3_q <= 1'b0;                       // closed the last channel of the period
      end
      if (s2_done && s2_start_q) begin              // the first channel of k0's period
        open_chan_q <= {tick_new[TCW-1:2+PB], {PB{1'b0}}};
        started3_q  <= 1'b1;
      end
    end
  end

  logic unused_ok;
  assign unused_ok = ^{xprod, yprod, XM64, YM64, r_fast};

endmodule

`resetall
