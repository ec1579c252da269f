#!/usr/bin/env bash
# One-time set-up of a fresh machine: system libraries for off-screen rendering, a virtual
# environment in .venv with the project and its tools, and DVC's git hooks-free initialisation.
# Safe to run again: finished steps are skipped.
set -euo pipefail
cd "$(dirname "$0")/.."

LLAMA_VERSION=0.3.36
WHEELS="${MATCHA_WHEEL_CACHE:-$HOME/.cache/matcha-wheels}"

if command -v apt-get >/dev/null && ! ldconfig -p | grep -q libOSMesa.so; then
  echo "== installing off-screen GL libraries (EGL, OSMesa)"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
    libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6 libgl1 >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv"
  python3.11 -m venv .venv 2>/dev/null || python3 -m venv .venv
  .venv/bin/pip install -q --upgrade pip
fi

if ! ls "$WHEELS"/llama_cpp_python-"$LLAMA_VERSION"-*.whl >/dev/null 2>&1; then
  echo "== building llama-cpp-python $LLAMA_VERSION without native CPU flags (a few minutes)"
  mkdir -p "$WHEELS"
  CMAKE_ARGS="-DGGML_NATIVE=OFF" .venv/bin/pip wheel -q --no-cache-dir --no-deps -w "$WHEELS" \
    "llama-cpp-python==$LLAMA_VERSION"
fi

echo "== installing the project and its dependencies into .venv"
# torch 2.14.1 lies on this machine's disk (pip's local index); PyPI's torchaudio 2.11 runs with it.
# llama-cpp-python's [server] extra: `python -m llama_cpp.server` serves an agent folder (README).
.venv/bin/pip install -q --find-links "$WHEELS" "torch==2.14.1" "llama-cpp-python[server]==$LLAMA_VERSION" -e ".[dev]"
echo "== set-up done"
