"""mrcal ``.cameramodel`` (dkogan/mrcal ``mrcal/cameramodel.py``, ``doc/lensmodels.org``).

A Python dict literal (comments allowed): ``lensmodel``, ``intrinsics`` (fx, fy, cx, cy, then
the model's distortion values), ``imagersize`` [w, h], ``rt_cam_ref`` (mrcal >= 2.5) and / or
``extrinsics`` (older; the same 6 numbers, Rodrigues r then t, reference to camera), optional
``valid_intrinsics_region`` (a polygon of pixels), ``icam_intrinsics``, ``optimization_inputs``.
Legacy spellings: ``distortion_model`` / ``lens_model`` for ``lensmodel`` and ``DISTORTION_``
for ``LENSMODEL_``. It is read as data (:func:`ast.literal_eval`, never ``eval``) and written
with round-trip digits (mrcal's own writer keeps 10). The pixel frame is OpenCV's (the centre
of the top-left pixel at (0, 0)).
"""
from icpio import conventions
from icpio.plugins import FormatSpec, name_score

PIXEL_ORIGIN = conventions.OPENCV
#: mrcal's OPENCVn distortion is OpenCV's vector of n.
OPENCV_COUNTS = {"LENSMODEL_OPENCV4": 4, "LENSMODEL_OPENCV5": 5, "LENSMODEL_OPENCV8": 8,
                 "LENSMODEL_OPENCV12": 12}
DISTORTION_ORDER = conventions.OPENCV_DISTORTION_ORDER
#: models with only fx fy cx cy: lensmodel -> canonical family
PLAIN = {"LENSMODEL_PINHOLE": "brown", "LENSMODEL_STEREOGRAPHIC": "stereographic",
         "LENSMODEL_LONLAT": "lonlat", "LENSMODEL_LATLON": "latlon"}
CAHVOR = "LENSMODEL_CAHVOR"
CAHVOR_ORDER = ("fx", "fy", "cx", "cy", "alpha", "beta", "r0", "r1", "r2")
SPLINED_PREFIX = "LENSMODEL_SPLINED_STEREOGRAPHIC_"
SPLINED_KEYS = ("order", "Nx", "Ny", "fov_x_deg")
REFUSED = {"LENSMODEL_CAHVORE": "CAHVORE is not a central projection (its rays do not meet in "
                                "one point); icpio has no such model"}
LENSMODEL_KEYS = ("lensmodel", "distortion_model", "lens_model")
EXTRINSICS_KEYS = ("rt_cam_ref", "extrinsics")
#: rt_cam_ref and extrinsics must agree this well when a file gives both (mrcal's own check).
EXTRINSICS_TOL = 1e-9
MAX_BYTES = 32 * 1024 * 1024
META_EXTRINSICS = "mrcal_rt_cam_ref"
META_REGION = "mrcal_valid_intrinsics_region"
META_READ = "mrcal_read"          # (lensmodel, intrinsics) as read


def canonical_lensmodel(name):
    """mrcal's current spelling of a (possibly legacy) model name."""
    if name.startswith("DISTORTION_"):
        return "LENSMODEL_" + name[len("DISTORTION_"):]
    return name


def probe(head: bytes, path: str) -> int:
    text = head.decode("utf-8", "replace")
    body = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#")).lstrip()
    if body.startswith("{") and any(f"'{k}'" in text or f'"{k}"' in text for k in LENSMODEL_KEYS):
        return 2
    return name_score(path, (".cameramodel",))


SPEC = FormatSpec(
    name="mrcal",
    description="mrcal .cameramodel (PINHOLE, OPENCV4/5/8/12, STEREOGRAPHIC, LONLAT, LATLON, "
                "CAHVOR; SPLINED_STEREOGRAPHIC read)",
    extensions=(".cameramodel",),
    probe=probe, marks=tuple(k.encode() for k in LENSMODEL_KEYS),
    models={"LENSMODEL_PINHOLE": "fx fy cx cy",
            "LENSMODEL_OPENCV4": "k1 k2 p1 p2", "LENSMODEL_OPENCV5": "k1 k2 p1 p2 k3",
            "LENSMODEL_OPENCV8": "k1 k2 p1 p2 k3 k4 k5 k6 (the default for a pinhole camera)",
            "LENSMODEL_OPENCV12": "OPENCV8 + thin prism s1..s4",
            "LENSMODEL_STEREOGRAPHIC": "2 tan(theta / 2), no distortion (the default for a "
                                       "camera that sees 90 degrees or more)",
            "LENSMODEL_LONLAT": "longitude / latitude (a panorama with free fx fy cx cy)",
            "LENSMODEL_LATLON": "latitude / longitude",
            "LENSMODEL_CAHVOR": "JPL CAHVOR: alpha beta (optical axis) r0 r1 r2"},
    multi_camera=False,
)
