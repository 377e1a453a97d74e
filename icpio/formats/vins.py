"""VINS-Mono / VINS-Fusion configs and camodocal ``camera_calib.yaml``: the format's facts.

Layout (camodocal ``camera_models/{Pinhole,Equidistant,Cata}Camera.cc``, ``readFromYamlFile``):
cv::FileStorage YAML (``%YAML:1.0``) with ``model_type``, ``camera_name``, ``image_width``,
``image_height`` and per model:

* PINHOLE: ``distortion_parameters {k1, k2, p1, p2}`` (OpenCV's order),
  ``projection_parameters {fx, fy, cx, cy}``;
* KANNALA_BRANDT: ``projection_parameters {k2, k3, k4, k5, mu, mv, u0, v0}`` with
  theta_d = theta + k2 theta^3 + k3 theta^5 + k4 theta^7 + k5 theta^9: camodocal k2..k5 are
  OpenCV fisheye k1..k4 (VINS-Mono#261);
* MEI: ``mirror_parameters {xi}``, ``distortion_parameters {k1, k2, p1, p2}``,
  ``projection_parameters {gamma1, gamma2, u0, v0}`` (the unified model, icpio ``mei``);
* SCARAMUZZA (OCamCalib polynomial): not implemented, refused by name.

Pixels: OpenCV's (integer pixel centres). A VINS config holds much more (IMU, extrinsics,
feature tracker); a new file is a camodocal calibration (the camera keys only); written into an
existing config only the camera keys change.
"""
from __future__ import annotations

import re

from icpio import conventions, probing
from icpio.plugins import FormatSpec

#: Pixels: OpenCV's (integer pixel centres).
PIXEL_ORIGIN = conventions.OPENCV

#: Names a camodocal calibration is written under (``<camera>_camera_calib.yaml``; longest match
#: wins over OpenCV's plain ".yaml"; any other name needs --to vins).
EXTENSIONS = ("camera_calib.yaml",)

#: model_type -> (canonical family, base, [(section, ((file key, canonical name), ...)), ...])
MODELS = {
    "PINHOLE": ("brown", "pinhole", (
        ("distortion_parameters", (("k1", "k1"), ("k2", "k2"), ("p1", "p1"), ("p2", "p2"))),
        ("projection_parameters", (("fx", "fx"), ("fy", "fy"), ("cx", "cx"), ("cy", "cy"))))),
    "KANNALA_BRANDT": ("brown", "equidistant", (
        ("projection_parameters", (("k2", "k1"), ("k3", "k2"), ("k4", "k3"), ("k5", "k4"),
                                   ("mu", "fx"), ("mv", "fy"), ("u0", "cx"), ("v0", "cy"))),)),
    "MEI": ("mei", "pinhole", (
        ("mirror_parameters", (("xi", "xi"),)),
        ("distortion_parameters", (("k1", "k1"), ("k2", "k2"), ("p1", "p1"), ("p2", "p2"))),
        ("projection_parameters", (("gamma1", "fx"), ("gamma2", "fy"), ("u0", "cx"),
                                   ("v0", "cy"))))),
}
#: The top-level maps a camodocal model stores its parameters in (replaced when writing into a file).
PARAMETER_MAPS = ("mirror_parameters", "distortion_parameters", "projection_parameters")
#: camodocal model types icpio does not implement (refused by name, never guessed).
UNSUPPORTED = ("SCARAMUZZA",)

DESCRIPTIONS = {
    "PINHOLE": "pinhole + k1 k2 p1 p2 (OpenCV order)",
    "KANNALA_BRANDT": "Kannala-Brandt (camodocal k2..k5 = OpenCV fisheye k1..k4)",
    "MEI": "unified camera model (xi) + k1 k2 p1 p2",
}

_MODEL_TYPE = probing.lazy_re(rb"^model_type[ \t]*:[ \t]*[\"']?([A-Za-z_]+)", re.M)
_PARAMETERS = probing.lazy_re(rb"^projection_parameters[ \t]*:", re.M)


def probe(head: bytes, path: str) -> int:
    """3 for YAML with a top-level model_type camodocal has and its projection_parameters map:
    marks only camodocal files have (they are also cv::FileStorage YAML, which OpenCV's probe
    scores 2); else 0."""
    m = _MODEL_TYPE.search(head)
    if m and m.group(1).decode("ascii").upper() in tuple(MODELS) + UNSUPPORTED \
            and _PARAMETERS.search(head):
        return 3
    return 0


#: The Camera.meta keys of this format (the reader sets them; a writer reads back those it keeps).
META_MODEL = "vins_model_type"

SPEC = FormatSpec(
    name="vins",
    description="VINS-Mono/Fusion config and camodocal camera_calib YAML (PINHOLE, "
                "KANNALA_BRANDT, MEI; writes into an existing config keeping every other line)",
    extensions=EXTENSIONS, probe=probe, models=DESCRIPTIONS, multi_camera=False, updates_existing=True,
    marks=(b"model_type",))
