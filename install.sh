#!/usr/bin/env bash
# Install Synergy and everything its tests need: the README's install command.
#   system packages (Debian): Mesa EGL for offscreen MuJoCo rendering, Chromium for the HTML report check
#   Python packages (PyPI): this distribution with its dev tools, and the CPG biped plugin distribution, at the
#   versions in constraints.txt (or the newest allowed by pyproject.toml with --newest)
set -euo pipefail
cd "$(dirname "$0")"
packages=(libegl1 libgl1-mesa-dri chromium)
if ! dpkg -s "${packages[@]}" >/dev/null 2>&1; then
    if [ "$(id -u)" -eq 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${packages[@]}" >/dev/null
    else
        echo "install.sh: please install the Debian packages ${packages[*]} (sudo apt-get install ...)" >&2
    fi
fi
python -m pip install --quiet --upgrade pip
# the exact versions CI tests (constraints.txt); `bash install.sh --newest` takes the newest that pyproject.toml allows
if [ "${1:-}" = "--newest" ]; then
    python -m pip install --quiet --upgrade --upgrade-strategy eager -e ".[dev]" -e plugins/cpg_biped
else
    python -m pip install --quiet -c constraints.txt -e ".[dev]" -e plugins/cpg_biped
fi
