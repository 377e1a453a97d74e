"""Basalt calibration JSON (``calib.json``, cereal's JSON archive): the format's facts.

Layout (basalt-headers ``serialization/headers_serialization.h``): everything under ``value0``:
``T_imu_cam`` (one ``{px, py, pz, qx, qy, qz, qw}`` per camera), ``intrinsics`` (one
``{camera_type, intrinsics: {...}}`` per camera), ``resolution`` (``[[w, h], ...]``), then
``vignette``, IMU noise and bias, mocap keys; only ``intrinsics`` and ``resolution`` are ours,
everything else is kept when writing into an existing file. Pixels: OpenCV's (integer pixel
centres).
"""
from __future__ import annotations

import re

from icpio import conventions, probing
from icpio.plugins import FormatSpec

#: Pixels: OpenCV's (integer pixel centres).
PIXEL_ORIGIN = conventions.OPENCV

#: Names a Basalt calibration is written under (Basalt's data/*_calib.json; longest match wins
#: over OpenCV's plain ".json"; any other name needs --to basalt).
EXTENSIONS = ("_calib.json",)
K4 = ("fx", "fy", "cx", "cy")

#: camera_type -> (canonical family, base, Basalt's intrinsics keys in file order, the canonical
#: name of each, fixed canonical values)
MODELS = {
    "pinhole": ("brown", "pinhole", K4, K4, {}),
    "kb4": ("brown", "equidistant", K4 + ("k1", "k2", "k3", "k4"), K4 + ("k1", "k2", "k3", "k4"), {}),
    "eucm": ("eucm", "pinhole", K4 + ("alpha", "beta"), K4 + ("alpha", "beta"), {}),
    # Basalt's ucm: n = alpha |P| + (1 - alpha) z, which is EUCM with beta = 1
    "ucm": ("eucm", "pinhole", K4 + ("alpha",), K4 + ("alpha",), {"beta": 1.0}),
    "ds": ("ds", "pinhole", K4 + ("xi", "alpha"), K4 + ("xi", "alpha"), {}),
    # Basalt's fov: atan2(2 r tan(w/2), z) / w, the Devernay-Faugeras model (COLMAP FOV) for z > 0
    "fov": ("fov", "pinhole", K4 + ("w",), K4 + ("omega",), {}),
    # OpenCV's 8 coefficients k1 k2 p1 p2 k3 k4 k5 k6 (k4..k6 the rational denominator)
    "pinhole-radtan8": ("brown", "pinhole",
                        K4 + ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
                        K4 + ("k1", "k2", "p1", "p2", "k3", "d1", "d2", "d3"), {}),
}
#: pinhole-radtan8 also stores rpmax, the radius beyond which Basalt refuses to project; it is
#: kept in the camera's meta and written back; a camera that never came from such a
#: file has none, and is not written as pinhole-radtan8.
RPMAX = "rpmax"
#: Camera types Basalt has that icpio does not read (refused by name, never guessed).
UNSUPPORTED = ("bal",)

DESCRIPTIONS = {
    "pinhole": "pinhole, no distortion",
    "kb4": "Kannala-Brandt k1..k4 (OpenCV fisheye)",
    "eucm": "enhanced unified camera model (alpha, beta)",
    "ucm": "unified camera model (alpha; EUCM with beta = 1)",
    "ds": "double sphere (xi, alpha)",
    "fov": "field of view (Devernay-Faugeras w)",
    "pinhole-radtan8": "pinhole + OpenCV 8 coefficients (k1 k2 p1 p2 k3 k4 k5 k6)",
}

_VALUE0 = probing.lazy_re(rb'^[ \t\r\n]*\{[ \t\r\n]*"value0"[ \t\r\n]*:', re.S)
_TYPE = probing.lazy_re(rb'"camera_type"[ \t\r\n]*:')


def probe(head: bytes, path: str) -> int:
    """3 for cereal JSON opening with "value0" that names a camera_type (marks only Basalt has),
    else 0."""
    return 3 if _VALUE0.match(head) and _TYPE.search(head) else 0


#: The Camera.meta keys of this format (the reader sets them; a writer reads back those it keeps).
META_RPMAX = "basalt_rpmax"
META_TYPE = "basalt_camera_type"

SPEC = FormatSpec(
    name="basalt",
    description="Basalt calibration JSON (ds, eucm, ucm, kb4, fov, pinhole, pinhole-radtan8; writes "
                "into an existing file keeping T_imu_cam, IMU and vignette)",
    extensions=EXTENSIONS, probe=probe, models=DESCRIPTIONS, multi_camera=True, updates_existing=True,
    marks=(b'"value0"',))
