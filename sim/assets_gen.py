"""Generated assets: ArUco marker textures for the MO cube (``sim/assets/mo_cube.obj``).

Every face of the cube is UV-mapped to the whole texture: a DICT_4X4_50 marker of
``MARKER_PX`` pixels inside a white border of ``BORDER_PX`` pixels, so the marker's side is
``MARKER_FRACTION`` of the cube edge. Textures are written once per process into a private
temporary folder.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

ASSETS = Path(__file__).resolve().parent / "assets"
ROBOT_URDF = ASSETS / "robot.urdf"
MO_OBJ = ASSETS / "mo_cube.obj"
ARUCO_DICT = cv2.aruco.DICT_4X4_50
MARKER_PX = 192
BORDER_PX = 32
TEXTURE_PX = MARKER_PX + 2 * BORDER_PX
MARKER_FRACTION = MARKER_PX / TEXTURE_PX  # marker side / cube edge

_dir: Path | None = None


def _texture_dir() -> Path:
    global _dir
    if _dir is None:
        _dir = Path(tempfile.mkdtemp(prefix="namo-sim-tex-"))
        atexit.register(shutil.rmtree, _dir, True)
    return _dir


def marker_texture(marker_id: int) -> Path:
    """PNG texture (RGB) of marker ``marker_id`` with its white border."""
    path = _texture_dir() / f"marker_{marker_id:02d}.png"
    if not path.exists():
        d = cv2.aruco.getPredefinedDictionary(ARUCO_DICT)
        img = np.full((TEXTURE_PX, TEXTURE_PX), 255, np.uint8)
        img[BORDER_PX:BORDER_PX + MARKER_PX, BORDER_PX:BORDER_PX + MARKER_PX] = \
            cv2.aruco.generateImageMarker(d, int(marker_id), MARKER_PX)
        cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    return path


def robot_urdf(radius: float, lift_travel: float) -> Path:
    """``assets/robot.urdf`` with its base radius and lift stroke set from robot.yaml (the
    shipped file has 0.30 m and 0.25 m; another value gets a generated copy)."""
    if abs(radius - 0.30) < 1e-9 and abs(lift_travel - 0.25) < 1e-9:
        return ROBOT_URDF
    path = _texture_dir() / f"robot_r{radius:.4f}_l{lift_travel:.4f}.urdf"
    if not path.exists():
        text = ROBOT_URDF.read_text()
        text = text.replace('radius="0.30"', f'radius="{radius:.4f}"')
        text = text.replace('upper="0.25"', f'upper="{lift_travel:.4f}"')
        text = text.replace('<origin xyz="0.32 0 0.06"/>', f'<origin xyz="{radius + 0.02:.4f} 0 0.06"/>')
        path.write_text(text)
    return path
