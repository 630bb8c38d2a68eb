# syntax=docker/dockerfile:1
# Build a wheel of the project in one stage; install only the wheel in a slim runtime.
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY service ./service
RUN pip wheel --no-cache-dir --wheel-dir /wheels .

FROM python:3.11-slim
RUN useradd --create-home --uid 10001 planner
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
USER planner
WORKDIR /home/planner
# Every setting is a PLANNER_* variable; inside a container the service must listen on
# all interfaces. PLANNER_WORKERS defaults to the CPUs the container sees.
ENV PLANNER_HOST=0.0.0.0 \
    PLANNER_PORT=8000 \
    PYTHONUNBUFFERED=1
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('PLANNER_PORT', '8000')}/healthz\", timeout=2)"]
# The same entry point as the README's run command.
CMD ["python", "-m", "service"]
