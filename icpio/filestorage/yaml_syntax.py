"""cv::FileStorage YAML (``%YAML:1.0``, ``%YAML 1.2``) through PyYAML's event parser.

PyYAML scans and parses (libyaml's C parser when PyYAML has it, else its pure-Python one, which
is ~15 times slower); the tree is built here from the event stream, so nothing is built that is
refused, and a long list is counted, not kept (:data:`MAX_SEQ`): time and memory are linear in
the file, and a "[[[[..." bomb is refused at :data:`MAX_DEPTH` before the rest is scanned.

No implicit resolvers: every plain scalar is typed as cv::FileStorage types it
(:func:`opencv_number`; ``true`` / ``false`` are booleans, ``null`` and an empty value None,
anything else a string; so no YAML 1.1 timestamps, sexagesimal numbers, yes/no or merge keys).
Map keys are the strings as written. Tags: ``!!opencv-matrix`` (a matrix), other
``!!opencv-...`` (OpenCV's own types, read as plain maps or lists), YAML's
str/int/float/bool/null/seq/map (ignored, as cv2 ignores them); ``!!binary`` (OpenCV's base64
data, see :class:`~icpio.filestorage.binary.Binary`); any other tag (``!!python/...``) is
refused, as are aliases, an anchor given twice and a key given twice.
"""
from __future__ import annotations

from icpio.errors import FormatError
from icpio.filestorage.binary import Binary
from icpio.filestorage.nodes import MAX_DEPTH, MAX_SEQ, Skipped, Tagged, Unreadable, \
    opencv_number
from icpio.filestorage.tree import resolve
from icpio.safeload import pyyaml, shallow_loader, yaml_errors

_YAML_TAG = "tag:yaml.org,2002:"
#: Tags whose node is typed by its content (cv2 ignores YAML's own tags).
_TYPED = {_YAML_TAG + t for t in ("str", "int", "float", "bool", "null", "seq", "map")} | {"!"}


def parse(path, text):
    """(tree, "PyYAML"): the one YAML document of ``text`` (repeats of it allowed)."""
    yaml = pyyaml()

    # PyYAML knows no "%YAML:1.0" directive (nor YAML 1.2); blank it, keeping the line numbers.
    lines = text.split("\n")
    if lines[0].lstrip().startswith("%YAML"):
        lines[0] = ""
    parser = _parser("\n".join(lines))
    with yaml_errors(path):         # refusals; a syntax error is Unreadable (cv2 may read it)
        try:
            docs = [d for d in _Builder(path, parser, yaml).documents() if d is not None]
        except (yaml.scanner.ScannerError, yaml.parser.ParserError, yaml.reader.ReaderError) as exc:
            mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
            place = f"line {mark.line + 1}" if mark is not None else None
            what = getattr(exc, "problem", None) or getattr(exc, "context", None) or exc
            if "nesting depth" in str(what):    # libyaml's own bound (PyYAML >= 6.0.4's wheels)
                raise FormatError(path, place, f"nests maps or lists too deeply ({what})") from None
            raise Unreadable(path, place, f"is not YAML that PyYAML reads: {what}") from None
        finally:
            parser.dispose()
    return _one_document(path, docs), "PyYAML"


def _one_document(path, docs):
    # `rostopic echo` ends every message with "---": several documents, usually one message
    if not docs:
        raise FormatError(path, None, "is YAML with nothing in it")
    tree = docs[0]
    if any(d != tree for d in docs[1:]):
        raise FormatError(path, None, f"holds {len(docs)} different YAML documents (several "
                                      "messages?); keep the one to read")
    if not isinstance(tree, dict):
        raise FormatError(path, None, "is YAML but not a map of keys")
    return resolve(path, tree)


def _parser(text):
    """A PyYAML event parser over ``text``: libyaml's when PyYAML was built with it."""
    yaml = pyyaml()

    if getattr(yaml, "__with_libyaml__", False):
        return yaml.CSafeLoader(text)
    return shallow_loader(MAX_DEPTH)(text)     # its refusals are final, never handed to cv2


class _Builder:
    """The tree of each document, built from PyYAML events as the parser yields them."""

    def __init__(self, path, parser, yaml):
        self.path, self.parser, self.ev = path, parser, yaml.events
        self.depth, self.anchors = 0, set()

    def refuse(self, mark, reason):
        place = f"line {mark.line + 1}" if mark is not None else None
        raise FormatError(self.path, place, f"is not valid YAML: {reason}")

    def documents(self):
        get = self.parser.get_event
        get()                                               # StreamStartEvent
        while not self.parser.check_event(self.ev.StreamEndEvent):
            get()                                           # DocumentStartEvent
            self.anchors = set()
            yield self.node(get())
            get()                                           # DocumentEndEvent

    def node(self, event, keep=False):
        """The value of the node that starts with ``event`` (a list of it in full if ``keep``)."""
        ev = self.ev
        self.check_anchor(event)
        tag, line = event.tag, f"line {event.start_mark.line + 1}"
        role = _role(tag)
        if role is None:
            self.refuse(event.start_mark, f"the tag {tag!r} is not one OpenCV writes (refused: "
                                          "tags such as !!python/... run code in unsafe YAML "
                                          "loaders)")
        if isinstance(event, ev.ScalarEvent):
            if role == "matrix":
                self.refuse(event.start_mark, "expected a map, found a scalar")
            if role == "binary":
                return Binary(event.value, line)
            return _typed(event)
        kind = "sequence" if isinstance(event, ev.SequenceStartEvent) else "mapping"
        if role == "binary":
            self.refuse(event.start_mark, f"!!binary on a {kind}")
        if role == "matrix" and kind == "sequence":
            self.refuse(event.start_mark, "expected a map, found a sequence")
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.refuse(event.start_mark, f"nests lists or maps more than {MAX_DEPTH} deep")
        value = self.sequence(keep) if kind == "sequence" else self.mapping(role == "matrix")
        self.depth -= 1
        return Tagged(value, line) if role == "matrix" else value

    def check_anchor(self, event):
        if isinstance(event, self.ev.AliasEvent):
            # OpenCV and ROS never write anchors; refusing aliases also rules out "billion laughs"
            self.refuse(event.start_mark, "uses an alias (*name), which OpenCV and ROS files "
                                          "never do")
        if event.anchor is not None:
            if event.anchor in self.anchors:
                self.refuse(event.start_mark, f"found duplicate anchor {event.anchor!r}")
            self.anchors.add(event.anchor)

    def sequence(self, keep=False):
        """The items up to the end of the list; a list longer than MAX_SEQ is counted only
        (a plain untagged scalar past MAX_SEQ is not even typed: nothing reads it), unless
        ``keep`` (the data of what may be a matrix)."""
        items, n = [], 0
        get, end, scalar = self.parser.get_event, self.ev.SequenceEndEvent, self.ev.ScalarEvent
        while True:
            event = get()
            if isinstance(event, end):
                return items if n <= MAX_SEQ or keep else Skipped(n)
            n += 1
            if keep:
                items.append(self.node(event))
                continue
            if n > MAX_SEQ:
                items = []
                if type(event) is scalar and event.tag is None and event.anchor is None:
                    continue
            item = self.node(event)
            if n <= MAX_SEQ:
                items.append(item)

    def mapping(self, matrix=False):
        """The map up to its end. Its "data" is kept in full while it may be a matrix's (a
        tagged map, or one with rows, cols, dt and data, which cv2 reads as a matrix too)."""
        out = {}
        end = self.ev.MappingEndEvent
        while not self.parser.check_event(end):
            key_event = self.parser.get_event()
            self.check_anchor(key_event)
            if not isinstance(key_event, self.ev.ScalarEvent):
                self.refuse(key_event.start_mark, "a map key that is itself a map or list")
            key = key_event.value
            if key in out:
                self.refuse(key_event.start_mark, f"the key {key!r} appears twice in the same map")
            out[key] = self.node(self.parser.get_event(), keep=key == "data")
        self.parser.get_event()
        data = out.get("data")
        if isinstance(data, list) and len(data) > MAX_SEQ and not (
                matrix or {"rows", "cols", "dt"} <= set(out)):
            out["data"] = Skipped(len(data))
        return out


def _role(tag):
    """How a node with ``tag`` is read: "typed", "matrix", "binary", or None (refused)."""
    if tag is None or tag in _TYPED:
        return "typed"
    if tag == _YAML_TAG + "opencv-matrix":
        return "matrix"
    if tag.startswith(_YAML_TAG + "opencv-"):
        return "typed"
    if tag == _YAML_TAG + "binary":
        return "binary"
    return None


def _typed(event):
    """A scalar typed by its content, as cv::FileStorage types it (it ignores YAML's own
    ``!!str``, ``!!int`` ... tags as well): a quoted scalar is a string; a plain one a number
    (:func:`opencv_number`), true/false, None (null or nothing) or a string."""
    value = event.value
    if event.style not in (None, ""):          # libyaml says "" for plain, PyYAML None
        return value
    number = opencv_number(value)
    if number is not None:
        return number
    if value in ("true", "false"):
        return value == "true"
    if value in ("null", ""):
        return None
    return value
