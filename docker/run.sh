#!/usr/bin/env bash
# run.sh - run a `constrict` command in the Debian 13 image, in the current directory.
#
#   docker/run.sh run quick               # -> ./runs/quick-<stamp>/ on the host
#   docker/run.sh run my.toml --set membrane.kappa=40
#   docker/run.sh list
#
# The current directory is mounted at /work (the container's working
# directory) and the command runs as your user, so runs/ is yours. The image
# (CONSTRICT_IMAGE, default constrict:trixie) is built from docker/Dockerfile
# if absent; CONSTRICT_REBUILD=1 rebuilds it.
set -euo pipefail

image=${CONSTRICT_IMAGE:-constrict:trixie}
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

if [[ ${CONSTRICT_REBUILD:-0} == 1 ]] || ! docker image inspect "$image" >/dev/null 2>&1; then
  docker build -f "$root/docker/Dockerfile" -t "$image" "$root"
fi

tty=()
if [[ -t 0 && -t 1 ]]; then tty=(-t); fi
exec docker run --rm -i "${tty[@]}" \
  --user "$(id -u):$(id -g)" -e HOME=/tmp \
  -v "$PWD:/work" -w /work \
  "$image" "$@"
