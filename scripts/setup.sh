#!/usr/bin/env bash
# Installs prix's build dependencies from Debian 12 packages. Safe to run twice.
set -euo pipefail
PKGS=(build-essential cmake ninja-build ccache pkg-config
      libtorch-dev libopenblas0-pthread libgloo-dev
      libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
      libgeos-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libsqlite3-dev
      libgtest-dev libzip-dev pkg-config libjpeg-dev libpng-dev libgif-dev libssl-dev libproj-dev)
# The NAVSIM test fixture (tests/fixtures/navsim/*.py) is written by Debian's python3.
PKGS+=(python3 python3-numpy python3-pil python3-pyproj)
# The Python module `prix` (python/, docs/python.md) and its tests: headers, pybind11, pytest.
PKGS+=(python3-dev pybind11-dev python3-pytest)
# The report's browser test (tests/browser/report_test.js): Debian's chromium, headless.
PKGS+=(chromium)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# node and npm drive chromium (any Node.js >= 18, e.g. Debian's nodejs + npm).
command -v node >/dev/null && command -v npm >/dev/null || missing+=(nodejs npm)
if ((${#missing[@]})); then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "[setup] installing: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "[setup] all packages present"
fi
# puppeteer-core for the browser test, pinned by tests/browser/package-lock.json.
browser="$(dirname "$0")/../tests/browser"
if [ ! -f "$browser/node_modules/puppeteer-core/package.json" ] || [ "$browser/package-lock.json" -nt "$browser/node_modules/.package-lock.json" ]; then
  echo "[setup] npm ci in tests/browser (puppeteer-core)"
  (cd "$browser" && npm ci --no-audit --no-fund --loglevel=error)
fi
