#!/usr/bin/env bash
# One-time set-up of a fresh machine for uavcast (idempotent; safe to rerun).
#
#  * protoc + the well-known .proto files (Debian protobuf-compiler,
#    libprotobuf-dev) for the gRPC/ONNX builds;
#  * libonnxruntime from the PyPI onnxruntime wheel into third_party/ort/
#    (ort is built with load-dynamic: nothing is downloaded at build time);
#  * the Python packages the interoperability tests use (the official MCAP
#    readers/writers).
set -euo pipefail
cd "$(dirname "$0")/.."

ORT_VERSION=1.31.1
ORT_LIB="third_party/ort/libonnxruntime.so.${ORT_VERSION}"

say() { printf '\033[1msetup:\033[0m %s\n' "$*" >&2; }

as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
        say "need root for: $*"; return 1; fi
}

if ! command -v protoc >/dev/null || [ ! -f /usr/include/google/protobuf/timestamp.proto ]; then
    say "installing protoc (apt: protobuf-compiler libprotobuf-dev)"
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq protobuf-compiler libprotobuf-dev >/dev/null
fi
say "protoc: $(protoc --version)"

PY=${PYTHON:-python3}
export PIP_ROOT_USER_ACTION=ignore
if [ ! -f "$ORT_LIB" ]; then
    say "fetching libonnxruntime ${ORT_VERSION} from the PyPI wheel"
    tmp=$(mktemp -d)
    "$PY" -m pip download --quiet --disable-pip-version-check --no-deps "onnxruntime==${ORT_VERSION}" -d "$tmp"
    mkdir -p third_party/ort
    unzip -q -j "$tmp"/onnxruntime-${ORT_VERSION}-*.whl "onnxruntime/capi/libonnxruntime.so.${ORT_VERSION}" -d third_party/ort
    rm -rf "$tmp"
fi
say "onnxruntime: $ORT_LIB"

say "installing Python test packages (scripts/requirements-test.txt)"
"$PY" -m pip install --quiet --disable-pip-version-check -r scripts/requirements-test.txt
"$PY" -c 'import mcap, mcap_ros1, mcap_ros2' && say "python MCAP readers: ok"
