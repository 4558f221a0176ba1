# fracrecond on one host with the embedded defaults (SQLite job store, artifacts
# in a named volume). See deploy/README.md.
#   docker compose -f deploy/compose.yaml up -d --build
#   docker compose -f deploy/compose.yaml exec fracrecond fracrecond token create web
# The ports are published on the host's loopback only: the service speaks
# plaintext here (allow_plaintext_remote in deploy/config.json), so put a
# TLS-terminating proxy in front, or give it a certificate (README).
name: fracrecon
services:
  fracrecond:
    build:
      context: ..
      dockerfile: Dockerfile
    image: fracrecon/fracrecond:latest
    restart: unless-stopped
    environment:
      # Overrides of deploy/config.json (FRACRECON_<KEY>); the PACS's calling AE title(s):
      FRACRECON_DICOM_ALLOW: "PACS"
    ports:
      - "127.0.0.1:50051:50051"  # gRPC
      - "127.0.0.1:8080:8080"    # REST, /healthz, /metrics
      - "127.0.0.1:11112:11112"  # DICOM C-STORE (publish on the PACS network instead, see README)
    volumes:
      - fracrecon-data:/var/lib/fracrecon
    read_only: true
    tmpfs:
      - /tmp
    security_opt:
      - no-new-privileges:true
    cap_drop: [ALL]
    stop_grace_period: 30s  # SIGTERM: running jobs stop and resume at the next start
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/healthz"]
      interval: 15s
      timeout: 3s
      retries: 3
      start_period: 10s
volumes:
  fracrecon-data: {}
