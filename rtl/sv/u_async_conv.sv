// SPDX-License-Identifier: MIT
//
// Golden: golden/layers.py: conv1; test: tb/cocotb/test_u_async_conv.py.
//
// conv1: event-driven PointNet convolution, 1 + 3 -> DIM1 (docs/contracts.md §5).
//
// Per EVENT token the 29 slot messages (those connected) and the self loop go through
// N_UNITS parallel matrix units (u_ac_unit), STEPS = ceil(30 / N_UNITS) messages each, one
// per cycle: unit u handles message u*STEPS + k at step k, where messages 0..28 are the slots
// in slot order and message 29 is the self loop (indices beyond 29 are empty). The default
// N_UNITS = ceil(30 / II) gives the paper's two units x 15 steps at II = 15; a smaller II
// just needs a larger N_UNITS. Message vector, for slot s with record {pol, dt, connected}:
//
//   [pol_code(pol), sign(dx)*POS1[|dx|], sign(dy)*POS1[|dy|], -DTC1[dt]]   (dx, dy of slot s)
//   self loop: [pol_code(p), 0, 0, 0]
//
// The units give each message's accumulators (u_ac_unit: table lookups, no multiplier); the
// running max is taken over the accumulators, and the maximum is requantised once per event:
// feat[o] = max(ZP1, q(max_messages acc[o])) = max(ZP1, max_messages q(acc[o])) (max
// aggregation + ReLU), because requantisation is monotonic (MULT >= 0). R = ceil(DIM1 / STEPS)
// shared requantisers do the DIM1 neurons in C = ceil(DIM1 / R) <= STEPS cycles, so they keep
// up with one event every STEPS cycles (b-128: 2 requantisers, where one per unit and neuron
// took 32).
//
// CLOSE and RESET tokens pass through in order with tok_feat = 0; they take one issue cycle.
//
// Flow: an accepted token is pushed at once into the payload FIFO (its fields pass through
// unchanged) and sequenced through the units; when its last message leaves the max stage its
// features enter the feature FIFO. The output pops both FIFOs together. A token is accepted
// only while the payload FIFO has room, and the feature FIFO never holds more entries than
// the payload FIFO, so nothing can overflow and back-pressure is exact.
//
// Timing: one EVENT every STEPS cycles sustained (a new token is taken in the last step of
// the previous one); latency from the input handshake to m_tok_valid_o is STEPS + C + 7
// cycles (30 at STEPS = 15, DIM1 = 16) with an idle output. s_tok_ready_o depends on
// registers only.
`resetall
`timescale 1ns / 1ps
`default_nettype none

module u_async_conv
  import efgcn_cfg_pkg::*;
  import efgcn_params_pkg::*;
#(
  parameter int N_UNITS   = (N_SLOTS + II) / II,    // ceil((N_SLOTS + 1) / II) matrix units
  // output FIFO depth (power of two); it bounds the tokens in flight, so 16 at STEPS < 4
  parameter int OUT_DEPTH = ((N_SLOTS + N_UNITS) / N_UNITS < 4) ? 16 : 8
) (
  input  wire logic                    clk_i,
  input  wire logic                    rst_i,

  // token stream in (u_generate_graph)
  input  wire logic                    s_tok_valid_i,
  output logic                         s_tok_ready_o,
  input  wire logic [1:0]              s_tok_kind_i,
  input  wire logic [BETA_W-1:0]       s_tok_x_i,
  input  wire logic [BETA_W-1:0]       s_tok_y_i,
  input  wire logic [TICK_BITS-1:0]    s_tok_tick_i,
  input  wire logic                    s_tok_p_i,
  input  wire logic [4*N_SLOTS-1:0]    s_tok_slots_i,

  // token stream out (u_maxpool), plus the conv1 features
  output logic                         m_tok_valid_o,
  input  wire logic                    m_tok_ready_i,
  output logic [1:0]                   m_tok_kind_o,
  output logic [BETA_W-1:0]            m_tok_x_o,
  output logic [BETA_W-1:0]            m_tok_y_o,
  output logic [TICK_BITS-1:0]         m_tok_tick_o,
  output logic                         m_tok_p_o,
  output logic [4*N_SLOTS-1:0]         m_tok_slots_o,
  output logic [BITS1*DIM1-1:0]        m_tok_feat_o
);

  localparam logic [1:0] TOK_EVENT = 2'd0;
  localparam int N_MSG   = N_SLOTS + 1;                        // slots + self loop
  localparam int STEPS   = (N_MSG + N_UNITS - 1) / N_UNITS;
  localparam int STEP_W  = (STEPS > 1) ? $clog2(STEPS) : 1;
  localparam int ACC_W   = ACC_W1;
  localparam int FEAT_W  = BITS1 * DIM1;
  localparam int PAY_W   = 2 + 2 * BETA_W + TICK_BITS + 1 + 4 * N_SLOTS;
  localparam int UNIT_LAT = 1;                                 // u_ac_unit latency
  localparam int NC      = 1 + UNIT_LAT;                       // control stages 1..2
  localparam logic [BITS1-1:0] ZP = BITS1'(ZP1);
  localparam logic signed [ACC_W-1:0] ACC_MIN = {1'b1, {(ACC_W - 1){1'b0}}};
  // requantisers: R of them serve the DIM1 maxima of an event in C <= STEPS cycles
  localparam int R       = (DIM1 + STEPS - 1) / STEPS;
  localparam int C       = (DIM1 + R - 1) / R;
  localparam int CW      = (C > 1) ? $clog2(C) : 1;
  localparam int D       = C + 3;                              // last step -> feature push

  initial begin
    if (N_UNITS < 1 || N_UNITS > N_MSG)
      $fatal(1, "u_async_conv: N_UNITS must be in 1..%0d, got %0d (%m)", N_MSG, N_UNITS);
    if (IN_DIM1 != 1)
      $fatal(1, "u_async_conv: conv1 takes one input feature (polarity), IN_DIM1 = %0d (%m)",
             IN_DIM1);
    if (DIM1 < 1 || BITS1 < 1)
      $fatal(1, "u_async_conv: DIM1 = %0d, BITS1 = %0d (%m)", DIM1, BITS1);
  end

  // ---- sequencer ---------------------------------------------------------------------------
  logic                  busy_q, ev_q, p_q;
  logic [STEP_W-1:0]     step_q;
  logic [4*N_SLOTS-1:0]  slots_q;
  logic                  last_step, accept, pay_ready;

  assign last_step     = busy_q && (!ev_q || step_q == STEP_W'(STEPS - 1));
  assign s_tok_ready_o = pay_ready && (!busy_q || last_step);
  assign accept        = s_tok_valid_i && s_tok_ready_o;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      busy_q <= 1'b0;
      step_q <= '0;
    end else if (accept) begin
      busy_q <= 1'b1;
      step_q <= '0;
    end else if (last_step) begin
      busy_q <= 1'b0;
    end else if (busy_q) begin
      step_q <= step_q + STEP_W'(1);
    end
  end

  always_ff @(posedge clk_i) begin  // token under sequencing (datapath, no reset)
    if (accept) begin
      ev_q    <= (s_tok_kind_i == TOK_EVENT);
      p_q     <= s_tok_p_i;
      slots_q <= s_tok_slots_i;
    end
  end

  // ---- issue: one message per unit: its record's polarity and dt -------------------------------
  logic [N_UNITS-1:0]   vld_d, pol_d;
  logic [2*N_UNITS-1:0] dt_d;

  always_comb begin
    for (int u = 0; u < N_UNITS; u++) begin
      int m;
      logic [3:0] rec;
      m = u * STEPS + int'(step_q);
      rec = '0;
      vld_d[u] = 1'b0;
      pol_d[u] = p_q;                              // the self loop's polarity
      dt_d[2*u +: 2] = 2'd0;
      if (m < N_SLOTS) begin
        rec = slots_q[4*m +: 4];
        vld_d[u] = busy_q && ev_q && rec[0];
        pol_d[u] = rec[3];
        dt_d[2*u +: 2] = rec[2:1];
      end else if (m == N_SLOTS) begin
        vld_d[u] = busy_q && ev_q;
      end
    end
  end

  // control pipeline, stage 1..NC: act (a step of a token), first/last step, event token
  logic [NC:1] act_q, first_q, last_q, ev_p_q;
  logic [N_UNITS-1:0] vld_q [NC];                      // vld_q[i] = stage i+1
  logic [N_UNITS-1:0] pol_q;
  logic [2*N_UNITS-1:0] dt_q;
  logic [STEP_W-1:0] k_q;

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      act_q <= '0;
    end else begin
      act_q <= {act_q[NC-1:1], busy_q};
    end
  end

  always_ff @(posedge clk_i) begin
    first_q  <= {first_q[NC-1:1], step_q == '0};
    last_q   <= {last_q[NC-1:1], last_step};
    ev_p_q   <= {ev_p_q[NC-1:1], ev_q};
    vld_q[0] <= vld_d;
    for (int i = 1; i < NC; i++) vld_q[i] <= vld_q[i-1];
    k_q   <= step_q;
    pol_q <= pol_d;
    dt_q  <= dt_d;
  end

  // ---- matrix units: accumulators ------------------------------------------------------------
  logic [N_UNITS*DIM1*ACC_W-1:0] acc_u;                // unit u, neuron o at (u*DIM1 + o)

  for (genvar u = 0; u < N_UNITS; u++) begin : g_unit
    u_ac_unit #(
      .UNIT   (u),
      .STEPS  (STEPS),
      .STEP_W (STEP_W)
    ) u_unit (
      .clk_i  (clk_i),
      .en_i   (vld_q[0][u]),
      .k_i    (k_q),
      .p_i    (pol_q[u]),
      .dt_i   (dt_q[2*u +: 2]),
      .acc_o  (acc_u[DIM1*ACC_W*u +: DIM1*ACC_W])
    );
  end

  // ---- max over units and steps (stage NC), in the accumulator domain -------------------------
  logic signed [ACC_W-1:0] run_q [DIM1];
  logic signed [ACC_W-1:0] run_d [DIM1];
  logic done;                                          // a token's last step at stage NC

  // run_d is only loaded in an active stage-NC cycle; the hold otherwise keeps a simulator
  // from comparing DIM1 * N_UNITS accumulators in every idle cycle
  always_comb begin
    logic signed [ACC_W-1:0] mx, a;
    mx = '0;
    a  = '0;
    for (int o = 0; o < DIM1; o++) run_d[o] = run_q[o];
    if (act_q[NC]) begin
      for (int o = 0; o < DIM1; o++) begin
        mx = first_q[NC] ? ACC_MIN : run_q[o];
        for (int u = 0; u < N_UNITS; u++) begin
          a = acc_u[ACC_W*(u*DIM1 + o) +: ACC_W];
          if (vld_q[NC-1][u] && a > mx) mx = a;
        end
        run_d[o] = mx;
      end
    end
    done = act_q[NC] && last_q[NC];
  end

  always_ff @(posedge clk_i) begin
    if (act_q[NC] && ev_p_q[NC]) begin
      for (int o = 0; o < DIM1; o++) run_q[o] <= run_d[o];
    end
  end

  // ---- requantisation of the maxima: R requantisers, neurons c*R .. c*R+R-1 in slice c ------
  // An event's maxima are held (hold_q) and requantised in the C cycles after its last step;
  // events are >= STEPS >= C cycles apart, so one event's slices end before the next begins.
  logic signed [ACC_W-1:0] hold_q [DIM1];
  logic                    ser_q, ser1_q, wr_q;        // slice issued / in stage 2 / written
  logic [CW-1:0]           sc_q, sc1_q, sc2_q;
  logic [BITS1-1:0]        feat_q [DIM1];
  logic [R*BITS1-1:0]      q_r;

  always_ff @(posedge clk_i) begin
    if (done && ev_p_q[NC]) begin
      for (int o = 0; o < DIM1; o++) hold_q[o] <= run_d[o];
    end
  end

  always_ff @(posedge clk_i) begin
    if (rst_i) begin
      ser_q  <= 1'b0;
      ser1_q <= 1'b0;
      wr_q   <= 1'b0;
    end else begin
      if (done && ev_p_q[NC])                   ser_q <= 1'b1;
      else if (ser_q && sc_q == CW'(C - 1))     ser_q <= 1'b0;
      ser1_q <= ser_q;
      wr_q   <= ser1_q;
    end
  end

  always_ff @(posedge clk_i) begin
    if (done && ev_p_q[NC]) sc_q <= '0;
    else if (ser_q)         sc_q <= sc_q + CW'(1);
    sc1_q <= sc_q;
    sc2_q <= sc1_q;
  end

  for (genvar r = 0; r < R; r++) begin : g_rq
    logic signed [ACC_W-1:0] a;
    always_comb begin
      a = '0;
      for (int c = 0; c < C; c++) begin
        if (c * R + r < DIM1 && sc_q == CW'(c)) a = hold_q[c * R + r];
      end
    end
    efgcn_requant #(
      .ACC_W (ACC_W),
      .MULT  (MULT1),
      .SHIFT (SHIFT1),
      .ZP    (ZP1),
      .BITS  (BITS1)
    ) u_rq (
      .clk_i (clk_i),
      .en_i  (ser_q || ser1_q),
      .acc_i (a),
      .q_o   (q_r[BITS1*r +: BITS1])
    );
  end

  // feat[o] = max(ZP1, q(max acc)) = max(ZP1, max_messages q(acc)): requantisation is
  // monotonic (MULT >= 0, floor shift, clamp), so it commutes with the max
  always_ff @(posedge clk_i) begin
    if (wr_q) begin
      for (int c = 0; c < C; c++) begin
        for (int r = 0; r < R; r++) begin
          if (c * R + r < DIM1 && sc2_q == CW'(c))
            feat_q[c * R + r] <= (q_r[BITS1*r +: BITS1] > ZP) ? q_r[BITS1*r +: BITS1] : ZP;
        end
      end
    end
  end

  // every token's features enter the FIFO D cycles after its last step (an event's last slice
  // is written in cycle D - 1), in token order; CLOSE and RESET carry zeros
  logic [D-1:0] push_q, pev_q;
  logic [FEAT_W-1:0] feat_d;
  logic feat_push;

  always_ff @(posedge clk_i) begin
    if (rst_i) push_q <= '0;
    else       push_q <= {push_q[D-2:0], done};
    pev_q <= {pev_q[D-2:0], ev_p_q[NC]};
  end

  always_comb begin
    for (int o = 0; o < DIM1; o++) feat_d[BITS1*o +: BITS1] = pev_q[D-1] ? feat_q[o] : '0;
    feat_push = push_q[D-1];
  end

  // ---- output FIFOs ------------------------------------------------------------------------
  logic pay_valid, feat_valid, feat_ready, pop;
  logic [PAY_W-1:0] pay_out;
  logic [$clog2(OUT_DEPTH):0] unused_count_pay, unused_count_feat;

  efgcn_fifo #(
    .WIDTH (PAY_W),
    .DEPTH (OUT_DEPTH)
  ) u_pay_fifo (
    .clk_i     (clk_i),
    .rst_i     (rst_i),
    .s_valid_i (accept),
    .s_ready_o (pay_ready),
    .s_data_i  ({s_tok_kind_i, s_tok_x_i, s_tok_y_i, s_tok_tick_i, s_tok_p_i, s_tok_slots_i}),
    .m_valid_o (pay_valid),
    .m_ready_i (pop),
    .m_data_o  (pay_out),
    .count_o   (unused_count_pay)
  );

  efgcn_fifo #(
    .WIDTH (FEAT_W),
    .DEPTH (OUT_DEPTH)
  ) u_feat_fifo (
    .clk_i     (clk_i),
    .rst_i     (rst_i),
    .s_valid_i (feat_push),
    .s_ready_o (feat_ready),
    .s_data_i  (feat_d),
    .m_valid_o (feat_valid),
    .m_ready_i (pop),
    .m_data_o  (m_tok_feat_o),
    .count_o   (unused_count_feat)
  );

  assign m_tok_valid_o = pay_valid && feat_valid;
  assign pop           = m_tok_valid_o && m_tok_ready_i;
  assign {m_tok_kind_o, m_tok_x_o, m_tok_y_o, m_tok_tick_o, m_tok_p_o, m_tok_slots_o} = pay_out;

`ifndef __ICARUS__
  // The feature FIFO can never be full when a token's features arrive (credit by the payload
  // FIFO); this is the invariant that makes the back-pressure exact.
  always_ff @(posedge clk_i) begin
    if (!rst_i && feat_push) begin
      assert (feat_ready) else $error("u_async_conv: feature FIFO overflow (%m)");
    end
  end
`else
  logic unused_feat_ready;
  assign unused_feat_ready = feat_ready;
`endif

endmodule

`resetall
