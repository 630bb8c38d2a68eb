"""ROS map_server maps (a YAML file and its PGM or PNG image) as the service's grid."""

from __future__ import annotations

import base64
import math
from pathlib import Path

import yaml
from PIL import Image, UnidentifiedImageError

MODES = ("trinary", "scale", "raw")
UNKNOWN, FREE, OCCUPIED = -1, 0, 100


class RosMapError(ValueError):
    """A ROS map this loader cannot read, or one it does not support."""


def _number(meta: dict, key: str, source: Path) -> float:
    value = meta.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RosMapError(f"{source}: {key} must be a finite number, not {value!r}")
    return float(value)


def _cell(total: int, channels: int, opaque: bool, mode: str, negate: bool,
          occupied_thresh: float, free_thresh: float) -> int:
    """One cell as ROS 2's map_server (nav2_map_server map_io) computes it, from the sum of
    the channels it averages."""
    shade = total / channels / 255.0
    if mode == "raw":
        # Raw ignores negate; values past 100 are unknown. floor(x + 0.5) is C's round here.
        value = math.floor(shade * 255 + 0.5)
        return value if FREE <= value <= OCCUPIED else UNKNOWN
    occ = shade if negate else 1.0 - shade
    if mode == "scale" and not opaque:
        return UNKNOWN
    if occ > occupied_thresh:
        return OCCUPIED
    if occ < free_thresh:
        return FREE
    if mode == "trinary":
        return UNKNOWN
    ratio = (occ - free_thresh) / (occupied_thresh - free_thresh)
    return round(ratio * 100.0)  # half to even, as std::rint


def _pixels(image: Image.Image, mode: str) -> tuple[list[int], list[bool], int]:
    """Per pixel: the sum of the channels map_server averages, whether it is opaque, and
    how many channels the sum holds."""
    if image.mode in ("I", "I;16", "I;16B", "I;16L", "F"):
        raise RosMapError(f"{image.mode} images (16-bit or float) are not supported; "
                          "save the map as 8-bit")
    if image.mode == "1":
        image = image.convert("L")
    elif image.mode in ("P", "PA"):
        image = image.convert("RGBA" if image.mode == "PA" or "transparency" in image.info
                              else "RGB")
    elif image.mode not in ("L", "LA", "RGB", "RGBA"):
        image = image.convert("RGB")
    alpha = image.mode in ("LA", "RGBA")
    bands = [band.tobytes() for band in image.split()]
    colours = bands[:-1] if alpha else bands
    if len(colours) == 1:  # grey: red, green and blue are all the one value
        colours = colours * 3
    opacity = bands[-1] if alpha else [255] * len(bands[0])
    totals = [sum(c) for c in zip(*colours, strict=True)]
    if mode == "trinary" and alpha:
        # As map_server does "to preserve existing behaviour": alpha is averaged in.
        return [t + a for t, a in zip(totals, opacity, strict=True)], [True] * len(totals), 4
    return totals, [a == 255 for a in opacity], 3


def load_ros_map(yaml_path: str | Path) -> dict:
    """The contract's ``grid`` for a map_server YAML file (image, resolution, origin, negate,
    occupied_thresh, free_thresh, mode) and its image, converted cell by cell as ROS 2's
    map_server does; grid row 0 is the image's bottom row.

    Trinary and scale maps come with occupied_thresh 100 (map_server has applied the YAML's
    threshold: 100 is what it found occupied); raw maps with the YAML's occupied_thresh as a
    percentage, as map_saver rounds it."""
    source = Path(yaml_path)
    try:
        meta = yaml.safe_load(source.read_text())
    except yaml.YAMLError as exc:
        raise RosMapError(f"{source}: not YAML: {exc}") from None
    if not isinstance(meta, dict):
        raise RosMapError(f"{source}: expected a mapping of map_server keys")
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise RosMapError(f"{source}: {key} is missing")
    resolution = _number(meta, "resolution", source)
    occupied_thresh = _number(meta, "occupied_thresh", source)
    free_thresh = _number(meta, "free_thresh", source)
    if resolution <= 0:
        raise RosMapError(f"{source}: resolution must be positive, not {resolution:g}")
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise RosMapError(f"{source}: thresholds must satisfy 0 <= free_thresh < "
                          f"occupied_thresh <= 1, not {free_thresh:g} and {occupied_thresh:g}")
    origin = meta["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise RosMapError(f"{source}: origin must be [x, y, yaw], not {origin!r}")
    x, y, yaw = (_number({"origin": v}, "origin", source) for v in origin)
    if yaw != 0.0:
        raise RosMapError(f"{source}: origin yaw {yaw:g} is not supported (the service's grid "
                          "is axis-aligned); rotate the image and use yaw 0")
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in MODES:
        raise RosMapError(f"{source}: mode must be one of {', '.join(MODES)}, not {mode!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1):  # True and False are 1 and 0
        raise RosMapError(f"{source}: negate must be 0 or 1, not {negate!r}")
    image_path = source.parent / str(meta["image"])
    try:
        with Image.open(image_path) as image:
            image.load()
            width, height = image.size
            totals, opaque, channels = _pixels(image, mode)
    except (OSError, UnidentifiedImageError) as exc:
        raise RosMapError(f"{image_path}: cannot read the image: {exc}") from None
    cache: dict[tuple[int, bool], int] = {}
    values = bytearray(width * height)
    for k, key in enumerate(zip(totals, opaque, strict=True)):
        value = cache.get(key)
        if value is None:
            value = cache[key] = _cell(key[0], channels, key[1], mode, bool(negate),
                                       occupied_thresh, free_thresh)
        values[k] = value & 0xFF  # a signed byte
    # Image row 0 is the top; grid row 0 the bottom.
    cells = b"".join(values[row * width:(row + 1) * width] for row in reversed(range(height)))
    grid = {"resolution": resolution, "origin": [x, y], "width": width, "height": height,
            "data": base64.b64encode(cells).decode("ascii"),
            "occupied_thresh": round(occupied_thresh * 100) if mode == "raw" else OCCUPIED}
    return grid
