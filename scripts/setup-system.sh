#!/usr/bin/env bash
# Install the Debian system libraries NDI Studio needs, only those that are missing.
#   libusb-1.0-0, libgomp1  : Open3D's shared libraries
#   libegl1, libgl1, libegl-mesa0, libgl1-mesa-dri, libglx-mesa0 : Mesa's software OpenGL
#       (llvmpipe), which Filament's OpenGL backend (Open3D 0.19) draws the window with
#       (GLX) and the report pictures with (EGL, surfaceless: no display needed)
#   xvfb, xauth : GUI tests on a virtual screen
# No Vulkan: Open3D 0.19 resolves Filament's OpenGL backend (setup.cfg says why 0.19).
set -euo pipefail
pkgs=(libusb-1.0-0 libgomp1 libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 xvfb xauth)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "setup: installing system packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
