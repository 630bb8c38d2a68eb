"""The live viewer: the page at ``/``, its assets and the shipped example maps under ``/static``."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

STATIC = Path(__file__).parent / "static"
EXAMPLES = STATIC / "examples"

router = APIRouter(include_in_schema=False)


@router.get("/")
async def page() -> FileResponse:
    return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})


# Declared before the mount so it wins over a file lookup; it lists the directory itself,
# so a new example is one new file and the list cannot drift from it.
@router.get("/static/examples.json")
async def examples() -> dict:
    return {"examples": sorted(p.stem for p in EXAMPLES.glob("*.json"))}


router.mount("/static", StaticFiles(directory=STATIC), name="static")
