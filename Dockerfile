# Build wheels of the project and its dependencies in one stage; install only those wheels
# (no network, no compiler) in a slim runtime that runs as an unprivileged user.
# Few instructions: where Docker runs on vfs storage (no overlayfs), every step copies the
# whole file system.
FROM python:3.11-slim AS build
# .dockerignore lets in only what the wheel is built from.
COPY . /src
# The redis extra: one image serves the embedded mode and the shared (Redis) mode.
RUN pip wheel --no-cache-dir --wheel-dir /wheels "/src[redis]"

FROM python:3.11-slim
COPY --from=build /wheels /wheels
RUN useradd --create-home --uid 10001 planner \
    && pip install --no-cache-dir --no-index --find-links /wheels "gwo-woa-planner[redis]" \
    && rm -rf /wheels
USER planner
WORKDIR /home/planner
# Every setting is a PLANNER_* variable; inside a container the service must listen on
# all interfaces. PLANNER_WORKERS defaults to the CPUs the container sees.
ENV PLANNER_HOST=0.0.0.0 \
    PLANNER_PORT=8000 \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/home/planner/.cache/numba \
    NUMBA_CPU_NAME=generic
# Compile (or load) the planner's kernels once at build time, as the user that runs them,
# so that a new container's workers are ready without compiling.
RUN python -c "from planner.runtime import prepare_process; prepare_process()"
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('PLANNER_PORT', '8000')}/healthz\", timeout=2)"]
# The same entry point as the README's run command; `python -m service.worker` runs a
# worker node of the shared mode from the same image.
CMD ["python", "-m", "service"]
