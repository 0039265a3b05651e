#!/usr/bin/env bash
# Writes envs/requirements-cuda.lock (or the file given as the one argument): the CPU lock,
# envs/requirements.lock, with PyPI's CUDA build of torch in place of its CPU build, plus the
# packages that build needs (cuda-*, nvidia-*, triton). Every other package is held to the CPU
# lock's version as a constraint, so the two locks differ there only (tests/test_cuda_lock.py).
# The resolver is uv, at a fixed version, against PyPI alone, for CPython 3.11 on Linux x86_64
# (torch's wheel is manylinux_2_28); it writes every file's sha256 from PyPI's listing.
# Run it after regenerating the CPU lock (docs/DEVELOPMENT.md); it takes about a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-envs/requirements-cuda.lock}
uv_version=0.13.8
# Only files uploaded before this moment are candidates, so a rerun gives the same pins where
# torch's requirements leave a range (cuda-bindings, nvidia-nvjitlink): move it with the pins.
resolved_before=2026-12-22T00:00:00Z

# PyPI alone: this machine's pip and uv settings (local wheel folders, a constraints file,
# another index) must not shape a lock meant for every GPU node.
while read -r name; do unset "$name"; done < <(compgen -e | grep -E '^(PIP|UV)_' || true)
export PIP_CONFIG_FILE=/dev/null

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"${PYTHON:-python3.11}" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --isolated --disable-pip-version-check "uv==$uv_version"
grep -E '^[A-Za-z0-9_.-]+==' envs/requirements.lock | sed 's/ \\$//' | grep -v -i '^torch==' >"$work/cpu-pins.txt"
"$work/venv/bin/uv" pip compile --no-config --quiet pyproject.toml --extra pipeline --extra dev \
  --constraint "$work/cpu-pins.txt" --exclude-newer "$resolved_before" --generate-hashes \
  --python-version 3.11 --python-platform x86_64-manylinux_2_28 --no-header --no-annotate \
  --output-file "$work/pins.txt"

{
  cat <<EOF
# Every Python package of the project for a GPU node: envs/requirements.lock with torch's CUDA
# build (CUDA 13.0; it needs an NVIDIA driver of 580 or newer) and the CUDA packages it needs,
# each with the sha256 of every file PyPI holds of it. CPython 3.11, Linux x86_64 (glibc 2.28
# or newer). \`TORCH=cuda bash install.sh\` installs it, from PyPI alone. Do not edit: written by
# envs/make_cuda_lock.sh (uv $uv_version, files uploaded before $resolved_before).
EOF
  cat "$work/pins.txt"
} >"$out.partial"
mv "$out.partial" "$out"
echo "make_cuda_lock.sh: wrote $out ($(grep -c '^[A-Za-z0-9_.-]*==' "$out") packages)"
