#!/usr/bin/env bash
# System libraries for off-screen rendering (PyVista/VTK through EGL or OSMesa).
# Idempotent: installs only what is missing; needs root (or sudo) and apt.
set -euo pipefail
pkgs=(libegl1 libgl1-mesa-dri libosmesa6 libgl1 libxrender1)
missing=()
for p in "${pkgs[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "system libraries present: ${pkgs[*]}"
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "apt-get not found; install these GL libraries with your package manager: ${missing[*]}" >&2
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
