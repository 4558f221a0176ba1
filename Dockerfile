# fracrecond, the reconstruction service, as a container (Debian 12 packages only).
#   docker build -t fracrecon/fracrecond .
#   docker compose -f deploy/compose.yaml up        (see deploy/README.md)
# Stage 1 builds fracrecond and the fracrecon CLI; stage 2 is Debian 12 slim with
# only the shared libraries those two binaries load (found with ldd and dpkg -S in
# stage 1, so the list cannot drift from the build), run as a non-root user.

FROM debian:12-slim AS build
ARG DEBIAN_FRONTEND=noninteractive
# The build dependencies of script/bootstrap, less what only the tests need.
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential cmake ninja-build pkg-config \
      libeigen3-dev libtbb-dev libspdlog-dev libfmt-dev libnanoflann-dev libcli11-dev \
      nlohmann-json3-dev libgtest-dev libgmock-dev zlib1g-dev \
      libdcmtk-dev libopenjp2-7-dev libinsighttoolkit5-dev libvtk9-dev \
      protobuf-compiler protobuf-compiler-grpc libgrpc++-dev libprotobuf-dev \
      libsqlite3-dev libssl-dev libboost-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DFRACRECON_BUILD_TESTS=OFF -DFRACRECON_BUILD_BENCH=OFF \
 && ninja -C /build fracrecond fracrecon \
 && strip /build/bin/fracrecond /build/bin/fracrecon
# The Debian packages that own every shared library the binaries load.
RUN for lib in $(ldd /build/bin/fracrecond /build/bin/fracrecon | awk '/=> \// {print $3}' | sort -u); do \
      dpkg -S "$lib" 2>/dev/null || dpkg -S "$(readlink -f "$lib")" 2>/dev/null || dpkg -S "/usr$lib"; \
    done | cut -d: -f1 | sort -u > /build/runtime-packages.txt \
 && cat /build/runtime-packages.txt

FROM debian:12-slim AS runtime
ARG DEBIAN_FRONTEND=noninteractive
COPY --from=build /build/runtime-packages.txt /tmp/runtime-packages.txt
# curl: the compose health check (GET /healthz); Kubernetes probes the gRPC health service itself.
RUN apt-get update \
 && xargs -a /tmp/runtime-packages.txt apt-get install -y --no-install-recommends curl ca-certificates \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt \
 && groupadd --system --gid 10001 fracrecon \
 && useradd --system --uid 10001 --gid fracrecon --home-dir /var/lib/fracrecon --shell /usr/sbin/nologin fracrecon \
 && mkdir -p /var/lib/fracrecon /etc/fracrecon \
 && chown fracrecon:fracrecon /var/lib/fracrecon
COPY --from=build /build/bin/fracrecond /build/bin/fracrecon /usr/local/bin/
COPY deploy/config.json /etc/fracrecon/config.json
# Fails the build when a shared library is missing from the list above.
RUN /usr/local/bin/fracrecond --help >/dev/null && /usr/local/bin/fracrecon --help >/dev/null
# Settings: the config file, overridden by FRACRECON_* variables, overridden by flags.
ENV FRACRECON_CONFIG=/etc/fracrecon/config.json
USER 10001:10001
VOLUME /var/lib/fracrecon
# gRPC, REST, DICOM C-STORE.
EXPOSE 50051 8080 11112
ENTRYPOINT ["/usr/local/bin/fracrecond"]
