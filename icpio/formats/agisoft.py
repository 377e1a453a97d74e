"""Agisoft Metashape / PhotoScan / Agisoft Lens calibration XML: what the reader and the writer
share (layouts, element names, the model mapping and its conventions).

Three layouts are read (see the project's reference notes on Agisoft):

1. the standalone ``<calibration>`` file ("Export Calibration...", ``Calibration.save``):
   ``projection, width, height, f, cx, cy, b1, b2, k1..k4, p1..p4, date`` in any order, a missing
   parameter meaning 0; it is also the one layout written;
2. the ``<sensors>`` of a ``cameras.xml`` export (root ``<document>``) or of a project chunk's
   ``doc.xml`` (root ``<chunk>``): every ``<sensor>`` with a ``<calibration>`` becomes a camera;
3. the legacy Agisoft Lens / PhotoScan <= 1.2 parameterisation with ``fx, fy, skew`` and an
   absolute ``cx, cy`` (detected by ``<fx>`` present and ``<f>`` absent, in either of the above).

The Metashape model (manual, Appendix "Camera models"), in Metashape pixels (:data:`PIXEL_ORIGIN`,
the centre of the top-left pixel at (0.5, 0.5)):

    x' = x(1 + K1 r^2 + K2 r^4 + K3 r^6 + K4 r^8) + (P1(r^2 + 2x^2) + 2 P2 x y)(1 + P3 r^2 + P4 r^4)
    y' = y(1 + ...)                              + (P2(r^2 + 2y^2) + 2 P1 x y)(1 + P3 r^2 + P4 r^4)
    u = w/2 + cx + x'(f + B1) + y' B2,   v = h/2 + cy + y' f

It is the canonical Brown model with fx = f + b1, fy = f, skew = b2 (:func:`affinity_to_canonical`),
the principal point an offset from the image centre in Metashape's origin
(:func:`icpio.conventions.centre_offset_to_canonical`), k1..k4 = K1..K4, (P1, P2) in
:data:`TANGENTIAL_ORDER` (swapped against OpenCV), p3, p4 = P3, P4. ``fisheye`` (and Metashape
2.3's ``equidistant_fisheye``) is the same on the equidistant base (x = x0 atan(r0)/r0).

The legacy layout: u = cx + x' fx + y' skew, v = cy + y' fy with an absolute principal point in
:data:`LEGACY_PIXEL_ORIGIN` and P1/P2 in :data:`LEGACY_TANGENTIAL_ORDER` (Lens 0.4.0 manual as
quoted by Agisoft on forum topic 6437; OrientAL's PhotoScan 1.2.4 reader converts with f = fy,
b1 = fx - fy, b2 = skew, cx_new = cx_old - w/2 and swaps P1/P2 into the new order, checked against
PhotoScan's cam.project(); F = Fy, B1 = Fx - Fy, B2 = skew is also what Agisoft staff
(A. Pasumansky) state there). The canonical fx, fy, skew are then the legacy ones directly.
"""
from __future__ import annotations

import math

from icpio import conventions, probing
from icpio.errors import FormatError, as_format_error
from icpio.plugins import FormatSpec, name_score

#: Metashape pixels: the top-left image corner at (0, 0).
PIXEL_ORIGIN = conventions.METASHAPE
#: Metashape's P1 is OpenCV's p2.
TANGENTIAL_ORDER = conventions.TANGENTIAL_SWAPPED
#: Agisoft Lens / PhotoScan <= 1.2 files with ``fx, fy, skew`` and an *absolute* principal point
#: ``cx, cy``: the same pixel origin as Metashape (corner at (0, 0)), since the new offsets are
#: cx_new = cx_old - w/2; their x' = x R + P2 (r^2 + 2x^2) + 2 P1 x y is OpenCV's order.
LEGACY_PIXEL_ORIGIN = conventions.METASHAPE
LEGACY_TANGENTIAL_ORDER = conventions.TANGENTIAL_OPENCV
EXTENSIONS = (".xml",)

#: Metashape parameters of the current layout, in Metashape's own element order.
PARAMS = ("f", "cx", "cy", "b1", "b2", "k1", "k2", "k3", "k4", "p1", "p2", "p3", "p4")
#: Agisoft Lens / PhotoScan <= 1.2 parameters (the Lens 0.4.0 model has K1..K3, P1, P2; files of
#: that era also carry k4).
LEGACY_PARAMS = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "k3", "k4", "p1", "p2")
#: Non-parameter elements a calibration may hold.
OTHER_ELEMENTS = ("projection", "width", "height", "date", "resolution")

FRAME = "frame"
#: Projections on the equidistant base: "fisheye" (all versions; the legacy Fisheye type is
#: equidistant, per the 2.2/2.3 manuals' formulas) and 2.3's "equidistant_fisheye".
FISHEYE = ("fisheye", "equidistant_fisheye")
SPHERICAL = "spherical"
UNSUPPORTED = {
    "equisolid_fisheye": "an equisolid fisheye is not the equidistant model, and icpio has no "
                         "canonical equisolid model",
    "cylindrical": "Metashape's cylindrical projection has no published equations icpio could "
                   "map",
    "rpc": "an RPC (rational polynomial) satellite sensor is not a central camera model",
}
CLASSES = ("adjusted", "initial")

#: Camera.meta keys: the Metashape numbers exactly as read (new layout only), so that an
#: unchanged camera is written back with them; the ``<covariance>`` as written.
META_VALUES = "agisoft_values"
META_COVARIANCE = "agisoft_covariance"

MODELS = {
    "frame": "Metashape frame camera: f, cx, cy, b1, b2, k1-k4, p1-p4 on a pinhole "
             "(= Brown fx, fy, cx, cy, skew, k1-k4, p1-p4)",
    "fisheye": "Metashape fisheye camera: the same terms on the equidistant base "
               "(OpenCV fisheye plus tangential terms)",
}


# --- the mapping -------------------------------------------------------------------------------

def affinity_to_canonical(f, b1, b2):
    """Metashape ``f``, ``b1`` (affinity), ``b2`` (non-orthogonality) -> canonical (fx, fy, skew):
    fx = f + b1, fy = f, skew = b2 (u = fx x'' + skew y'' + cx, v = fy y'' + cy)."""
    return f + b1, f, b2


def canonical_to_affinity(fx, fy, skew):
    """Canonical (fx, fy, skew) -> Metashape (f, b1, b2): f = fy, b1 = fx - fy, b2 = skew
    (the same relation Agisoft staff give for the old fx/fy/skew files: F = Fy, B1 = Fx - Fy)."""
    return fy, fx - fy, skew


def spherical_focal(width):
    """Metashape's spherical (equirectangular) sensor, u = w/2 + f atan2(X, Z),
    v = h/2 + f atan(Y / hypot(X, Z)) (the formula as implemented by pyLibPhotogrammetry): a full
    360 x 180 degree panorama has f = w / (2 pi) (and h = w / 2)."""
    return width / (2.0 * math.pi)


def build_model(parsed, path=None, place=None):
    """The canonical model of a parsed calibration (``projection``, ``width``, ``height``,
    ``legacy``, ``values``: Metashape names -> float); bad values are a FormatError at ``place``."""
    from icpio.models import Brown

    proj, W, H, vals = parsed["projection"], parsed["width"], parsed["height"], parsed["values"]
    get = lambda n: vals.get(n, 0.0)                                         # noqa: E731
    if proj in UNSUPPORTED:
        raise FormatError(path, place, f"projection {proj!r}: {UNSUPPORTED[proj]}")
    if proj == SPHERICAL:
        return spherical_model(path, place, W, H, vals)
    if proj != FRAME and proj not in FISHEYE:
        raise FormatError(path, place, f"unknown projection {proj!r} (icpio reads frame, "
                                       f"{', '.join(FISHEYE)} and spherical)")
    base = "pinhole" if proj == FRAME else "equidistant"
    if parsed["legacy"]:
        fx, fy, skew = get("fx"), get("fy"), get("skew")
        cx = LEGACY_PIXEL_ORIGIN.to_canonical(get("cx"))
        cy = LEGACY_PIXEL_ORIGIN.to_canonical(get("cy"))
        p1, p2 = conventions.tangential_to_canonical(get("p1"), get("p2"), LEGACY_TANGENTIAL_ORDER)
        p3 = p4 = 0.0
    else:
        fx, fy, skew = affinity_to_canonical(get("f"), get("b1"), get("b2"))
        cx, cy = conventions.centre_offset_to_canonical(get("cx"), get("cy"), W, H, PIXEL_ORIGIN)
        p1, p2 = conventions.tangential_to_canonical(get("p1"), get("p2"), TANGENTIAL_ORDER)
        p3, p4 = get("p3"), get("p4")
    with as_format_error(path, place, _focal_words(parsed, fx, fy)):
        return Brown(W, H, base=base, fx=fx, fy=fy, cx=cx, cy=cy, skew=skew,
                     k1=get("k1"), k2=get("k2"), k3=get("k3"), k4=get("k4"),
                     p1=p1, p2=p2, p3=p3, p4=p4)


def _focal_words(parsed, fx, fy):
    """The file's own names for a focal length the model refuses, before the model's reason."""
    vals = parsed["values"]
    if fx > 0 and fy > 0:
        return ""
    if parsed["legacy"]:
        return f"fx and fy must be positive (fx={vals.get('fx', 0.0)!r}, fy={vals.get('fy', 0.0)!r}): "
    f = vals.get("f", 0.0)
    if not f > 0:
        return f"f must be positive (got {f!r}): "
    return f"f + b1 must be positive (f={f!r}, b1={vals.get('b1', 0.0)!r}): "


def spherical_model(path, place, W, H, vals):
    """Metashape's spherical sensor as the canonical full equirectangular panorama.

    With u = w/2 + f atan2(X, Z) and v = h/2 + f atan(Y / hypot(X, Z)) in Metashape pixels
    (the formula as pyLibPhotogrammetry implements it; not the manual's text) and the half-pixel
    origin, this is exactly :class:`Equirectangular` (w = W, h = H) when f = W / (2 pi) and
    H = W / 2; anything else is refused rather than approximated.
    """
    from icpio.models import Equirectangular

    extra = sorted(n for n, v in vals.items() if n != "f" and v != 0.0)
    if extra:
        raise FormatError(path, place, f"spherical sensor with {', '.join(extra)}: the "
                                       "equirectangular projection has no such terms")
    if 2 * H != W:
        raise FormatError(path, place, f"spherical sensor of {W}x{H}: only a full 2:1 "
                                       "equirectangular panorama is mapped exactly")
    f0 = spherical_focal(W)
    if "f" in vals and not abs(vals["f"] - f0) <= 1e-9 * f0:
        raise FormatError(path, place, f"spherical sensor with f={vals['f']!r}: a full panorama "
                                       f"of width {W} has f = w / (2 pi) = {f0!r}")
    return Equirectangular(W, H, w=W, h=H)


# --- the covariance ----------------------------------------------------------------------------
#: Canonical Brown parameter as a linear combination of Metashape calibration parameters.
COVARIANCE_LINEAR = {
    "fx": {"f": 1.0, "b1": 1.0}, "fy": {"f": 1.0}, "cx": {"cx": 1.0}, "cy": {"cy": 1.0},
    "skew": {"b2": 1.0}, "k1": {"k1": 1.0}, "k2": {"k2": 1.0}, "k3": {"k3": 1.0},
    "k4": {"k4": 1.0}, "p1": {"p2": 1.0}, "p2": {"p1": 1.0}, "p3": {"p3": 1.0}, "p4": {"p4": 1.0},
}
#: The same for the Agisoft Lens / PhotoScan <= 1.2 parameters (fx, fy, skew, absolute cx, cy).
LEGACY_COVARIANCE_LINEAR = {
    "fx": {"fx": 1.0}, "fy": {"fy": 1.0}, "cx": {"cx": 1.0}, "cy": {"cy": 1.0},
    "skew": {"skew": 1.0}, "k1": {"k1": 1.0}, "k2": {"k2": 1.0}, "k3": {"k3": 1.0},
    "k4": {"k4": 1.0}, "p1": {"p1": 1.0}, "p2": {"p2": 1.0},
}
_CANONICAL_ORDER = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "k3", "k4", "p1", "p2", "p3", "p4")


def covariance_to_canonical(names, matrix, legacy=False):
    """A Metashape ``<covariance>`` (``<params>`` names, N x N matrix) over canonical names.

    Every canonical parameter is linear in Metashape's (fx = f + b1, fy = f, the principal point
    shifted by a constant, p1/p2 swapped), so the covariance is J C J^T with J the 0/1 Jacobian.
    A canonical parameter is included when any Metashape parameter it depends on is; with ``f``
    but no ``b1`` (affinity not fitted) fx and fy come out perfectly correlated, as they are.
    ``legacy``: the names are the Agisoft Lens / PhotoScan <= 1.2 ones (fx, fy, skew, ...).
    Raises ValueError for an unknown name or a matrix of the wrong shape.
    """
    import numpy as np

    table = LEGACY_COVARIANCE_LINEAR if legacy else COVARIANCE_LINEAR
    names = list(names)
    C = np.asarray(matrix, dtype=float)
    if C.shape != (len(names), len(names)):
        raise ValueError(f"a covariance over {len(names)} parameters needs a {len(names)} x "
                         f"{len(names)} matrix, not {C.shape}")
    known = {m for deps in table.values() for m in deps}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown covariance parameter(s) {unknown} (known: {sorted(known)})")
    if len(set(names)) != len(names):
        raise ValueError(f"repeated covariance parameter in {names}")
    rows = [c for c in _CANONICAL_ORDER if c in table and any(m in names for m in table[c])]
    J = np.zeros((len(rows), len(names)))
    for i, c in enumerate(rows):
        for m, coef in table[c].items():
            if m in names:
                J[i, names.index(m)] = coef
    return tuple(rows), J @ C @ J.T


#: Metashape calibration parameter as a linear combination of canonical ones (the inverse of
#: COVARIANCE_LINEAR: f = fy, b1 = fx - fy, b2 = skew, P1 = p2, P2 = p1).
COVARIANCE_FROM_CANONICAL = {
    "f": {"fy": 1.0}, "cx": {"cx": 1.0}, "cy": {"cy": 1.0}, "b1": {"fx": 1.0, "fy": -1.0},
    "b2": {"skew": 1.0}, "k1": {"k1": 1.0}, "k2": {"k2": 1.0}, "k3": {"k3": 1.0},
    "k4": {"k4": 1.0}, "p1": {"p2": 1.0}, "p2": {"p1": 1.0}, "p3": {"p3": 1.0}, "p4": {"p4": 1.0},
}
#: Metashape's own parameter order (its <calibration> elements and <covariance> params).
METASHAPE_ORDER = ("f", "cx", "cy", "b1", "b2", "k1", "k2", "k3", "k4", "p1", "p2", "p3", "p4")


def canonical_covariance_to_metashape(names, matrix):
    """A covariance over canonical names as a Metashape ``<covariance>``: (params in Metashape's
    order, matrix), J C J^T with J the inverse of :func:`covariance_to_canonical`'s. A Metashape
    parameter is included when every canonical parameter it depends on is there and its variance
    is not zero (b1 = fx - fy has none when fx and fy are one fitted f)."""
    import numpy as np

    names = list(names)
    C = np.asarray(matrix, dtype=float)
    rows = [m for m in METASHAPE_ORDER if all(c in names for c in COVARIANCE_FROM_CANONICAL[m])]
    J = np.zeros((len(rows), len(names)))
    for i, m in enumerate(rows):
        for c, coef in COVARIANCE_FROM_CANONICAL[m].items():
            J[i, names.index(c)] = coef
    M = J @ C @ J.T
    scale = np.sqrt(np.abs(np.diag(M)).max()) if len(rows) else 0.0
    keep = [i for i in range(len(rows)) if M[i, i] > (1e-12 * scale) ** 2]
    return tuple(rows[i] for i in keep), M[np.ix_(keep, keep)]


# --- the probe ---------------------------------------------------------------------------------

def probe(head: bytes, path: str) -> int:
    """2 for a ``<calibration>`` with calibration elements, or a ``<document>``/``<chunk>`` with
    ``<sensors>``; 0 for other XML; the extension alone (1) when the head shows no tags."""
    tags = probing.start_tags(probing.text(head))
    if not tags:
        return name_score(path, EXTENSIONS)
    root = tags[0]
    if root == "calibration":
        inner = set(PARAMS) | set(LEGACY_PARAMS) | {"projection", "width", "height"}
        return 2 if any(t in inner for t in tags[1:]) else name_score(path, EXTENSIONS)
    if root in ("document", "chunk") and "sensors" in tags:
        return 2
    return 0


SPEC = FormatSpec(
    name="agisoft",
    description="Agisoft Metashape / PhotoScan calibration XML: a standalone <calibration> "
                "(read and written), the sensors of a cameras.xml or chunk doc.xml, or the legacy "
                "fx/fy layout (read)",
    extensions=EXTENSIONS,
    probe=probe, marks=(b"calibration", b"sensors"),
    models=MODELS,
    multi_camera=False,
)
