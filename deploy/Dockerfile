# tilecast in one image: coordinator, worker and CLI (deploy/README.md).
#   podman build --format docker -t tilecast -f deploy/Dockerfile .        (or: docker build ...)
# --format docker keeps the HEALTHCHECK (OCI images have no such field).
#
# The build stage compiles on Debian bookworm with the project's own dependency script. The run
# stage is bookworm-slim plus the shared libraries the programs load, copied with their
# package list (deploy/runtime-libraries.sh), a non-root user and a health check.

FROM docker.io/library/debian:bookworm AS build
# LANG: the locale compiler messages use, which ccache hashes (see /ccache below).
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
# The dependency layer first: it stays cached while only the sources change.
COPY deploy/install-deps.sh /src/deploy/install-deps.sh
RUN TILECAST_DEPS=programs bash /src/deploy/install-deps.sh \
 && apt-get install -y -qq --no-install-recommends ccache
COPY . /src
# A build may lend a compiler cache at /ccache (podman build -v DIR:/ccache); the containers
# tests lend the host's, filled by the suite's own build of the same sources. Without one this
# is a plain build. /src/build and the base dir keep ccache's relative paths equal to a host
# build in SOURCE/build.
RUN if [ -d /ccache ]; then export CCACHE_DIR=/ccache CCACHE_BASEDIR=/src CCACHE_NOHASHDIR=1 \
      && launcher=-DCMAKE_CXX_COMPILER_LAUNCHER=ccache; fi \
 && cmake -S /src -B /src/build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DTILECAST_BUILD_TESTS=OFF -DTILECAST_BUILD_BENCH=OFF ${launcher:-} \
 && cmake --build /src/build \
 && cmake --install /src/build --prefix /opt/tilecast --strip \
 && bash /src/deploy/runtime-libraries.sh /opt/tilecast/lib /opt/tilecast/bin/* \
      /opt/tilecast/lib/tilecast/*.so

FROM docker.io/library/debian:bookworm-slim
COPY --from=build /opt/tilecast /opt/tilecast
RUN echo /opt/tilecast/lib > /etc/ld.so.conf.d/tilecast.conf && ldconfig \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/tilecast --create-home \
      --shell /usr/sbin/nologin tilecast
ENV PATH=/opt/tilecast/bin:$PATH
# The ports deploy/compose.yaml and deploy/k8s use: 7070 the client API, 7071 the worker API
# (--worker-listen), 7072 a worker's --health-listen, 9464 metrics (--metrics-listen).
EXPOSE 7070 7071 7072 9464
# The coordinator's --data-dir (job store, uploads, images) and the worker's --cache-dir live
# under the tilecast user's home; mount a volume there to keep them.
VOLUME /var/lib/tilecast
WORKDIR /var/lib/tilecast
USER tilecast
# Probes the coordinator; a worker container sets TILECAST_HEALTH_ADDR to its --health-listen
# address and TILECAST_HEALTH_INSECURE_PLAINTEXT=1 (docs/operations.md, tilecast health).
ENV TILECAST_HEALTH_ADDR=127.0.0.1:7070
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 CMD ["tilecast", "health"]
CMD ["tilecast", "--help"]
