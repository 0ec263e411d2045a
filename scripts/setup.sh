#!/usr/bin/env bash
# One-command set-up: a virtual environment with pinned tools, plus Icarus from Debian.
# Idempotent: a second run only checks what is there.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
venv="${EFGCN_VENV:-$here/.venv}"

# Debian packages the flow needs: Icarus (second simulator), tclsh (Vivado-flow check), make,
# ccache, clang.
missing=()
command -v iverilog >/dev/null 2>&1 || missing+=(iverilog)
command -v tclsh >/dev/null 2>&1 || missing+=(tcl)
command -v make >/dev/null 2>&1 || missing+=(make)
# ccache: Verilator builds reuse its runtime objects (efgcn/sim/build.py OBJCACHE)
command -v ccache >/dev/null 2>&1 || missing+=(ccache)
# clang and llvm-profdata: the native simulation's compiler and its profile tool (build.py)
command -v clang++ >/dev/null 2>&1 || missing+=(clang)
command -v llvm-profdata >/dev/null 2>&1 || missing+=(llvm)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then sudo_cmd=""; else sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
fi

[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
stamp="$venv/.efgcn-setup-stamp"
want=$(cat "$here/requirements.txt" "$here/pyproject.toml" | sha256sum | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q -r "$here/requirements.txt"
  "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$here"
  echo "$want" > "$stamp"
fi
echo "set-up done: $venv (iverilog $(iverilog -V 2>/dev/null | head -1 | awk '{print $4}'))"
