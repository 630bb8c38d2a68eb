"""``python -m service``: run the planning service on its embedded defaults (PLANNER_* env)."""

from service.app import main

if __name__ == "__main__":
    main()
