"""Pix4D ``params`` files, one camera model (perspective) in three layouts:

* ``*_calibrated_camera_parameters.txt``: per image name w h, K 3x3 in pixels, radial R1 R2 R3,
  tangential T1 T2, position t, rotation R (read);
* ``*_calibrated_internal_camera_parameters.cam``: Inpho-style, mm, three principal-point
  offsets (read, written);
* ``*_pix4d_calibrated_internal_camera_parameters.cam``: Pix4D's own, mm, the principal point
  from the image corner (read, written when the output's name ends so).

Pix4D's perspective model (support.pix4d.com article 202559089): on x_h = X/Z, y_h = Y/Z,
x_hd = x_h (1 + R1 r^2 + R2 r^4 + R3 r^6) + 2 T1 x_h y_h + T2 (r^2 + 2 x_h^2), and the y
analogue with T2 and T1 exchanged: the canonical Brown k1..k3 = R1..R3, p1 = T1, p2 = T2, one
focal length.

Frames, file by file. The article's Figure 2 puts the origin at the lower-left image corner: that
is its own formula's frame (PATB camera axes, y up); no file below uses it.

* ``.txt``: K is a y-down pixel matrix with the top-left image *corner* at (0, 0) (COLMAP's frame).
  Its R rows are a proper rotation whose camera z points to the ground for the nadir images of the
  shared sample (third row ~ (0, 0, -1)): x right, y down, z forward. Pix4D's OPF tools say the
  same of their principal point (pyopf ``PerspectiveInternals.principal_point_px``: "with
  respect to the top left corner in pixels"; opf2colmap copies it into COLMAP unshifted).
* ``.cam`` (Inpho): F mm, pixel size = sensor mm / image px. Derived from the shared sample (exact
  to 1e-12): ``SYM_DIST K0 K1 K2 K3`` with K_i = R_i / F^(2i+1), ``DEC_DIST p1 p2 p3`` with
  p_i = T_i / F^2 (F in mm), and three principal-point offsets (from w/2, h/2 of K's frame):

  - ``(Inpho)`` mm: ( (cx - w/2) psx, (h/2 - cy) psy ): the photogrammetric frame, y up;
  - mm: ( (w/2 - cx) psx, (h/2 - cy) psy );
  - pixel: ( w/2 - cx, h/2 - cy ).

* ``_pix4d_.cam``: ``Pix4D camera calibration file N`` (N = 0, 1, ... one block a camera),
  ``#Focal Length mm assuming a sensor width of WxHmm``, then ``F``, ``Px``, ``Py`` in mm and
  ``K1 K2 K3``, ``T1 T2`` as the ``.txt``'s R1-R3, T1 T2 (no rescaling). Px, Py are K's cx, cy
  times the pixel size: mm from the top-left corner, **y down**. Source: the pair of one project
  (maize, 4608x3456) printed in EasyIDP ``easyidp/pix4d.py`` @2af7776c, ``read_cicp`` and
  ``read_ccp`` docstrings: F/ps = K[0,0], Px/ps = cx, Py/ps = cy exactly in doubles (a y-up Py
  would put cy 120 px away), K1-K3 and T1 T2 equal to the digit; the keys also in resippy's
  reader and the Digi3D documentation. The file gives no image size: it comes from the caller
  (``image_size``) or from the project's ``.txt`` beside it, which must agree.

Fisheye: Pix4D's theta-polynomial model with the affine C D E F (the "Camera Internals for fisheye
lens" note, OPF ``FisheyeInternals``) has no documented layout in any of these files; icpio reads
none and refuses a ``.cam`` block holding keys it does not know.
"""
from icpio import conventions
from icpio.plugins import FormatSpec, extension_fits

PIXEL_ORIGIN = conventions.COLMAP

#: (sign x, sign y, in mm?) of each principal-point offset variant, in file order, against the
#: canonical offset (cx - centre, cy - centre) with x right, y down.
OFFSETS = (("Inpho", (1, -1), True), ("mm", (-1, -1), True), ("pixel", (-1, -1), False))
#: The comment line before each XPOFF/YPOFF pair (Pix4D's spelling, trailing space included).
OFFSET_COMMENTS = ("#Principal Point Offset xpoff ypoff in mm (Inpho)",
                   "#Principal Point Offset xpoff ypoff in mm ",
                   "#Principal Point Offset xpoff ypoff in pixel ")
#: SYM_DIST holds K0..K3: K_i = R_i / F^(2i+1); K0 (a linear term) has no place in Pix4D's model.
SYM_POWERS = {"k1": 3, "k2": 5, "k3": 7}
#: DEC_DIST holds p1, p2, p3: p_i = T_i / F^2 (T1 = canonical p1, T2 = p2); p3 has no place.
DEC_POWER = 2

CAM_TITLE = "camera_calibration_file 0"
TXT_HEADER = ("fileName imageWidth imageHeight ", "camera matrix K [3x3]",
              "radial distortion [3x1]", "tangential distortion [2x1]",
              "camera position t [3x1]", "camera rotation R [3x3]",
              "camera model m = K [R|-Rt] X")
#: Lines per image in the .txt: name line, K (3), radial, tangential, t, R (3).
TXT_BLOCK = 10
#: A Pix4D .cam written for a camera with no known pixel size assumes this sensor width (mm), as
#: Pix4D's own header says it assumes one.
ASSUMED_SENSOR_WIDTH_MM = 36.0

# --- the _pix4d_ variant -----------------------------------------------------------------------
#: Each camera's block starts with this and its index.
PIX4D_TITLE = "Pix4D camera calibration file"
#: The name Pix4D gives the variant (``<project>`` before it); the writer writes the variant for
#: an output so named, and the project's .txt is ``<project>`` + TXT_SUFFIX.
PIX4D_SUFFIX = "_pix4d_calibrated_internal_camera_parameters.cam"
TXT_SUFFIX = "_calibrated_camera_parameters.txt"
#: The keys of a block, in Pix4D's order, each a number.
PIX4D_KEYS = ("F", "Px", "Py", "K1", "K2", "K3", "T1", "T2")
#: The comment line Pix4D writes before a key (the sensor line ends "<w>x<h>mm").
PIX4D_COMMENTS = {"F": "#Focal Length mm assuming a sensor width of ",
                  "Px": "#Principal Point mm", "K1": "#Symmetrical Lens Distortion Coeffs",
                  "T1": "#Tangential Lens Distortion Coeffs"}

META_IMAGES = "pix4d_images"          # the image names of a .txt camera
META_POSES = "pix4d_poses"            # {name: (t, R)} as read from a .txt


def probe(head: bytes, path: str) -> int:
    text = head[:4096].decode("latin-1")
    first = text.lstrip().split("\n", 1)[0].strip()
    if first == CAM_TITLE and "FOCAL" in text:
        return 3
    if first.startswith(PIX4D_TITLE):
        return 3
    lines = [ln.strip() for ln in text.splitlines()[:8]]
    if len(lines) >= 7 and lines[1] == TXT_HEADER[1] and lines[6].startswith("camera model m"):
        return 3
    return 1 if extension_fits(path, (".cam",)) else 0


MODELS = {"perspective": "Pix4D perspective: F (mm, with the pixel size), principal point, "
                         "R1-R3, T1 T2 (= Brown k1-k3, p1 p2, one focal length)"}
SPEC = FormatSpec(name="pix4d", extensions=(".cam",), probe=probe, models=MODELS,
                  marks=(CAM_TITLE.encode(), PIX4D_TITLE.encode(), TXT_HEADER[1].encode()),
                  description="Pix4D calibrated_internal_camera_parameters.cam and its _pix4d_ "
                              "variant (read, write), calibrated_camera_parameters.txt (read)")
