# syntax=docker/dockerfile:1.7
# The uavcast image: one `uavcast` binary (serve, worker, and the offline
# commands) plus libonnxruntime, on Debian slim. Build from the repository root:
#
#   docker build -f docker/Dockerfile -t uavcast .
#
# Nothing is downloaded at compile time (ort is built with `load-dynamic`);
# libonnxruntime comes from the PyPI wheel exactly as scripts/setup.sh does it.

ARG RUST_VERSION=1.95
ARG ORT_VERSION=1.31.1

# ---- build: the release binary -------------------------------------------------
FROM rust:${RUST_VERSION}-bookworm AS build
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends protobuf-compiler libprotobuf-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p uavcast \
 && install -D target/release/uavcast /out/bin/uavcast \
 && mkdir -p /out/models \
 && if [ -d models/default ]; then cp -r models/default /out/models/default; fi

# ---- ort: libonnxruntime from the PyPI wheel (as scripts/setup.sh) -------------
FROM python:3.11-slim-bookworm AS ort
ARG ORT_VERSION
RUN python -m pip download --quiet --no-deps "onnxruntime==${ORT_VERSION}" -d /tmp/wheel \
 && python -c "import glob, sys, zipfile; v = sys.argv[1]; \
wheel = glob.glob(f'/tmp/wheel/onnxruntime-{v}-*.whl')[0]; \
open(f'/libonnxruntime.so.{v}', 'wb').write(zipfile.ZipFile(wheel).read(f'onnxruntime/capi/libonnxruntime.so.{v}'))" \
    "${ORT_VERSION}"

# ---- runtime -------------------------------------------------------------------
FROM debian:bookworm-slim AS runtime
ARG ORT_VERSION
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ca-certificates libstdc++6 \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin uavcast \
 && mkdir -p /data && chown uavcast /data
COPY --from=build /out/bin/uavcast /usr/local/bin/uavcast
COPY --from=build /out/models /opt/uavcast/models
COPY --from=ort /libonnxruntime.so.${ORT_VERSION} /opt/uavcast/lib/libonnxruntime.so.${ORT_VERSION}
ENV ORT_DYLIB_PATH=/opt/uavcast/lib/libonnxruntime.so.${ORT_VERSION} \
    UAVCAST_BIND=0.0.0.0:8080 \
    UAVCAST_DATA_DIR=/data \
    UAVCAST_MODEL_DIR=/opt/uavcast/models/default \
    RUST_LOG=info
VOLUME ["/data"]
EXPOSE 8080
USER uavcast
WORKDIR /data
# No curl in the slim image: bash's /dev/tcp speaks enough HTTP for /healthz.
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\n\\r\\n' >&3 && head -n1 <&3 | grep -q ' 200 '"]
ENTRYPOINT ["uavcast"]
CMD ["serve"]
