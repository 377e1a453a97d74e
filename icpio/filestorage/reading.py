"""Reading a cv::FileStorage file: the syntax by its first character, our parser for it, and
cv2.FileStorage as the last resort for a file that is plainly OpenCV's."""
from __future__ import annotations

import re

from icpio.errors import FormatError
from icpio.filestorage import nodes
from icpio.filestorage.nodes import Matrix, Skipped  # noqa: F401 (the tree's own types)
from icpio.probing import lazy_re


# The parser of each syntax, imported when a file of that syntax is read, and looked up here
# when parse runs (a test swaps _parse_cv2 to show that a refused file never reaches cv2).
def _parse_yaml(path, text):
    from icpio.filestorage.yaml_syntax import parse
    return parse(path, text)


def _parse_xml(path, data):
    from icpio.filestorage.xml_syntax import parse
    return parse(path, data)


def _parse_json(path, text):
    from icpio.filestorage.json_syntax import parse
    return parse(path, text)


def _parse_cv2(path, text):
    from icpio.filestorage.cv2_tree import parse
    return parse(path, text)


_Unreadable = nodes.Unreadable

# These three decide only whether a file our parsers refused goes to cv2: compiled when one is.
#: Tags our YAML parser reads and cv2 reads alike; a file with any other tag is never handed to
#: cv2, which would ignore the tag.
_CV2_TAG_OK = lazy_re(r"!!opencv-[\w-]+\Z")
#: cv2.FileStorage loops forever on some damaged base64 data: base64 is never handed to it.
_BASE64_MARK = lazy_re(r"!!binary|type_id\s*=\s*[\"']binary|\$base64\$")
_ANY_TAG = lazy_re(r"(?:^|(?<=[\s:\[{,\-]))!\S*", re.M)


def load(path, data):
    """(tree, parser name) of a file's bytes: :func:`decode` then :func:`parse`."""
    return parse(path, decode(path, data), data)


def decode(path, data):
    """The text of a file's bytes as :func:`icpio.files.read_text` gives it."""
    if b"\x00" in data:
        raise FormatError(path, None, "is binary (holds NUL bytes), not a text calibration")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def syntax_of(text):
    """"xml", "json" or "yaml", by the first character that is not a space."""
    s = text.lstrip()
    if s.startswith("<"):
        return "xml"
    if s.startswith("{"):
        return "json"
    return "yaml"


def parse(path, text, data=None):
    """(tree, parser name): the file as nested dicts / lists / numbers / strings / Matrix.

    YAML goes to PyYAML, XML to lxml, JSON to json (``data``, the file's bytes, lets lxml honour
    the XML encoding declaration). When one of them cannot read the syntax of a file that is
    plainly OpenCV's (cv2's ``\\'`` escape or JSON comments, ...), cv2.FileStorage is imported
    and tried as a last resort; a file refused for what it holds (a tag, an alias, a DTD, a key
    twice) or holding base64 data is never handed to cv2.
    """
    if not text.strip():
        raise FormatError(path, None, "is empty")
    syntax = syntax_of(text)
    try:
        if syntax == "xml":
            return _parse_xml(path, data if data is not None else text)
        if syntax == "json":
            return _parse_json(path, text)
        return _parse_yaml(path, text)
    except _Unreadable as exc:
        ours = FormatError(exc.path, exc.place, exc.reason)
        if not plainly_opencv(text, syntax):
            raise ours from None
        try:
            return _parse_cv2(path, text)
        except FormatError:
            raise ours from None


def plainly_opencv(text, syntax):
    """True when ``text`` is an OpenCV file by its own marks (the %YAML:1.0 header, an
    opencv-matrix, <opencv_storage>) and holds nothing cv2 would silently ignore or hang on."""
    if _BASE64_MARK.search(text):
        return False
    if syntax == "xml":
        from icpio.filestorage import xml_syntax

        return xml_syntax.xml_root(text) == "opencv_storage" and not xml_syntax.XML_DTD.search(
            text.encode("utf-8", "replace")) and "xmlns" not in text
    if syntax == "json":
        return re.search(r'"type_id"\s*:\s*"opencv-matrix"', text) is not None
    if not (re.match(r"\s*%YAML:", text) or "!!opencv-" in text):
        return False
    return all(_CV2_TAG_OK.match(t) for t in _ANY_TAG.findall(text))
