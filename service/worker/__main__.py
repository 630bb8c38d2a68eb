"""``python -m service.worker``: a worker node on the shared queue (PLANNER_REDIS_URL)."""

from service.worker.node import main

if __name__ == "__main__":
    main()
