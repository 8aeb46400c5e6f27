# flexplan as a container: `docker build -t flexplan .`, then
#   docker run --rm --user "$(id -u):$(id -g)" -v "$PWD:/data" flexplan \
#       plan /data/mold.yaml --ply /data/ply.yaml -o /data/out
# See docs/deploy.md (image use, batch jobs, a Kubernetes indexed Job).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# An unprivileged user; uid 1000 owns the mounted folder on most single-user hosts
# (otherwise pass --user "$(id -u):$(id -g)").
RUN useradd --create-home --uid 1000 --user-group --shell /usr/sbin/nologin flexplan

# The package, installed from this repository as the README says (not editable, so the
# sources can go once it is in site-packages). A C compiler is there for the build only:
# the compiled kernels (flexplan/cable/_cbeam.c, the cable model's: recorded plan
# evaluations 1.4-2x faster than the numpy path; flexplan/drape/_cdrape.c, the drape
# constraints', and flexplan/geometry/_cpoly.c, the mold polynomial's, the numpy values
# bit for bit; all used at run time unless FLEXPLAN_COMPILED=0; README, Performance)
# are optional to pip, so the import check makes a build without them fail instead of
# shipping an image without them.
WORKDIR /src
COPY pyproject.toml README.md ./
COPY flexplan ./flexplan
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev \
    && pip install --no-cache-dir . \
    && cd / \
    && python -c "import flexplan.cable._cbeam, flexplan.drape._cdrape, flexplan.geometry._cpoly" \
    && rm -rf /src \
    && apt-get purge -y --auto-remove gcc libc6-dev && rm -rf /var/lib/apt/lists/*

# The shipped kits and examples, for trying the image without a mount:
#   docker run --rm flexplan check /opt/flexplan/molds/krogh2019-2d.yaml \
#       --ply /opt/flexplan/plies/krogh2019-2d.yaml
COPY molds /opt/flexplan/molds
COPY plies /opt/flexplan/plies
COPY examples /opt/flexplan/examples

USER flexplan
WORKDIR /data
ENTRYPOINT ["flexplan"]
CMD ["--help"]
