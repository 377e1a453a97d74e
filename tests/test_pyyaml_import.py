"""icpio imports PyYAML with its non-printable class compiled from the complement
(icpio.safeload.pyyaml): the same set of characters, and nothing left behind in re's cache."""
import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

from icpio import safeload


def _pyyaml_source_pattern():
    """The pattern PyYAML's own reader.py compiles, read from its source (not imported)."""
    import importlib.util

    spec = importlib.util.find_spec("yaml.reader")
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "NON_PRINTABLE"
                                                 for t in node.targets)):
            return node.value.args[0].value
    return None


def test_the_complement_is_the_same_set_as_pyyaml_s_class():
    every = "".join(map(chr, range(0x110000)))
    theirs = re.compile(safeload.PYYAML_NON_PRINTABLE)
    ours = re.compile(safeload.NON_PRINTABLE)
    found = [m.start() for m in ours.finditer(every)]
    assert found == [m.start() for m in theirs.finditer(every)]
    # the YAML 1.1 printable set: TAB, LF, CR, 0x20-0x7E, NEL, 0xA0-0xD7FF, 0xE000-0xFFFD, >0xFFFF
    assert {0x00, 0x08, 0x0B, 0x1F, 0x7F, 0x84, 0x86, 0x9F, 0xD800, 0xDFFF, 0xFFFE, 0xFFFF} \
        <= set(found)
    assert not {0x09, 0x0A, 0x0D, 0x20, 0x7E, 0x85, 0xA0, 0xD7FF, 0xE000, 0xFFFD, 0x10000,
                0x10FFFF} & set(found)


def test_the_stand_in_applies_to_the_installed_pyyaml_and_leaves_nothing_behind():
    source = _pyyaml_source_pattern()
    if source != safeload.PYYAML_NON_PRINTABLE:
        pytest.skip("the installed PyYAML no longer compiles the class icpio stands in for "
                    f"({source!r}); the stand-in in icpio.safeload.pyyaml is stale, remove it")
    code = ("import re, sys\n"
            "from icpio import safeload\n"
            "if 'yaml' in sys.modules: print('preloaded'); raise SystemExit\n"
            "yaml = safeload.pyyaml()\n"
            "print(yaml.reader.Reader.NON_PRINTABLE.pattern == safeload.NON_PRINTABLE)\n"
            "key = (str, safeload.PYYAML_NON_PRINTABLE, 0)\n"
            "print(any(key in c for c in (getattr(re, '_cache', {}), getattr(re, '_cache2', {}))))\n"
            "print(re.compile(safeload.PYYAML_NON_PRINTABLE).pattern == "
            "safeload.PYYAML_NON_PRINTABLE)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    if out == ["preloaded"]:
        pytest.skip("something this interpreter runs at start-up imports PyYAML before icpio")
    assert out == ["True", "False", "True"]


def test_a_control_character_in_a_plain_yaml_file_is_still_refused(tmp_path):
    path = tmp_path / "camchain.yaml"
    with pytest.raises(safeload.FormatError, match="is not YAML text"):
        safeload.load_yaml(path, "cam0:\n  intrinsics: [1, 2, 3, 4]\x07\n")
