# The image the manifests name (gtgen:latest): the programs installed by
# `cmake --install` on Debian 12 with their run-time libraries (the Debian
# packages `ldd` + `dpkg -S` name for gtgen-coordinator and gtgen-worker). Not built here (no container engine on the build
# machine); see README.md.
#   docker build -f deploy/kubernetes/Dockerfile -t gtgen:latest .
FROM debian:12 AS build
RUN apt-get update -q && apt-get install -y --no-install-recommends sudo && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN bash scripts/install-deps.sh && GTGEN_BUILD_DIR=/build bash scripts/build.sh \
    && cmake --install /build --prefix /opt/gtgen

FROM debian:12
RUN apt-get update -q && apt-get install -y --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 libre2-9 libc-ares2 \
      libsqlite3-0 libsundials-cvodes6 libspdlog1.10 libfmt9 libssl3 ca-certificates \
    && rm -rf /var/lib/apt/lists/* && useradd -u 10001 -U -M gtgen
COPY --from=build /opt/gtgen /opt/gtgen
ENV PATH=/opt/gtgen/bin:$PATH
USER 10001:10001
