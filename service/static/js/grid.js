// An occupancy grid (ROS nav_msgs/OccupancyGrid conventions) as the page draws it.

const finite = (v) => typeof v === "number" && Number.isFinite(v);

/** The grid's cell values as signed bytes, row 0 first (the bottom row), or null if malformed. */
export function gridValues(grid) {
  if (!grid || typeof grid !== "object") return null;
  const { width: w, height: h, data } = grid;
  if (!Number.isInteger(w) || !Number.isInteger(h) || w < 1 || h < 1) return null;
  let values;
  if (typeof data === "string") {
    let bytes;
    try {
      bytes = atob(data.replace(/\s+/g, ""));
    } catch {
      return null;
    }
    values = new Int8Array(bytes.length);
    // charCodeAt gives 0..255; the Int8Array stores 255 as -1, as the contract's signed bytes.
    for (let k = 0; k < bytes.length; k += 1) values[k] = bytes.charCodeAt(k);
  } else if (Array.isArray(data)) {
    values = Int8Array.from(data, (v) => (Number.isInteger(v) ? v : 0));
  } else {
    return null;
  }
  return values.length === w * h ? values : null;
}

/** [x0, y0, x1, y1] of the grid in world units, or null when its geometry is not usable. */
export function gridExtent(grid) {
  if (!grid || !finite(grid.resolution) || grid.resolution <= 0) return null;
  const [ox, oy] = Array.isArray(grid.origin) ? grid.origin : [];
  if (!finite(ox) || !finite(oy) || !Number.isInteger(grid.width)
    || !Number.isInteger(grid.height)) return null;
  return [ox, oy, ox + grid.width * grid.resolution, oy + grid.height * grid.resolution];
}

/** Which cells the planner treats as obstacles: at or above the threshold, and unknown ones
 * unless the grid says unknown is free. */
export function occupiedTest(grid) {
  const thresh = finite(grid.occupied_thresh) ? grid.occupied_thresh : 65;
  const unknownOccupied = grid.unknown !== "free";
  return (v) => (v < 0 ? unknownOccupied : v >= thresh);
}

const OCCUPIED = [46, 52, 61, 255];
const UNKNOWN = [160, 168, 178, 150];

/**
 * A PNG data: URL of the grid, one pixel per cell: occupied dark, unknown lighter, free
 * transparent so that the inflation drawn under it shows. Image row k is grid row k: the
 * world group's y flip puts the image's first row at the lowest y.
 */
export function gridImage(grid, values) {
  const canvas = document.createElement("canvas");
  canvas.width = grid.width;
  canvas.height = grid.height;
  const context = canvas.getContext("2d");
  const image = context.createImageData(grid.width, grid.height);
  const occupied = occupiedTest(grid);
  for (let k = 0; k < values.length; k += 1) {
    const v = values[k];
    const colour = v < 0 ? UNKNOWN : occupied(v) ? OCCUPIED : null;
    if (colour) image.data.set(colour, 4 * k);
  }
  context.putImageData(image, 0, 0);
  return canvas.toDataURL("image/png");
}

/**
 * The occupied cells as one SVG path of row runs (merged horizontal rectangles) in world
 * units, or null beyond `maxRuns`: stroked with round joins it draws their inflation.
 */
export function occupiedPath(grid, values, maxRuns = 100_000) {
  const [ox, oy] = grid.origin;
  const res = grid.resolution;
  const occupied = occupiedTest(grid);
  const parts = [];
  for (let i = 0; i < grid.height; i += 1) {
    let j = 0;
    while (j < grid.width) {
      if (!occupied(values[i * grid.width + j])) {
        j += 1;
        continue;
      }
      const first = j;
      while (j < grid.width && occupied(values[i * grid.width + j])) j += 1;
      if (parts.length === maxRuns) return null;
      parts.push(`M${ox + first * res} ${oy + i * res}h${(j - first) * res}v${res}`
        + `h${-(j - first) * res}z`);
    }
  }
  return parts.join("");
}
