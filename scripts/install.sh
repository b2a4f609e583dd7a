#!/usr/bin/env bash
# Set up graspkit on a fresh machine: system libraries for headless rendering, a virtual environment (.venv) with
# graspkit (editable), its test, datagen and cluster extras (datagen: TetGen, AGPL-3.0, for the FEM; cluster: Ray) and pyrender. Idempotent: running it again only checks.
#   bash scripts/install.sh            # uses python3, creates .venv
#   GRASPKIT_VENV=/path/to/venv bash scripts/install.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=${GRASPKIT_VENV:-.venv}

# OSMesa (software OpenGL) for `graspkit render` without a display.
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get install -y -qq libosmesa6 >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq libosmesa6 >/dev/null; }
  else
    echo "install.sh: libOSMesa not found; install the system package libosmesa6 for graspkit render" >&2
  fi
fi

[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[test,datagen,cluster]" 2>&1 | grep -v "^WARNING: Location" || true
# pyrender pins PyOpenGL==3.1.0, which cannot create an OSMesa context with current Mesa; PyOpenGL>=3.1.7 comes from
# graspkit's own dependencies, pyrender itself without its pins.
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps "pyrender==0.1.45" 2>&1 | grep -v "^WARNING: Location" || true
# Chromium for the report page's browser test (graspkit report; Debian's package, as root).
if ! command -v chromium >/dev/null && ! command -v chromium-browser >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium >/dev/null; }
  else
    echo "install.sh: chromium not found; install it (Debian: apt-get install chromium) for the report page's browser test" >&2
  fi
fi
# The Khronos glTF validator (npm, Apache-2.0; js/package-lock.json pins it), which the tests run on rigged GLB files.
if command -v npm >/dev/null; then
  [ -d js/node_modules/gltf-validator ] || npm ci --prefix js --silent --no-audit --no-fund
else
  echo "install.sh: npm not found; install Node.js for the glTF validator the tests run" >&2
fi
# graspkit's own bytecode: pip compiles what it installs, but an editable install leaves graspkit's modules to be
# compiled on import, and where PYTHONDONTWRITEBYTECODE is set (as on the machines graspkit is measured on) they were
# compiled again by every command: 0.1-0.16 s of a `graspkit sample` (measured). compileall writes them regardless; a
# module edited later is recompiled as before (Python checks the source's timestamp).
"$VENV/bin/python" -m compileall -q graspkit >/dev/null
"$VENV/bin/python" -c "import graspkit, pyrender, OpenGL; print('graspkit', graspkit.__version__, 'ready in', '$VENV')"
