"""The ROS map_server loader against PGM and PNG images made here, cell by cell."""

from __future__ import annotations

import base64
import random
from pathlib import Path

import pytest
from PIL import Image
from planner_client import RosMapError, load_ros_map

WIDTH, HEIGHT = 16, 17  # not square, so a transposed grid cannot pass


def ros_yaml(folder: Path, image_name: str, **overrides) -> Path:
    meta = {"image": image_name, "resolution": 0.05, "origin": "[-1.5, 2.25, 0.0]", "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, **overrides}
    path = folder / "map.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in meta.items()))
    return path


def make_image(folder: Path, kind: str, mode: str) -> tuple[str, Image.Image]:
    """Every grey level at least once, and for the alpha modes every alpha class."""
    rng = random.Random(f"{kind}{mode}")
    levels = list(range(256)) + [rng.randrange(256) for _ in range(WIDTH * HEIGHT - 256)]
    rng.shuffle(levels)
    image = Image.new(mode, (WIDTH, HEIGHT))
    for k, level in enumerate(levels):
        alpha = rng.choice([0, 1, 128, 254, 255, 255])
        pixel = {"L": level, "LA": (level, alpha), "RGB": (level, rng.randrange(256), level),
                 "RGBA": (rng.randrange(256), level, level, alpha)}[mode]
        image.putpixel((k % WIDTH, k // WIDTH), pixel)
    name = f"map.{kind}"
    image.save(folder / name)
    return name, image


def expected_cell(pixel: int | tuple, mode: str, negate: bool, occupied: float,
                  free: float) -> int:
    """ROS 2 map_server's rule for one pixel, written out from its documentation."""
    if isinstance(pixel, int):
        colour, alpha = [pixel] * 3, None
    elif len(pixel) == 2:
        colour, alpha = [pixel[0]] * 3, pixel[1]
    else:
        colour, alpha = list(pixel[:3]), (pixel[3] if len(pixel) == 4 else None)
    averaged = colour + ([alpha] if mode == "trinary" and alpha is not None else [])
    shade = sum(averaged) / len(averaged) / 255
    if mode == "raw":
        value = int(shade * 255 + 0.5)
        return value if 0 <= value <= 100 else -1
    p = shade if negate else 1 - shade
    if mode == "scale" and alpha is not None and alpha != 255:
        return -1
    if p > occupied:
        return 100
    if p < free:
        return 0
    if mode == "trinary":
        return -1
    return round((p - free) / (occupied - free) * 100)


def cells(grid: dict) -> list[int]:
    return [b - 256 if b > 127 else b for b in base64.b64decode(grid["data"])]


@pytest.mark.parametrize("negate", [0, 1])
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize(("kind", "image_mode"),
                         [("pgm", "L"), ("png", "L"), ("png", "LA"), ("png", "RGB"),
                          ("png", "RGBA")])
def test_every_cell_is_what_map_server_makes_of_its_pixel(tmp_path, kind, image_mode, mode,
                                                          negate):
    name, image = make_image(tmp_path, kind, image_mode)
    grid = load_ros_map(ros_yaml(tmp_path, name, mode=mode, negate=negate))
    assert (grid["width"], grid["height"]) == (WIDTH, HEIGHT)
    assert grid["resolution"] == 0.05 and grid["origin"] == [-1.5, 2.25]
    got = cells(grid)
    for y_image in range(HEIGHT):
        for x in range(WIDTH):
            row = HEIGHT - 1 - y_image  # grid row 0 is the image's bottom row
            want = expected_cell(image.getpixel((x, y_image)), mode, bool(negate), 0.65, 0.196)
            assert got[row * WIDTH + x] == want, (x, y_image, image.getpixel((x, y_image)))
    assert grid["occupied_thresh"] == (65 if mode == "raw" else 100)


def test_the_classic_grey_levels(tmp_path):
    # map_saver writes occupied 0, free 254 and unknown 205; the loader reads them back.
    image = Image.new("L", (3, 2))
    image.putdata([0, 254, 205, 205, 254, 0])
    image.save(tmp_path / "m.pgm")
    grid = load_ros_map(ros_yaml(tmp_path, "m.pgm"))
    assert cells(grid) == [-1, 0, 100, 100, 0, -1]  # bottom row first
    # Negated, white is occupied and 205 is dark enough (p = 0.80) to be occupied too.
    negated = load_ros_map(ros_yaml(tmp_path, "m.pgm", negate=1))
    assert cells(negated) == [100, 100, 0, 0, 100, 100]


def test_the_image_path_is_relative_to_the_yaml(tmp_path):
    (tmp_path / "maps").mkdir()
    Image.new("L", (2, 2), 0).save(tmp_path / "maps" / "m.png")
    grid = load_ros_map(ros_yaml(tmp_path, "maps/m.png"))
    assert cells(grid) == [100] * 4


@pytest.mark.parametrize(("overrides", "message"), [
    ({"origin": "[0.0, 0.0, 0.5]"}, "yaw 0.5 is not supported"),
    ({"origin": "[0.0, 0.0]"}, "origin must be [x, y, yaw]"),
    ({"mode": "binary"}, "mode must be one of trinary, scale, raw"),
    ({"resolution": 0}, "resolution must be positive"),
    ({"resolution": "fine"}, "resolution must be a finite number"),
    ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
    ({"negate": 2}, "negate must be 0 or 1"),
    ({"image": "missing.pgm"}, "cannot read the image"),
])
def test_what_the_loader_refuses_it_says_why(tmp_path, overrides, message):
    Image.new("L", (2, 2), 0).save(tmp_path / "m.pgm")
    with pytest.raises(RosMapError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_ros_map(ros_yaml(tmp_path, "m.pgm", **overrides))


def test_a_missing_key_and_a_16_bit_image_are_refused(tmp_path):
    Image.new("I;16", (2, 2), 300).save(tmp_path / "deep.png")
    with pytest.raises(RosMapError, match="16-bit"):
        load_ros_map(ros_yaml(tmp_path, "deep.png"))
    (tmp_path / "bare.yaml").write_text("image: deep.png\nresolution: 0.1\n")
    with pytest.raises(RosMapError, match="origin is missing"):
        load_ros_map(tmp_path / "bare.yaml")
