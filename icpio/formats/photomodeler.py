"""PhotoModeler calibrations: the "Status Report Tree" text report (its "Camera Calibration
Standard Deviations" block) and the "Export Text File" (as DBAT, N. Borlin, reads it:
``code/file/loadpm.m``: line 1 title, line 2 tolerance, max iterations and, appended by DBAT's
users, the image width and height in pixels; line 3 default point deviations; line 4 the camera
``focal Xp Yp Fw Fh K1 K2 K3 P1 P2``; line 5 their deviations; then the photo blocks).

The model is the photogrammetric correction of :class:`icpio.models.PH` term for term (glimpse
``convert/cameras/photomodeler.py``: x_c = x + x (K1 r^2 + K2 r^4 + K3 r^6) + P1 (r^2 + 2x^2) +
2 P2 x y, y up, mm), so focal, K1-K3, P1, P2 carry over unchanged. Only the principal point moves:
PhotoModeler measures Xp, Yp in mm from the top-left corner of the format (Fw x Fh mm), y down
(:func:`icpio.conventions.ph_principal_point_from_corner`), and the pixel size is Fw / width,
Fh / height. Neither file always gives the image size in pixels (the report never does): a reader
then needs it (``image_size=(w, h)``).

The export prints K1-K3 with 5 decimals (``0.00498 -0.00010 0.00000``), which loses most of their
digits; the reader records how many each value carried (``Camera.meta["photomodeler_digits"]``)
and warns.
"""
from icpio.plugins import FormatSpec

#: Line 4 / the report's parameters, in file order, with the canonical PH name (Xp, Yp, Fw, Fh
#: are not PH parameters: they give xp, yp and the pixel size).
EXPORT_FIELDS = ("focal", "Xp", "Yp", "Fw", "Fh", "K1", "K2", "K3", "P1", "P2")
CANONICAL = {"focal": "c", "K1": "K1", "K2": "K2", "K3": "K3", "P1": "P1", "P2": "P2"}
#: The canonical parameter whose standard deviation each field's deviation is (Xp, Yp move by a
#: constant only, so theirs are xp's and yp's).
STD_NAMES = dict(CANONICAL, Xp="xp", Yp="yp")
#: The report's item titles (their first word) in the calibration block.
REPORT_ITEMS = {"Focal": "focal", "Xp": "Xp", "Yp": "Yp", "Fw": "Fw", "Fh": "Fh", "K1": "K1",
                "K2": "K2", "K3": "K3", "P1": "P1", "P2": "P2"}
REPORT_BLOCK = "Camera Calibration Standard Deviations"
#: Fewer significant digits than this in a K value earns a warning.
FEW_DIGITS = 6
META_DIGITS = "photomodeler_digits"
META_VALUES = "photomodeler_values"
META_HEADER = "photomodeler_header"      # an export's lines 2, 3, 5 as read
#: What a new export's lines 2, 3 and 5 hold when the camera brings none (DBAT's sample values:
#: tolerance, iterations; default point deviations; camera deviations).
DEFAULT_LINE2 = (0.0005, 20)
DEFAULT_LINE3 = (1.0, 0.1, 10.0, 100.0, 100.0, 100.0, 20.0, 20.0, 20.0)


def probe(head: bytes, path: str) -> int:
    text = head[:65536].decode("latin-1")
    if "Status Report Tree" in text[:200] and "PhotoModeler" in text:
        return 3
    lines = text.splitlines()
    if len(lines) >= 5 and lines[0].startswith("Bundle Soln"):
        return 3
    return 0


SPEC = FormatSpec(
    name="photomodeler",
    description="PhotoModeler calibration report (read) and Export Text File (read, write)",
    extensions=(".txt",),
    probe=probe, marks=(b"PhotoModeler", b"Bundle Soln"),
    models={"ph": "PhotoModeler's camera: focal, Xp Yp (mm from the top-left corner, y down), "
                  "Fw Fh (format mm), K1-K3, P1 P2 (the PH correction model)"},
    multi_camera=False,
)


def digits(text):
    """(decimals, significant digits) a number was printed with."""
    t = text.strip().lstrip("+-")
    mant = t.split("e")[0].split("E")[0]
    dec = len(mant.split(".", 1)[1]) if "." in mant else 0
    sig = len(mant.replace(".", "").lstrip("0"))
    return dec, sig
