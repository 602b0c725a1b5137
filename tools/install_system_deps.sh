#!/usr/bin/env bash
# System libraries for off-screen rendering (PyVista/VTK through EGL or OSMesa), and Debian's
# chromium: the headless browser that tests/test_viewer_browser.py drives through Playwright
# (pointed at /usr/bin/chromium: no browser download).
#
# Idempotent: installs only what is missing, through apt, as root or with password-less sudo.
# It never blocks the command after it: without apt, root or sudo (or when apt fails) it prints
# what to install and exits 0 — the core library needs none of these, only the pictures, the
# relighting views and the viewer's browser test do (that test skips without chromium).
set -uo pipefail
pkgs=(libegl1 libgl1-mesa-dri libosmesa6 libgl1 libxrender1 chromium)
missing=()
for p in "${pkgs[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "system libraries present: ${pkgs[*]}"
  exit 0
fi
advise() {
  echo "install_system_deps: $1; off-screen rendering and the browser test need:" >&2
  echo "  ${missing[*]}" >&2
  echo "  (Debian/Ubuntu: sudo apt-get install ${missing[*]}); continuing without them" >&2
  exit 0
}
command -v apt-get >/dev/null 2>&1 || advise "apt-get not found"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true >/dev/null 2>&1; then
    SUDO="sudo -n"
  else
    advise "not root and no password-less sudo"
  fi
fi
$SUDO apt-get update -qq || advise "apt-get update failed"
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
  "${missing[@]}" || advise "apt-get install failed"
