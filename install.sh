#!/usr/bin/env bash
# Installs everything bonus-her needs on a fresh Debian machine, idempotently:
# the LaTeX packages for the report (apt, when root) and a virtual environment .venv with the
# package, the pipeline and the test tools: every package at the exact version and hash of
# envs/requirements.lock, then bonus_her itself (editable, no further dependencies).
set -euo pipefail
cd "$(dirname "$0")"

# The TeX packages build paper.pdf only; without root (a cluster's login node) or without
# apt they are skipped with one line, and the pipeline builds everything else.
# A tool is there when PATH holds it as an executable file (bash's `command -v` also names
# files that cannot run).
have() { local path; path=$(command -v "$1") && [[ -f $path && -x $path ]]; }
latex_packages=(latexmk texlive-latex-base texlive-latex-recommended texlive-latex-extra texlive-fonts-recommended lmodern poppler-utils)
if have dpkg && dpkg -s "${latex_packages[@]}" >/dev/null 2>&1; then
  :
elif [[ $(id -u) -eq 0 ]] && have apt-get; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${latex_packages[@]}" >/dev/null
elif ! have latexmk; then
  echo "install.sh: no latexmk and no root to install it: paper.pdf will not be built (every table, its .tex and every figure will); to get it, ask for the Debian packages ${latex_packages[*]}, or put any TeX Live with latexmk on PATH" >&2
fi

python=${PYTHON:-python3.11}
if [[ ! -x .venv/bin/python ]]; then
  "$python" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q --require-hashes -r envs/requirements.lock
.venv/bin/python -m pip install -q --no-deps -e .
echo "installed: $(.venv/bin/python -c 'import bonus_her, torch, mujoco; print("bonus-her", bonus_her.__version__, "torch", torch.__version__, "mujoco", mujoco.__version__)')"
