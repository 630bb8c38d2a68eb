"""The planning service: FastAPI app, job manager and process pool on the planner core."""
