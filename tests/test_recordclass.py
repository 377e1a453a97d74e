"""icpio.recordclass against the standard library's dataclasses, the behaviour it stands in for:
the same class declared both ways must construct, compare, print, copy, replace and pickle alike."""
import copy
import dataclasses
import pickle
from typing import ClassVar, Optional

import pytest

from icpio import recordclass as rc


class R(rc.Record):
    a: int
    b: Optional[str] = None
    c: list = rc.factory(list)
    KIND: ClassVar[str] = "r"


@dataclasses.dataclass
class D:
    a: int
    b: Optional[str] = None
    c: list = dataclasses.field(default_factory=list)
    KIND: ClassVar[str] = "r"


class F(rc.Record, frozen=True):
    x: int
    y: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "y", tuple(self.y))


@dataclasses.dataclass(frozen=True)
class DF:
    x: int
    y: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "y", tuple(self.y))


class Sub(R):
    d: float = 1.5


@dataclasses.dataclass
class DSub(D):
    d: float = 1.5


CALLS = [((1,), {}), ((1, "s"), {}), ((), {"a": 2, "c": [3]}), ((4,), {"b": "t"})]


@pytest.mark.parametrize("args,kwargs", CALLS)
def test_construction_and_repr_match_dataclasses(args, kwargs):
    r, d = R(*args, **kwargs), D(*args, **kwargs)
    assert vars(r) == vars(d)
    assert repr(r).replace("R(", "D(", 1) == repr(d).replace(f"{D.__qualname__}(", "D(", 1)
    assert rc.fields(R) == tuple(f.name for f in dataclasses.fields(D))
    assert rc.asdict(r) == dataclasses.asdict(d)


def test_the_same_bad_calls_fail():
    for args, kwargs in [((), {}), ((1, 2, 3, 4), {}), ((1,), {"a": 1}), ((1,), {"z": 1})]:
        with pytest.raises(TypeError):
            D(*args, **kwargs)
        with pytest.raises(TypeError):
            R(*args, **kwargs)


def test_default_factories_are_fresh_and_class_vars_are_not_fields():
    a, b = R(1), R(1)
    a.c.append(1)
    assert b.c == [] and "KIND" not in rc.fields(R) and R.KIND == "r"
    assert not hasattr(R, "c")                 # as dataclasses: a factory leaves no class attribute


def test_equality_and_hash_as_dataclasses():
    assert R(1, "x") == R(1, "x") and R(1, "x") != R(1, "y")
    assert (R(1) == D(1)) is False              # another class is never equal
    assert R.__hash__ is None and D.__hash__ is None
    assert hash(F(1, [2])) == hash(DF(1, [2])) == hash((1, (2,)))
    assert F(1, [2]).y == DF(1, [2]).y == (2,)


def test_frozen_fields_cannot_be_set_or_deleted():
    f = F(1)
    for act in (lambda o: setattr(o, "x", 2), lambda o: delattr(o, "x")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            act(DF(1))
        with pytest.raises(AttributeError):
            act(f)
    assert f.x == 1
    r = R(1)
    r.a = 5                                     # not frozen: plain attributes
    assert r.a == 5


def test_replace_runs_post_init_and_keeps_the_rest():
    f = rc.replace(F(1, (1,)), y=[7, 8])
    assert f == F(1, (7, 8)) and f.y == (7, 8)
    assert vars(rc.replace(R(1, "s", [1]), b="t")) == vars(dataclasses.replace(D(1, "s", [1]), b="t"))


def test_inheritance_appends_fields():
    assert rc.fields(Sub) == tuple(f.name for f in dataclasses.fields(DSub)) == ("a", "b", "c", "d")
    assert vars(Sub(1, d=2.0)) == vars(DSub(1, d=2.0))


def test_a_field_without_default_after_one_with_is_refused():
    with pytest.raises(TypeError):
        class Bad(rc.Record):
            a: int = 0
            b: int


def test_pickle_and_copy_round_trip():
    for obj in (R(1, "s", [1, 2]), F(3, (4,)), Sub(1)):
        for back in (pickle.loads(pickle.dumps(obj)), copy.copy(obj), copy.deepcopy(obj)):
            assert back == obj and type(back) is type(obj)


def test_asdict_recurses_and_copies():
    inner = R(1, c=[{"k": [1]}])
    outer = R(2, c=[inner])
    d = rc.asdict(outer)
    assert d == {"a": 2, "b": None, "c": [{"a": 1, "b": None, "c": [{"k": [1]}]}]}
    d["c"][0]["c"][0]["k"].append(2)
    assert inner.c == [{"k": [1]}]
