"""The cocotb testbench library of EFGCN, installed with the package (pyproject package-dir).

* `clock.TB`: clock + synchronous reset idiom every test starts from; `watchdog`: deadlines.
* `scoreboard.Scoreboard`: in-order, bit-exact transaction checker.
* `runner.run`: build + run one RTL module on Verilator or Icarus and fail loudly;
  `cli` (`python -m efgcn_tb.cli MODULE`, behind `make -C sim sim MODULE=...`).
* event half: `tokens` (token transactions, driver, monitor), `pauses` (valid/ready pause
  patterns), `token_stimulus` (golden tokens), `directed` (input beats, directed streams),
  `events_driver` (64-bit input beats), `variants` (conv1 test configurations).
* sync half: `channels` (configurations, generated sources, feature-memory words).
* whole core: `top_build` (sources, build folder, flags, `run_top`), `top_driver` (TopTB),
  `top_stimulus` (streams), `top_bench` and `top_debug` (cocotb measurements, debugging aids).
* benches: `bench_top`, `bench_latency`, `bench_event_half`, `bench_sync_half`
  (scripts/bench_*.py start them).
"""
