# uavcast on one machine: the service and the job worker sharing one data
# volume (the SQLite database, uploads, trained models).
#
#   docker compose -f docker/compose.yaml up --build
#   docker compose -f docker/compose.yaml exec server uavcast keys create --role admin
#
# SQLite in WAL mode needs both containers on the same host and a local
# volume (not NFS/SMB); beyond one machine, move to PostgreSQL (ARCHITECTURE.md).
name: uavcast

x-uavcast: &uavcast
  image: uavcast:latest
  environment: &env
    UAVCAST_DATA_DIR: /data
    RUST_LOG: info
  volumes:
    - uavcast-data:/data
  restart: unless-stopped

services:
  server:
    <<: *uavcast
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["serve"]
    environment:
      <<: *env
      UAVCAST_BIND: 0.0.0.0:8080
    ports:
      - "8080:8080"   # REST, gRPC, /healthz, /readyz, /metrics, /docs
    # SIGTERM starts the graceful shutdown; frames in flight finish.
    stop_grace_period: 30s

  worker:
    <<: *uavcast
    command: ["worker"]
    depends_on:
      server:
        condition: service_healthy   # the server has run the migrations
    healthcheck:
      disable: true

volumes:
  uavcast-data: {}
