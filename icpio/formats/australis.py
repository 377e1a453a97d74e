"""Australis camera-parameter reports (``.txt``), as Australis and Metashape write them: what the
reader and the writer share.

Layout (Metashape ``CalibrationFormatAustralis``; the real Australis report has the same camera
section and goes on with other sections, which are ignored)::

    Australis Bundle Adjustment Results: Camera Parameters
    ...header lines (date, project, ...)...
    Results for Camera 1    <label>      Lens
    Sensor Size        Pixel Size (mm)
      H    6000           0.00377296
      V    4000           0.00377296
      Camera    Initial      Total          Final        Initial         Final
     Variable    Value     Adjustment       Value       Std. Error     Std. Error
        C       18.7997      0.00000       18.7997       1.0e+003         0.0148 (mm)
       ...  XP, YP, K1, K2, K3, P1, P2, B1, B2
    Maximum Observational Radial Distance Encountered:      13.604 mm

Each parameter row is: name, Initial Value, Total Adjustment, Final Value, Initial Std. Error,
Final Std. Error, and an optional unit.

Conventions: the photogrammetric frame (:data:`FRAME`, :func:`icpio.conventions.ph_mm_from_pixel`):
C, XP, YP in mm, XP/YP from the image centre with y up, the parameters of :class:`icpio.models.PH`
as they are; the image size and pixel pitch come from the "Sensor Size" rows.
"""
from __future__ import annotations

import re

from icpio import conventions, probing
from icpio.plugins import FormatSpec

#: Australis values are in the photogrammetric image frame (mm, from the image centre, y up).
FRAME = conventions.PH_FRAME
EXTENSIONS = (".txt",)

TITLE = "Australis Bundle Adjustment Results"
#: (file row, canonical PH parameter, unit written after the row) in file order.
ROWS = (("C", "c", " (mm)"), ("XP", "xp", " (mm)"), ("YP", "yp", " (mm)"), ("K1", "K1", ""),
        ("K2", "K2", ""), ("K3", "K3", ""), ("P1", "P1", ""), ("P2", "P2", ""), ("B1", "B1", ""),
        ("B2", "B2", ""))
CANONICAL = {row: name for row, name, _ in ROWS}
#: Rows a report may leave out (0).
OPTIONAL = ("B1", "B2")
#: Rows in mm (the others are coefficients).
MM_ROWS = ("C", "XP", "YP")
#: The numeric columns of a parameter row.
COLUMNS = ("Initial Value", "Total Adjustment", "Final Value", "Initial Std. Error",
           "Final Std. Error")
FINAL, FINAL_STD = 2, 4

#: Camera.meta keys: the camera's number in its report; the "Maximum Observational Radial
#: Distance Encountered" line.
META_NUMBER = "australis_camera"
META_MAX_RADIUS = "max_radial_distance_mm"

MODELS = {"ph": "the Australis 10-parameter photogrammetric model: C, XP, YP (mm, from the "
                "image centre, y up), K1-K3, P1, P2, B1, B2 (a correction of measured points)"}

# Every pattern here runs on file content: each is linear (no two unbounded quantifiers that can
# share characters), see tests/test_fuzz.py. A number's digits split one way only: "1.5", not
# "1" + "" + ".5" ("\d+\.?\d*" tries every split of a digit run: quadratic).
NUMBER = probing.lazy_re(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")

# the probe: the title or a camera section, plus the first parameter rows
_PROBE_HEAD = probing.lazy_re(rb"Australis[ \t]+Bundle[ \t]+Adjustment[ \t]+Results|"
                         rb"Results[ \t]+for[ \t]+Camera", re.IGNORECASE)
_N = NUMBER.pattern.encode()
_PROBE_ROWS = [probing.lazy_re(rb"^[ \t]*" + name + rb"(?:[ \t]+" + _N + rb"){5}", re.MULTILINE)
               for name in (rb"C", rb"XP", rb"YP", rb"K1")]


def probe(head: bytes, path: str) -> int:
    if not _PROBE_HEAD.search(head):
        return 0
    if all(r.search(head) for r in _PROBE_ROWS):
        return 2
    # the title without a readable table: ours to report on, but not sure
    return 1 if TITLE.encode() in head else 0


SPEC = FormatSpec(
    name="australis",
    description="Australis camera-parameter report (.txt; also written and imported by Metashape)",
    extensions=EXTENSIONS,
    probe=probe, marks=(b"Results",),
    models=MODELS,
    multi_camera=True,
)
