# constrict on Debian 13 (trixie): dolfinx 0.9 from Debian's packages.
#
#   docker build -f docker/Dockerfile -t constrict:trixie .      # from the repo root
#   docker/run.sh run quick                                       # builds if needed, runs in $PWD
#
# The image installs exactly what scripts/setup.sh installs on a machine:
# Debian's FEniCSx packages, a venv with --system-site-packages at
# /opt/constrict/.venv, and the project (editable) in it.
FROM debian:trixie

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONUNBUFFERED=1 \
    OMPI_ALLOW_RUN_AS_ROOT=1 \
    OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1

# the same package list as scripts/setup.sh (setup.sh then finds nothing missing),
# plus make and git (git for the commit recorded in metadata.json)
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
      python3-dolfinx-real python3-gmsh python3-petsc4py-real python3-slepc4py-real \
      python3-scipy python3-matplotlib python3-venv python3-pip \
      make git ca-certificates \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/constrict
# only what the package needs (no .venv or runs/ from the build context)
COPY pyproject.toml README.md Makefile ./
COPY scripts ./scripts
COPY constrict ./constrict
COPY geometry ./geometry
COPY weakforms ./weakforms
COPY solvers ./solvers
COPY studies ./studies
COPY tests ./tests
RUN bash scripts/setup.sh \
 && .venv/bin/constrict list

ENV PATH=/opt/constrict/.venv/bin:$PATH \
    MPLCONFIGDIR=/tmp/matplotlib \
    XDG_CACHE_HOME=/tmp/cache
# the dolfinx JIT cache goes to $XDG_CACHE_HOME/fenics; runs/ to the mounted working directory
WORKDIR /work
ENTRYPOINT ["constrict"]
CMD ["--help"]
