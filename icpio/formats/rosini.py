"""ROS camera_calibration INI (``ost.ini`` / ``ost.txt``, the Videre "oST" layout).

Layout (camera_calibration_parsers ``parse_ini.cpp``; image_pipeline ``calibrator.py`` lrost):
an ``[image]`` section with ``width`` and ``height``, then a ``[<camera name>]`` section with
``camera matrix`` (3 rows), ``distortion`` (one row), ``rectification`` (3 rows) and
``projection`` (3 rows of 4); each key on its own line, its values on the lines after it;
``#`` and ``;`` start comments. A stereo ``ost.txt`` is two such blocks one after the other
(ROS itself keeps only the last camera; we read every camera section, each with the ``[image]``
size before it). K and D are OpenCV's, in OpenCV's pixel frame.
"""
from icpio import conventions
from icpio.plugins import FormatSpec, name_score

PIXEL_ORIGIN = conventions.OPENCV
#: ROS distortion models by coefficient count (D in OpenCV order).
ROS_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}
DISTORTION_ORDER = conventions.OPENCV_DISTORTION_ORDER
#: The 4-coefficient vector the Python calibrator writes for a fisheye, with no model name.
AMBIGUOUS_COUNT = 4
IN_MODELS = ("pinhole", "fisheye")

IMAGE_SECTION = "image"
EXTERNALS_SECTION = "externals"
#: key -> (rows, columns) of the values that follow it.
MATRIX_KEYS = {"camera matrix": (3, 3), "rectification": (3, 3), "projection": (3, 4)}
SIZE_KEYS = ("width", "height")
DISTORTION_KEY = "distortion"
COMMENTS = ("#", ";")
HEADER = "# oST version 5.0 parameters"

#: Camera.meta keys for what the file holds beside K and D.
META_R = "ros_rectification_matrix"
META_P = "ros_projection_matrix"
META_KD = "rosini_read"       # (K, D) as read: the projection stays valid while they do

EXTENSIONS = (".ini", ".txt")


def _lines(head):
    text = head.decode("utf-8", "replace")
    out = []
    for line in text.splitlines()[:200]:
        s = line.strip()
        if s and not s.startswith(COMMENTS):
            out.append(s.lower())
    return out


def probe(head: bytes, path: str) -> int:
    """2 for an ``[image]`` section followed by width/height keys or a section holding a
    ``camera matrix`` key; 0 for anything else (``.txt`` is shared
    with Australis, COLMAP, DSO: only content counts there); 1 for another ``.ini``."""
    lines = _lines(head)
    if IMAGE_SECTION in {ln[1:-1].strip() for ln in lines if ln.startswith("[") and ln.endswith("]")}:
        if "width" in lines and "height" in lines:
            return 2
    if any(ln.startswith("[") and ln.endswith("]") for ln in lines) and "camera matrix" in lines:
        return 2
    return name_score(path, (".ini",))


SPEC = FormatSpec(
    name="rosini",
    description="ROS camera_calibration INI (ost.ini / ost.txt; plumb_bob, rational_polynomial; "
                "stereo files read camera by camera)",
    extensions=(".ini", "ost.txt"),
    probe=probe, marks=(IMAGE_SECTION.encode(), b"camera matrix"),
    models={"5": "plumb_bob: k1 k2 p1 p2 k3 (the default)",
            "8": "rational_polynomial: k1 k2 p1 p2 k3 k4 k5 k6"},
    multi_camera=True,
)
