"""``planner-client plan --ros-map`` against a live server: a ROS map made here, planned."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

from PIL import Image

from tests.client.test_cli_and_packaging import SVG, cli

OFFICE_YAML = """image: office.png
resolution: 0.1
origin: [-2.0, -1.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
"""


def office(folder: Path, yaw: float = 0.0) -> Path:
    """10 x 8 m: free floor, a wall across the middle (image rows 38..41) with a door at the
    right, and an unknown strip along the top."""
    image = Image.new("L", (100, 80), 254)
    image.paste(0, (0, 38, 80, 42))
    image.paste(205, (0, 0, 100, 3))
    image.save(folder / "office.png")
    path = folder / "office.yaml"
    path.write_text(OFFICE_YAML.replace("0.0]", f"{yaw}]"))
    return path


def test_plan_a_ros_map_and_draw_it(live, tmp_path):
    out, svg = tmp_path / "result.json", tmp_path / "office.svg"
    # Start below the wall, goal above it: the path must go through the door (x > 6 m).
    run = cli("plan", "--ros-map", str(office(tmp_path)), "--start=-1,0", "--goal=-1,5.5",
              "--robot-radius", "0.2", "--search", "route", "--seed", "3", "--url", live.url,
              "--out", str(out), "--svg", str(svg))
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    assert result["feasible"] and result["search"] == "route"
    assert result["path"][0] == [-1, 0] and result["path"][-1] == [-1, 5.5]
    assert max(x for x, _ in result["path"]) > 6.0
    assert result["scene"]["grid_cells"] > 0
    root = ET.parse(svg).getroot()
    assert root.get("viewBox") == "0 0 10 8"
    groups = {g.get("class"): list(g.iter(f"{SVG}rect")) for g in root.iter(f"{SVG}g")}
    assert len(groups["occupied"]) == 4 and len(groups["unknown"]) == 3  # one run a row


def test_a_ros_map_start_in_the_wall_is_the_servers_error(live, tmp_path):
    run = cli("plan", "--ros-map", str(office(tmp_path)), "--start", "1,3", "--goal=-1,5.5",
              "--url", live.url)
    assert run.returncode == 1
    assert "START_OCCUPIED" in run.stderr and "map.start" in run.stderr


def test_a_rotated_ros_map_is_refused_before_anything_is_sent(tmp_path):
    run = cli("plan", "--ros-map", str(office(tmp_path, yaw=0.3)), "--start=-1,0",
              "--goal=-1,5.5", "--url", "http://127.0.0.1:9")
    assert run.returncode == 1 and "yaw 0.3 is not supported" in run.stderr


def test_plan_needs_one_map_and_ros_maps_need_their_end_points(tmp_path):
    yaml_path = str(office(tmp_path))
    assert "not both" in cli("plan").stderr
    assert "not both" in cli("plan", "map.json", "--ros-map", yaml_path).stderr
    run = cli("plan", "--ros-map", yaml_path, "--start", "0,0")
    assert run.returncode == 2 and "--goal X,Y" in run.stderr
    run = cli("plan", "--ros-map", yaml_path, "--start", "0;0", "--goal", "1,1")
    assert run.returncode == 2 and "expected X,Y" in run.stderr


def test_search_offers_every_choice_of_the_service():
    help_text = cli("plan", "--help").stdout
    assert "{auto,1d,2d,route}" in help_text
