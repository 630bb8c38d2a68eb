# The shared mode: one Redis, two API replicas without local workers, two worker nodes.
#   PLANNER_ACCESS__API_KEYS=fleet:$(openssl rand -hex 16) docker compose up --build
# API replicas on 127.0.0.1:8001 and 127.0.0.1:8002 (PLANNER_API_1_PORT, PLANNER_API_2_PORT);
# they listen on all interfaces of their containers, where the service serves only with
# API keys. Put a load balancer in front of the API replicas; any replica answers for any
# job. PLANNER_IMAGE and PLANNER_REDIS_IMAGE name other images to run.
# Format 2.4: read alike by Compose v2 (`docker compose`) and v1 (`docker-compose`, as
# Debian packages it), which knows health-gated depends_on only in this format.
version: "2.4"

x-planner: &planner
  build: .
  image: ${PLANNER_IMAGE:-gwo-woa-planner}
  restart: unless-stopped
  depends_on:
    redis:
      condition: service_healthy

x-shared: &shared
  PLANNER_REDIS_URL: redis://redis:6379/0
  PLANNER_SHARED__REDIS_PREFIX: planner

services:
  redis:
    image: ${PLANNER_REDIS_IMAGE:-redis:7}
    command: ["redis-server", "--appendonly", "yes"]
    volumes: ["redis-data:/data"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 5

  api-1:
    <<: *planner
    environment:
      <<: *shared
      PLANNER_WORKERS: "0"
      PLANNER_ACCESS__API_KEYS: ${PLANNER_ACCESS__API_KEYS:?set PLANNER_ACCESS__API_KEYS=client-name:key,...}
    ports: ["127.0.0.1:${PLANNER_API_1_PORT:-8001}:8000"]

  api-2:
    <<: *planner
    environment:
      <<: *shared
      PLANNER_WORKERS: "0"
      PLANNER_ACCESS__API_KEYS: ${PLANNER_ACCESS__API_KEYS:?set PLANNER_ACCESS__API_KEYS=client-name:key,...}
    ports: ["127.0.0.1:${PLANNER_API_2_PORT:-8002}:8000"]

  worker-1:
    <<: *planner
    command: ["python", "-m", "service.worker"]
    environment:
      <<: *shared
      PLANNER_WORKERS: "2"
    # A worker node serves no HTTP; the image's check of /healthz is for the API.
    healthcheck:
      disable: true
    # SIGTERM lets running jobs finish or hands them back within PLANNER_SHUTDOWN_GRACE_S.
    stop_grace_period: 15s

  worker-2:
    <<: *planner
    command: ["python", "-m", "service.worker"]
    environment:
      <<: *shared
      PLANNER_WORKERS: "2"
    healthcheck:
      disable: true
    stop_grace_period: 15s

volumes:
  redis-data:
