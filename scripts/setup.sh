#!/usr/bin/env bash
# setup.sh - make this checkout runnable: Debian's FEniCSx packages, a venv that
# sees them, and the project installed (editable) in it. Idempotent, and fast
# (well under a second) when nothing is missing.
#
#   1. Debian packages (dolfinx, gmsh, PETSc/SLEPc, scipy, matplotlib, meshio + h5py for the
#      field files, hypothesis for the fuzz test, pytest-xdist to run the tests on both cores,
#      venv, make; with the viz extra also the
#      off-screen OpenGL that pyvista renders with: Mesa's EGL and OSMesa):
#      checked with dpkg-query; only if one is missing: apt-get update + install
#      (through sudo when not root). Same names on Debian 12 and 13.
#   2. .venv: /usr/bin/python3 -m venv --system-site-packages .venv, (re)created
#      when absent or made by another interpreter (e.g. a Debian 12 venv seen
#      from a Debian 13 chroot through a bind mount).
#   3. pip install -e '.[test]' into .venv, only when pyproject.toml (or the
#      interpreter) changed since the last install: a stamp file .venv/.constrict-stamp
#      holds their hash. The `viz` extra (pyvista with PyPI's VTK, imageio, imageio-ffmpeg)
#      gives the 3D pictures and movies; it is installed by default, so the rendering tests
#      run (SETUP_EXTRAS=test leaves it out: those tests are then skipped, with the reason).
#
# Environment: VENV (default .venv), SETUP_EXTRAS (default test,viz; SETUP_EXTRAS=test: no pictures).
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV=${VENV:-.venv}
EXTRAS=${SETUP_EXTRAS:-test,viz}
PYTHON=/usr/bin/python3
PKGS=(python3-dolfinx-real python3-gmsh python3-petsc4py-real python3-slepc4py-real libopenblas0-pthread
      python3-scipy python3-matplotlib python3-meshio python3-h5py python3-hypothesis python3-pytest-xdist
      python3-venv make)
# Off-screen rendering for the viz extra (measured: PyPI's VTK 9.7 draws through EGL with
# Mesa's software driver, and through OSMesa; constrict.render probes which one works)
if [[ ,$EXTRAS, == *,viz,* ]]; then PKGS+=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6); fi

note() { echo "setup: $*" >&2; }
die()  { echo "setup: error: $*" >&2; exit 1; }

# 1. Debian packages ---------------------------------------------------------
command -v dpkg-query >/dev/null || die "not a Debian system (no dpkg-query); see README.md"
missing=()
for pkg in "${PKGS[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  [[ $status == "install ok installed" ]] || missing+=("$pkg")
done
if ((${#missing[@]})); then
  sudo=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || die "missing ${missing[*]}: run as root or install sudo"
    sudo=(sudo)
  fi
  note "installing Debian packages: ${missing[*]}"
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# 2. the venv ------------------------------------------------------------------
py_version=$("$PYTHON" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])')
venv_ok() {
  [[ -x $VENV/bin/python && -f $VENV/pyvenv.cfg ]] || return 1
  grep -Eq '^include-system-site-packages *= *true' "$VENV/pyvenv.cfg" || return 1
  grep -Eq "^version(_info)? *= *${py_version//./\\.}\$" "$VENV/pyvenv.cfg" || return 1
  [[ $(readlink -f "$VENV/bin/python") == "$(readlink -f "$PYTHON")" ]]
}
if ! venv_ok; then
  note "creating $VENV (Python $py_version, with Debian's site-packages)"
  "$PYTHON" -m venv --clear --system-site-packages "$VENV"
fi

# 3. the project in the venv ---------------------------------------------------
stamp_file=$VENV/.constrict-stamp
stamp=$( { cat pyproject.toml; echo "$py_version $EXTRAS $PWD"; } | sha256sum | cut -d' ' -f1)
if [[ ! -f $stamp_file || $(cat "$stamp_file") != "$stamp" ]]; then
  note "pip install -e '.[$EXTRAS]' into $VENV"
  PIP_DISABLE_PIP_VERSION_CHECK=1 "$VENV/bin/python" -m pip install --no-input -q -e ".[$EXTRAS]"
  echo "$stamp" > "$stamp_file"
fi
