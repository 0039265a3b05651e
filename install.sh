#!/usr/bin/env bash
# Installs everything bonus-her needs on a fresh Debian machine, idempotently:
# the LaTeX packages for the report (apt, when root) and a virtual environment .venv with the
# package, the pipeline and the test tools: every package at the exact version and hash of
# envs/requirements.lock, then bonus_her itself (editable, no further dependencies).
# TORCH=cuda (on a GPU node) installs envs/requirements-cuda.lock instead: the same packages
# with torch's CUDA build, about 3 GB from PyPI. Its last line says whether CUDA is usable.
set -euo pipefail
cd "$(dirname "$0")"

case ${TORCH:-cpu} in
  cpu)
    lock=envs/requirements.lock
    pip_source=()
    ;;
  cuda)
    lock=envs/requirements-cuda.lock
    # PyPI alone, whatever pip is set up to read: a local wheel folder or extra index may hold
    # torch's CPU build, which pip would take for torch==2.13.0 and then refuse for its hash.
    export PIP_CONFIG_FILE=/dev/null
    pip_source=(--isolated --disable-pip-version-check)
    ;;
  *)
    echo "install.sh: TORCH=$TORCH is not allowed: cpu (the default) or cuda" >&2
    exit 2
    ;;
esac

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
pip=(.venv/bin/python -m pip "${pip_source[@]}")
"${pip[@]}" install -q --upgrade pip
# pip keeps an installed torch whose public version matches the pin (2.13.0+cpu for
# torch==2.13.0): a .venv switched to the other build drops its torch first.
wanted=$(sed -n 's/^torch==\([^ ]*\) .*/\1/p' "$lock")
installed=$(.venv/bin/python -c 'from importlib.metadata import version; print(version("torch"))' 2>/dev/null || true)
if [[ -n $installed && $installed != "$wanted" ]]; then
  "${pip[@]}" uninstall -q -y torch
fi
"${pip[@]}" install -q --require-hashes -r "$lock"
"${pip[@]}" install -q --no-deps -e .
echo "installed: $(.venv/bin/python -c 'import bonus_her, mujoco; from bonus_her.agent.device import torch_cuda; print("bonus-her", bonus_her.__version__, "mujoco", mujoco.__version__ + ";", torch_cuda().describe())')"
