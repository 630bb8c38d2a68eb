# A stand-in for the official redis:7 image, for compose.yaml where no container registry
# is reachable: Debian's Redis on the local python:3.11-slim stand-in. Like the official
# image it serves other containers (protected mode off) and keeps its files in /data.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends redis-server \
    && rm -rf /var/lib/apt/lists/*
RUN printf '#!/bin/sh\nexec /usr/bin/redis-server "$@" --protected-mode no\n' \
        > /usr/local/bin/redis-server && chmod 755 /usr/local/bin/redis-server
WORKDIR /data
EXPOSE 6379
CMD ["redis-server"]
