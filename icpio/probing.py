"""Cheap, linear looks at a file's first bytes, for format probes (``FormatSpec.probe``).

Probes run on every input before any reader is imported, on bytes nobody has checked: nothing
here imports more than the standard library, and nothing may take more than linear time (no
regular expression with unbounded quantifiers that can overlap).
"""
from __future__ import annotations

import re

class LazyPattern:
    """A regular expression compiled the first time it is used: for the patterns of a module
    that most runs import but few match against (a spec's probe, a parser's rare paths)."""

    __slots__ = ("pattern", "flags", "_compiled")

    def __init__(self, pattern, flags=0):
        self.pattern, self.flags, self._compiled = pattern, flags, None

    def __getattr__(self, name):                # match, search, fullmatch, finditer, sub, ...
        if self._compiled is None:
            self._compiled = re.compile(self.pattern, self.flags)
        return getattr(self._compiled, name)


def lazy_re(pattern, flags=0):
    """:class:`LazyPattern`: ``re.compile`` deferred to the first use."""
    return LazyPattern(pattern, flags)


#: How many leading bytes of a file the probes see.
SNIFF_BYTES = 64 * 1024


def text(head: bytes) -> str:
    """The head as text (UTF-8, undecodable bytes replaced, a byte-order mark dropped)."""
    return head.decode("utf-8", "replace").lstrip("\ufeff")


def xml_root(text):
    """The name of the root element of an XML text, or None when it cannot be seen: the first
    ``<name`` outside ``<?...?>``, ``<!--...-->`` and ``<!DOCTYPE...>``. Linear: a construct
    whose end is missing once is never searched for again."""
    pos, unclosed = 0, set()
    while True:
        pos = text.find("<", pos)
        if pos < 0:
            return None
        for opener, closer in _SKIPPED:
            if opener not in unclosed and text.startswith(opener, pos):
                end = text.find(closer, pos + len(opener))
                if end >= 0:
                    pos = end + len(closer)
                    break
                unclosed.add(opener)
        else:
            m = _ROOT_NAME.match(text, pos)
            if m:
                return m.group(1)
            pos += 1


def start_tags(text, limit=400):
    """The names of the first ``limit`` start tags of an XML text, in document order, or None
    when the text does not start with markup. Comments, processing instructions, DOCTYPE, CDATA
    and end tags are stepped over; a tag cut off by the end of the head is not counted. Linear:
    every search starts where the previous one ended."""
    if not text.lstrip().startswith("<"):
        return None
    tags, pos, n = [], 0, len(text)
    while len(tags) < limit:
        pos = text.find("<", pos)
        if pos < 0:
            break
        closer = next((c for o, c in _SKIPPED + _STEPPED if text.startswith(o, pos)), None)
        if closer is not None:
            end = text.find(closer, pos + 1)
            if end < 0:
                break
            pos = end + len(closer)
            continue
        m = _ROOT_NAME.match(text, pos)
        end = text.find(">", pos)
        if end < 0:
            break
        if m and m.end() <= end + 1:
            tags.append(m.group(1))
        pos = end + 1 if end >= 0 else n
    return tags or None


def has_json_key(head: bytes, key: bytes) -> bool:
    """True when ``"key"`` followed by optional blanks and ``:`` is in ``head`` (linear: a find
    per occurrence of the quoted key, then a bounded look at what follows)."""
    needle = b'"' + key + b'"'
    start = 0
    while True:
        i = head.find(needle, start)
        if i < 0:
            return False
        j = i + len(needle)
        while j < len(head) and head[j:j + 1] in (b" ", b"\t", b"\r", b"\n"):
            j += 1
        if head[j:j + 1] == b":":
            return True
        start = i + 1


def is_json(head: bytes) -> bool:
    """True when the head starts (after a byte-order mark and blanks) a JSON object or list."""
    h = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return h[:1] in (b"{", b"[")


def json_keys(head: bytes, *keys) -> bool:
    """True when the head is JSON naming every one of ``keys`` (a tuple among them: any one of
    its keys): what a JSON format's probe looks for."""
    return is_json(head) and all(
        any(has_json_key(head, k) for k in (g if isinstance(g, tuple) else (g,))) for g in keys)


_SKIPPED = (("<?", "?>"), ("<!--", "-->"), ("<!DOCTYPE", ">"))
_STEPPED = (("<![CDATA[", "]]>"), ("</", ">"), ("<!", ">"))
_ROOT_NAME = re.compile(r"<\s*([A-Za-z_][\w.:-]*)")
