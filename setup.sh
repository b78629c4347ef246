#!/usr/bin/env bash
# Set up meshrecon on a Debian/Ubuntu machine (or anywhere with Python >= 3.10 and pip).
# 1. System libraries Open3D needs (USB for its device layer; Vulkan + Mesa for off-screen
#    rendering), when apt-get is available and we are root (or have password-less sudo).
#    The X/OpenGL client libraries gmsh's wheel links against (it is the tetrahedral mesher of
#    `meshrecon volume`; nothing opens a window). Chromium and its driver, in which the tests
#    open the HTML QC pages headless (the pages themselves need only a browser). A C compiler
#    and the Python headers too, if missing, for the one compiled kernel.
# 2. The package itself, editable, with the test extras (this compiles meshrecon/dvs/_dipole_kernels.c).
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3}
APT_PACKAGES="libusb-1.0-0 libvulkan1 mesa-vulkan-drivers libgomp1 libgl1 libglu1-mesa libxrender1 libxcursor1 libxft2 libxinerama1 chromium chromium-driver"
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || APT_PACKAGES="$APT_PACKAGES gcc libc6-dev"
"$PYTHON" -c "import os, sysconfig, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))" \
  || APT_PACKAGES="$APT_PACKAGES python3-dev"

if command -v apt-get >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; elif sudo -n true 2>/dev/null; then SUDO="sudo -n"; else SUDO=none; fi
  if [ "$SUDO" = none ]; then
    echo "setup: not root and no password-less sudo; skipping apt packages ($APT_PACKAGES)" >&2
  else
    missing=""
    for p in $APT_PACKAGES; do
      dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
    done
    if [ -n "$missing" ]; then
      echo "setup: installing system packages:$missing"
      $SUDO apt-get update -qq
      DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
    fi
  fi
else
  echo "setup: apt-get not found; install the equivalents of $APT_PACKAGES yourself if Open3D needs them" >&2
fi

"$PYTHON" -m pip install --disable-pip-version-check -q -e ".[dev]"
"$PYTHON" -c "import meshrecon, igl, nlopt, open3d, nibabel, skimage, gmsh, meshio, skfem; print('setup: meshrecon', meshrecon.__version__, 'ready (gmsh', gmsh.__version__ + ')')"
"$PYTHON" -c "from meshrecon.dvs.compiled import compiled_info as c; i = c(); print('setup: compiled dipole sums:', 'built, %(threads)d threads, %(simd_width)d-wide vectors' % i if i['available'] else 'NOT built (no C compiler?): the quadrature occupancies fall back to NumPy/FMM3D')"
