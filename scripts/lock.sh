#!/usr/bin/env bash
# Regenerate requirements/constraints.txt: the exact versions that a clean Python 3.11 venv gets
# for `pip install -e '.[test]'` today. Run from the repository root: bash scripts/lock.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$(mktemp -d)/venv
python3.11 -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip
# No constraint file of ours (nor the machine's) may shape the resolution being recorded.
PIP_CONSTRAINT= "$venv/bin/python" -m pip install -q -e '.[test]'
out=requirements/constraints.txt
{
  echo "# Pinned versions for reproducible installs (pip constraints, not requirements: a pin"
  echo "# only takes effect for a package that pyproject.toml asks for, directly or not)."
  echo "# Use:        PIP_CONSTRAINT=requirements/constraints.txt python -m pip install -e '.[test]'"
  echo "#             (or: python -m pip install -c requirements/constraints.txt '.[test]')"
  echo "# Regenerate: bash scripts/lock.sh   (a clean Python 3.11 venv, pip freeze of '.[test]')"
  echo "# Made with $("$venv/bin/python" --version), $("$venv/bin/python" -m pip --version | cut -d' ' -f1-2)."
  "$venv/bin/python" -m pip freeze --exclude-editable | LC_ALL=C sort -f -t= -k1,1
} > "$out.tmp"
mv "$out.tmp" "$out"
rm -rf "$(dirname "$venv")"
echo "wrote $out ($(grep -c '==' "$out") pins)"
