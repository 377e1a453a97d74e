"""The spec cache (icpio/speccache.py): on a warm cache ``icpio formats``, the ``--model`` help
and choosing a writer from the output's name import no spec module and say exactly what the
specs say; editing a spec or a module it builds its facts from, adding or removing a plugin,
damaging the cache or making it unwritable never makes icpio report stale or wrong facts."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from icpio.plugins import registry

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures"

#: Runs icpio's command line, then reports on stderr which spec modules the run imported.
DRIVER = """\
import atexit, json, sys
def report():
    mods = sorted(m for m in sys.modules if m.startswith(("icpio.formats", "tmpfmt_")))
    sys.stderr.write("\\nMODULES " + json.dumps(mods) + "\\n")
atexit.register(report)
from icpio.cli import main
sys.argv[0] = "icpio"
sys.exit(main())
"""


class Run:
    """icpio in a subprocess with its own cache home and a folder of plugins on PYTHONPATH."""

    def __init__(self, tmp_path):
        self.home, self.site = tmp_path / "cache", tmp_path / "site"
        self.site.mkdir()
        self.driver = tmp_path / "drive.py"
        self.driver.write_text(DRIVER)

    def __call__(self, *args, no_cache=False, env_extra=None):
        env = dict(os.environ, XDG_CACHE_HOME=str(self.home), PYTHONPATH=str(self.site))
        env.pop("ICPIO_NO_CACHE", None)
        if no_cache:
            env["ICPIO_NO_CACHE"] = "1"
        env.update(env_extra or {})
        r = subprocess.run([sys.executable, str(self.driver), *args], capture_output=True,
                           text=True, timeout=120, env=env, cwd=self.site.parent)
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
        at = r.stderr.rindex("\nMODULES ")
        return r.stdout, json.loads(r.stderr[at + len("\nMODULES "):])

    def cache_files(self):
        return sorted((self.home / "icpio").glob("specs-*.txt"))


@pytest.fixture
def run(tmp_path):
    return Run(tmp_path)


def plugin(site, name, spec_source, files=None):
    """A third-party format ``name`` installed in ``site``: package ``tmpfmt_<name>`` with the
    spec module ``spec.py`` (and ``files``), registered in all three groups. Its reader and
    writer modules fail on import: a command that lists formats must not need them."""
    pkg = site / f"tmpfmt_{name}"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "spec.py").write_text(spec_source)
    (pkg / "plugin.py").write_text("raise RuntimeError('the reader and writer are not needed')\n")
    for fname, text in (files or {}).items():
        (pkg / fname).write_text(text)
    dist = site / f"tmpfmt_{name}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: tmpfmt-{name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[icpio.formats]\n{name} = tmpfmt_{name}.spec:SPEC\n\n"
        f"[icpio.readers]\n{name} = tmpfmt_{name}.plugin:Reader\n\n"
        f"[icpio.writers]\n{name} = tmpfmt_{name}.plugin:Writer\n")
    return pkg


def spec_source(description, models="{}", extra=""):
    return ("from icpio.plugins import FormatSpec\n"
            f"{extra}"
            "def probe(head, path):\n    return 3 if head.startswith(b'TMPFMT') else 0\n"
            f"SPEC = FormatSpec(name='tmp', description={description!r}, extensions=('.tmpf',),\n"
            f"                  probe=probe, models={models})\n")


def edit(path, text):
    """Rewrite a source file and move its modification time on, as an editor would (a file
    system's clock may not tick between two writes in one test)."""
    st = path.stat()
    path.write_text(text)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))


def writer_line(out, name):
    lines = out.splitlines()
    at = lines.index("writers:")
    return next(ln.split(None, 2) for ln in lines[at:] if ln.split()[:1] == [name])


# --- a warm cache imports no spec module and says the same ------------------------------------
def test_a_warm_formats_imports_no_spec_and_prints_what_the_specs_say(run):
    cold, cold_mods = run("formats")
    assert "icpio.formats.colmap" in cold_mods          # the check sees spec imports
    assert run.cache_files()
    warm, warm_mods = run("formats")
    assert warm_mods == []
    uncached, mods = run("formats", no_cache=True)
    assert "icpio.formats.colmap" in mods
    assert warm == uncached == cold
    # the spec's own words, typed from icpio/formats/colmap.py
    assert writer_line(warm, "colmap")[:2] == ["colmap", ".txt"]
    warm_json, warm_mods = run("formats", "--json")
    assert warm_mods == [] and warm_json == run("formats", "--json", no_cache=True)[0]
    assert json.loads(warm_json)["writers"]["matlab"]["models"].keys() >= {"2", "3", "6"}


def test_the_model_help_and_the_writer_choice_import_no_spec(run):
    run("formats")
    help_text, mods = run("convert", "--help")
    assert mods == []
    assert help_text == run("convert", "--help", no_cache=True)[0]
    assert "matlab: 2, 3, 6" in " ".join(help_text.split())
    code = ("import sys, json; from icpio import formatio; formatio.get_writer = str\n"
            "print(json.dumps([formatio._writer_by_extension(n) for n in "
            "('a/cameras.txt', 'b.YML', 'c.sfm')]))\n"
            "print(json.dumps([m for m in sys.modules if m.startswith('icpio.formats')]))")
    env = dict(os.environ, XDG_CACHE_HOME=str(run.home))
    env.pop("ICPIO_NO_CACHE", None)
    for expect_specs in (True, False):                    # cold, then warm
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, timeout=120, check=True).stdout.splitlines()
        assert json.loads(out[0]) == ["colmap", "opencv", "alicevision"]
        assert bool(json.loads(out[1])) == expect_specs, out[1]


def test_cached_specs_equal_the_loaded_ones_and_probe_alike(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("ICPIO_NO_CACHE", raising=False)
    try:
        registry.reset()
        loaded = dict(registry.specs)                      # cold: loaded, and cached
        registry.reset()
        cached = dict(registry.specs)                      # warm: built from the cache
        assert set(cached) == set(loaded) and len(cached) >= 21
        heads = [(p, p.read_bytes()[:65536]) for p in sorted(FIXTURES.rglob("*")) if p.is_file()]
        assert len(heads) > 40
        for name, spec in cached.items():
            real = loaded[name]
            if real.probe is not None:
                assert spec.probe is not real.probe, name   # really the cached one
            assert spec == real and real == spec and repr(spec) == repr(real), name
            for slot in type(real).__slots__:
                if slot != "probe":
                    assert getattr(spec, slot) == getattr(real, slot), (name, slot)
            assert [spec.sniff(p, h) for p, h in heads] == [real.sniff(p, h) for p, h in heads]
    finally:
        registry.reset()


# --- what changes the facts is seen ----------------------------------------------------------
def test_editing_the_spec_module_is_seen(run):
    pkg = plugin(run.site, "tmp", spec_source("first words", "{'m1': 'one'}"))
    out, mods = run("formats")
    assert "tmpfmt_tmp.spec" in mods and writer_line(out, "tmp")[2] == "first words"
    out, mods = run("formats")
    assert mods == [] and writer_line(out, "tmp")[2] == "first words"
    edit(pkg / "spec.py", spec_source("second words", "{'m1': 'one', 'm2': 'two'}"))
    out, mods = run("formats")
    assert "tmpfmt_tmp.spec" in mods
    assert writer_line(out, "tmp")[2] == "second words" and "models: m1, m2" in out
    assert run("formats")[0] == out == run("formats", no_cache=True)[0]


def test_editing_a_module_the_spec_builds_its_models_from_is_seen(run):
    pkg = plugin(run.site, "tmp", spec_source("tabled", "MODELS", extra="from .table import MODELS\n"),
                 {"table.py": "MODELS = {'alpha': 'a'}\n"})
    run("formats")
    out, mods = run("formats")
    assert mods == [] and "models: alpha" in out
    edit(pkg / "table.py", "MODELS = {'beta': 'b', 'gamma': 'c'}\n")
    out, mods = run("formats")
    assert "tmpfmt_tmp.table" in mods and "models: beta, gamma" in out
    assert "alpha" not in out


def test_a_module_imported_before_the_specs_were_loaded_is_watched_too(tmp_path, monkeypatch):
    """In a process that imported the table before the registry loaded the spec (a test, a
    library user), the spec's loading imports nothing new, yet the table is a source of it."""
    site = tmp_path / "site"
    site.mkdir()
    pkg = plugin(site, "pre", spec_source("pre", "MODELS", extra="from tmpfmt_pre.table import MODELS\n"),
                 {"table.py": "MODELS = {'alpha': 'a'}\n"})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("ICPIO_NO_CACHE", raising=False)

    def fresh_specs():
        for m in [m for m in sys.modules if m.startswith("tmpfmt_pre")]:
            del sys.modules[m]
        registry.reset()
        return registry.specs

    try:
        import tmpfmt_pre.table  # noqa: F401  (imported first, as the docstring says)
        registry.reset()
        assert dict(registry.specs["pre"].models) == {"alpha": "a"}     # cold: loaded, cached
        assert fresh_specs()["pre"].models == {"alpha": "a"}
        assert "tmpfmt_pre.spec" not in sys.modules                      # warm: from the cache
        edit(pkg / "table.py", "MODELS = {'beta': 'b'}\n")
        assert fresh_specs()["pre"].models == {"beta": "b"}
    finally:
        for m in [m for m in sys.modules if m.startswith("tmpfmt_pre")]:
            del sys.modules[m]
        registry.reset()


def test_adding_and_removing_a_plugin_is_seen(run):
    base, _ = run("formats")
    run("formats")
    plugin(run.site, "tmp", spec_source("added"))
    out, mods = run("formats")
    assert writer_line(out, "tmp")[2] == "added"
    assert run("formats")[1] == []
    for d in (run.site / "tmpfmt_tmp-0.1.dist-info").iterdir():
        d.unlink()
    (run.site / "tmpfmt_tmp-0.1.dist-info").rmdir()
    out, _ = run("formats")
    assert out == base and "added" not in out


def test_a_spec_that_is_not_plain_data_is_loaded_every_time(run):
    source = ("from icpio.plugins import FormatSpec\n"
              "class Mine(FormatSpec):\n"
              "    def sniff(self, path, head):\n        return 2\n"
              "SPEC = Mine(name='tmp', description='subclassed', extensions=('.tmpf',))\n")
    plugin(run.site, "tmp", source)
    (run.site / "tmpfmt_bad").mkdir()
    eps = run.site / "tmpfmt_tmp-0.1.dist-info" / "entry_points.txt"
    eps.write_text(eps.read_text().replace(
        "[icpio.formats]\n", "[icpio.formats]\nbad = tmpfmt_bad.nothing_here:SPEC\n"))
    for warm in (False, True, True):
        out, mods = run("formats")
        assert "tmpfmt_tmp.spec" in mods and writer_line(out, "tmp")[2] == "subclassed"
        # the others come from the cache once it is warm
        assert bool([m for m in mods if m.startswith("icpio.formats")]) is not warm
        assert "broken plugin icpio.formats:bad: ModuleNotFoundError" in out


# --- a damaged or unwritable cache only costs time -------------------------------------------
@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_a_damaged_cache_is_ignored_and_rewritten(run, damage):
    good, _ = run("formats")
    (path,) = run.cache_files()
    text = path.read_text(encoding="utf-8")
    cut = text.index("\nmodel\t", len(text) // 2)
    path.write_text({"truncated": text[:cut + 4], "garbage": text.replace("\nspec\t", "\nspec\tx\t"),
                     "empty": ""}[damage], encoding="utf-8")
    out, mods = run("formats")
    assert out == good and "icpio.formats.colmap" in mods
    assert path.read_text(encoding="utf-8") == text
    assert run("formats") == (good, [])


def test_an_unwritable_cache_costs_only_time(run, tmp_path):
    good = run("formats", no_cache=True)[0]
    blocker = tmp_path / "blocker"
    blocker.write_text("")                                 # a file where the folder must be
    assert run("formats", env_extra={"XDG_CACHE_HOME": str(blocker)})[0] == good
    run("formats")
    folder = run.home / "icpio"
    os.chmod(folder, 0o555)                               # read-only (root may write anyway)
    try:
        out, mods = run("formats")
        assert out == good and mods == []
    finally:
        os.chmod(folder, 0o755)


def test_the_cache_is_not_used_when_asked(run):
    run("formats", no_cache=True)
    assert not run.cache_files()


def test_the_spec_cache_shares_the_entry_point_cache_folder(run):
    run("formats")
    names = sorted(p.name.split("-")[0] for p in (run.home / "icpio").iterdir())
    assert names == ["entry", "specs"]
    (ep_file,) = (run.home / "icpio").glob("entry-points-*.txt")
    (spec_file,) = run.cache_files()
    assert ep_file.name[len("entry-points-"):] == spec_file.name[len("specs-"):]
    assert ep_file.read_text().split("\n")[1] == spec_file.read_text().split("\n")[1]
