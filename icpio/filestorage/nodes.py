"""The values of a FileStorage tree that are not plain Python, and the scalar syntax all three
syntaxes share.

A tree is dicts (keys are the strings in the file), lists, int, float, str, bool (YAML / JSON
true, false), None, :class:`Matrix` (an opencv-matrix, or any map with rows, cols, dt and data,
which cv2 reads as a matrix too) and :class:`Skipped` (a list too long to be a parameter).
"""
from __future__ import annotations

import math
import re

import numpy as np

from icpio.errors import FormatError
from icpio.probing import lazy_re

#: cv::FileStorage JSON marks a string of base64 data with this prefix.
BASE64_PREFIX = "$base64$"

#: cv::FileStorage element types (persistence.cpp "ucwsifdh").
DT_TYPES = {"u": np.uint8, "c": np.int8, "w": np.uint16, "s": np.int16, "i": np.int32,
            "f": np.float32, "d": np.float64, "h": np.float16}
#: Sequences longer than this are not turned into Python lists (image points and the like;
#: no camera parameter is that long).
MAX_SEQ = 4096
#: Deeper nesting than this is refused (a calibration file nests three or four levels).
MAX_DEPTH = 100


class Matrix:
    """An ``opencv-matrix`` (or a ROS ``{rows, cols, data}`` map): values as a float64 array."""

    def __init__(self, values, key=None):
        self.values = np.asarray(values, dtype=float)
        self.key = key

    def __repr__(self):
        return f"Matrix({self.values.shape})"


class Skipped:
    """A long sequence left unconverted (its items are never kept: the YAML parser counts them
    as they stream by). Two of the same length are equal: nothing reads their items."""

    def __init__(self, length):
        self.length = length

    def __eq__(self, other):
        return isinstance(other, Skipped) and self.length == other.length

    def __hash__(self):
        return hash(self.length)

    def __repr__(self):
        return f"Skipped({self.length})"


class Unreadable(FormatError):
    """Our parser cannot read this syntax (a syntax error): not a refusal, so cv2.FileStorage
    may try it when the file is plainly OpenCV's."""


class Tagged:
    """A map tagged as an opencv-matrix (YAML ``!!opencv-matrix``, XML ``type_id``, JSON
    ``"type_id"``), with the place to name in errors."""

    def __init__(self, mapping, where=None):
        self.mapping = mapping
        self.where = where


#: The number syntax of cv::FileStorage (persistence_yml.cpp / _xml.cpp / _json.cpp parseValue):
#: strtoll with base 0 (0x.. hex, 0.. octal) when no "." or exponent follows the digits, strtod
#: otherwise, and .Inf / .Nan (any case, optional sign). Integers are int64, saturated.
_INT = re.compile(r"[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_REAL = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?|\.[0-9]+(?:[eE][-+]?[0-9]+)?"
                   r"|[0-9]+[eE][-+]?[0-9]+)")
_SPECIAL = lazy_re(r"([-+]?)\.(?:(inf)|nan)", re.I)     # rare: compiled when first needed
INT64_MIN, INT64_MAX = -2 ** 63, 2 ** 63 - 1


def opencv_number(token):
    """The int or float cv::FileStorage reads from a bare token, or None when it is no number."""
    if _INT.fullmatch(token):
        body = token.lstrip("+-")
        if body[:2] in ("0x", "0X"):
            value = int(body, 16)
        elif body[0] == "0":
            value = int(body, 8)
        else:
            value = int(body)
        value = -value if token.startswith("-") else value
        return min(max(value, INT64_MIN), INT64_MAX)
    if _REAL.fullmatch(token):
        return float(token)
    m = _SPECIAL.fullmatch(token)
    if m:
        if m.group(2) is None:
            return math.nan
        return -math.inf if m.group(1) == "-" else math.inf
    return None


def join(where, key):
    """The place of ``key`` inside the place ``where`` (``a.b[2].c``)."""
    return f"{where}.{key}" if where else str(key)


def no_duplicates(path, keys, where):
    seen = set()
    for k in keys:
        if k in seen:
            raise FormatError(path, join(where, k), "appears twice in the same map")
        seen.add(k)
