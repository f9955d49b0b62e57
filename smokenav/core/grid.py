"""Occupancy grids and the map_server PGM+YAML format.

Cell (row 0, col 0) is the lower-left cell, at ``origin`` (REP 103, as in
nav_msgs/OccupancyGrid); rows grow with y. ``prob`` holds occupancy
probabilities in [0, 1] with NaN for unknown cells.

Saving follows ROS map_saver: a cell is written 0 (occupied) when
p >= occupied_thresh (0.65), 254 (free) when p <= free_thresh (0.196) and
205 (unknown) otherwise; the image's first row is the map's top row.
Loading follows map_server (trinary, scale and raw modes, ``negate``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import LogError
from .geometry import Pose2D
from .io import atomic_write_bytes, atomic_write_text

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196
PGM_OCCUPIED = 0
PGM_FREE = 254
PGM_UNKNOWN = 205


@dataclass(frozen=True, slots=True, eq=False)
class OccupancyGrid:
    """A 2D occupancy grid; resolution in m/cell, origin of the lower-left cell corner."""

    prob: NDArray[np.float32]  # (H, W), NaN = unknown
    resolution: float
    origin: Pose2D = Pose2D()
    frame_id: str = "map"

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(np.asarray(self.prob, dtype=np.float32))
        if p.ndim != 2:
            raise ValueError(f"OccupancyGrid needs a 2D array, got shape {p.shape}")
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"OccupancyGrid resolution must be > 0 m/cell, got {self.resolution}")
        p.flags.writeable = False
        object.__setattr__(self, "prob", p)

    # --- construction -------------------------------------------------------
    @staticmethod
    def from_log_odds(
        log_odds: NDArray[np.floating],
        resolution: float,
        origin: Pose2D = Pose2D(),
        known: NDArray[np.bool_] | None = None,
    ) -> OccupancyGrid:
        """Grid from log-odds; cells outside ``known`` (default: log-odds == 0) are unknown."""
        lo = np.asarray(log_odds, dtype=np.float64)
        p = 1.0 - 1.0 / (1.0 + np.exp(np.clip(lo, -50, 50)))
        mask = (lo != 0.0) if known is None else np.asarray(known, dtype=bool)
        return OccupancyGrid(np.where(mask, p, np.nan).astype(np.float32), resolution, origin)

    # --- queries ------------------------------------------------------------
    @property
    def height(self) -> int:
        return int(self.prob.shape[0])

    @property
    def width(self) -> int:
        return int(self.prob.shape[1])

    @property
    def known(self) -> NDArray[np.bool_]:
        return ~np.isnan(self.prob)

    def occupied(self, thresh: float = OCCUPIED_THRESH) -> NDArray[np.bool_]:
        with np.errstate(invalid="ignore"):
            return self.prob >= thresh

    def free(self, thresh: float = FREE_THRESH) -> NDArray[np.bool_]:
        with np.errstate(invalid="ignore"):
            return self.prob <= thresh

    def log_odds(self) -> NDArray[np.float64]:
        p = np.clip(np.nan_to_num(self.prob.astype(np.float64), nan=0.5), 1e-6, 1 - 1e-6)
        return np.log(p / (1.0 - p))

    def cell_centers(self, rows: NDArray[np.integer], cols: NDArray[np.integer]) -> NDArray[np.float64]:
        """World (x, y) of cell centres."""
        local = np.column_stack(((cols + 0.5) * self.resolution, (rows + 0.5) * self.resolution))
        return self.origin.transform_points(local)

    def world_to_cell(self, xy: NDArray[np.floating]) -> NDArray[np.int64]:
        """(row, col) of the cells containing world points (may be out of bounds)."""
        local = self.origin.inverse().transform_points(xy)
        return np.column_stack(
            (np.floor(local[:, 1] / self.resolution), np.floor(local[:, 0] / self.resolution))
        ).astype(np.int64)

    # --- map_server I/O -----------------------------------------------------
    def to_pgm_array(
        self, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH
    ) -> NDArray[np.uint8]:
        """The map_saver image: top row first, 0 occupied, 254 free, 205 unknown."""
        img = np.full(self.prob.shape, PGM_UNKNOWN, dtype=np.uint8)
        with np.errstate(invalid="ignore"):
            img[self.prob <= free_thresh] = PGM_FREE
            img[self.prob >= occupied_thresh] = PGM_OCCUPIED
        return np.ascontiguousarray(img[::-1])

    def save(
        self,
        yaml_path: str | os.PathLike[str],
        *,
        occupied_thresh: float = OCCUPIED_THRESH,
        free_thresh: float = FREE_THRESH,
    ) -> Path:
        """Write ``NAME.pgm`` and ``NAME.yaml`` (atomically); returns the YAML path."""
        yp = Path(yaml_path)
        if yp.suffix != ".yaml":
            yp = yp.with_suffix(".yaml")
        pgm = yp.with_suffix(".pgm")
        img = self.to_pgm_array(occupied_thresh, free_thresh)
        header = f"P5\n# CREATOR: smokenav {self.resolution:.6f} m/pix\n{self.width} {self.height}\n255\n"
        atomic_write_bytes(pgm, header.encode("ascii") + img.tobytes())
        meta = (
            f"image: {pgm.name}\n"
            f"resolution: {self.resolution:.6f}\n"
            f"origin: [{self.origin.x:.6f}, {self.origin.y:.6f}, {self.origin.theta:.6f}]\n"
            f"negate: 0\n"
            f"occupied_thresh: {occupied_thresh}\n"
            f"free_thresh: {free_thresh}\n"
            f"mode: trinary\n"
        )
        atomic_write_text(yp, meta)
        return yp

    @staticmethod
    def load(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
        """Read a map_server YAML and its image."""
        yp = Path(yaml_path)
        try:
            meta = yaml.safe_load(yp.read_text())
        except OSError as exc:
            raise LogError(f"cannot read map: {exc.strerror or exc}", file=yp) from None
        except yaml.YAMLError as exc:
            raise LogError(f"not valid YAML ({str(exc).splitlines()[0]})", file=yp) from None
        if not isinstance(meta, dict):
            raise LogError("map YAML is not a mapping", file=yp)
        for key in ("image", "resolution", "origin"):
            if key not in meta:
                raise LogError("missing key", file=yp, field=key)
        try:
            res = float(meta["resolution"])
            origin = [float(v) for v in meta["origin"]]
            occ_t = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
            free_t = float(meta.get("free_thresh", FREE_THRESH))
            negate = bool(int(meta.get("negate", 0)))
        except (TypeError, ValueError):
            raise LogError("malformed number in map YAML", file=yp) from None
        if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
            raise LogError("origin must be [x, y, yaw], finite", file=yp, field="origin")
        if not (res > 0 and math.isfinite(res)):
            raise LogError(f"resolution must be a positive finite number of m per cell, got {res}", file=yp,
                           field="resolution")
        mode = str(meta.get("mode", "trinary"))
        img_path = Path(str(meta["image"]))
        if not img_path.is_absolute():
            img_path = yp.parent / img_path
        img = read_image(img_path)
        if img.ndim == 3:  # colour / alpha: map_server averages the colour channels
            img = img[..., :3].mean(axis=2) if img.shape[2] >= 3 else img[..., 0]
        maxval = 65535.0 if img.dtype == np.uint16 else 255.0
        pix = img.astype(np.float64)[::-1]  # bottom row first
        if mode == "raw":
            prob = np.where(pix <= 100, pix / 100.0, np.nan)
        else:
            occ = (maxval - pix) / maxval if not negate else pix / maxval
            if mode == "trinary":
                prob = np.full(occ.shape, np.nan)
                prob[occ > occ_t] = 1.0
                prob[occ < free_t] = 0.0
            elif mode == "scale":
                prob = np.where(occ > occ_t, 1.0, np.where(occ < free_t, 0.0, (occ - free_t) / (occ_t - free_t)))
            else:
                raise LogError(f"unknown mode {mode!r} (trinary, scale, raw)", file=yp, field="mode")
        return OccupancyGrid(prob.astype(np.float32), res, Pose2D(*origin))


_PNM_TOKEN = re.compile(rb"(?:\s|#[^\n]*\n)*(\S+)")


def read_image(path: Path) -> NDArray[np.uint8 | np.uint16]:
    """Read a PGM (P2/P5, 8 or 16 bit) directly, anything else through Pillow."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read map image: {exc.strerror or exc}", file=path) from None
    if data[:2] in (b"P5", b"P2"):
        pos = 2
        vals = []
        for _ in range(3):
            m = _PNM_TOKEN.match(data, pos)
            if m is None:
                raise LogError("truncated PGM header", file=path)
            try:
                vals.append(int(m.group(1)))
            except ValueError:
                raise LogError("malformed PGM header (width, height and maximum must be integers)",
                               file=path) from None
            pos = m.end()
        w, h, maxval = vals
        if w < 0 or h < 0 or not 0 < maxval <= 65535:
            raise LogError(f"malformed PGM header ({w} x {h}, maximum {maxval})", file=path)
        if data[:2] == b"P5":
            pos += 1  # single whitespace after maxval
            dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
            need = w * h * dtype.itemsize
            if len(data) - pos < need:
                raise LogError(f"PGM has {len(data) - pos} bytes of pixels, needs {need}", file=path)
            arr = np.frombuffer(data, dtype=dtype, count=w * h, offset=pos).reshape(h, w)
        else:
            arr = np.array(data[pos:].split()[: w * h], dtype=np.int64)
            if arr.size != w * h:
                raise LogError("truncated ASCII PGM", file=path)
            arr = arr.reshape(h, w)
        out = arr.astype(np.uint16 if maxval > 255 else np.uint8)
        if maxval not in (255, 65535):
            out = np.round(arr.astype(np.float64) * (255.0 / maxval)).astype(np.uint8)
        return out
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        raise LogError("only PGM images can be read without Pillow", file=path) from None
    try:
        with Image.open(path) as im:
            return np.asarray(im)
    except Exception as exc:  # noqa: BLE001 - Pillow raises many types
        raise LogError(f"cannot decode map image ({exc})", file=path) from None
