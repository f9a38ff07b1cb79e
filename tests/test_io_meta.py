"""JSON documents from untrusted files (robodyn.io.meta): a corpus of hostile and wrong input.

Every refusal must be one line naming the source and where (the key or dotted path), with a
fix, and echo at most 40 characters of what the file holds. Tp and T are in s.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from robodyn.errors import DataError, ModelFileError
from robodyn.io.meta import (
    clean_source,
    dumps_json,
    get,
    parse_json_object,
    quote,
    validate_dataset_meta,
    validate_model_meta,
)

EVIL = "EVIL" * 60
SOURCE = "log.npz"
WHERE = "key 'meta'"


def check_refusal(exc: Exception, *names: str, source: str = SOURCE, cls=DataError) -> str:
    msg = str(exc)
    assert type(exc) is cls, (type(exc), msg)
    assert "\n" not in msg and "\r" not in msg and "\u2028" not in msg, msg
    assert msg.startswith(f"{source}: "), msg
    assert "; fix: " in msg, msg
    assert "allow_pickle" not in msg, msg
    assert "EVIL" * 11 not in msg, msg
    for name in names:
        assert name in msg, (name, msg)
    return msg


# ---------------------------------------------------------------------- parse_json_object

HOSTILE_JSON = {
    "empty": ("", "not valid JSON"),
    "blank": ("   \n ", "not valid JSON"),
    "list": ("[1, 2]", "list, not an object"),
    "string": ('"x"', "string, not an object"),
    "null": ("null", "null, not an object"),
    "number": ("1", "integer, not an object"),
    "nan": ('{"Tp": NaN}', "NaN"),
    "infinity": ('{"Tp": Infinity}', "Infinity"),
    "minus-infinity": ('{"Tp": [1, -Infinity]}', "-Infinity"),
    "overflow": ('{"Tp": 1e999}', "overflows to infinity"),
    "overflow-negative": ('{"Tp": -2.5e400}', "overflows to infinity"),
    "million-digit-int": ('{"seed": ' + "7" * 10**6 + "}", "1000000 digits"),
    "long-int": ('{"seed": -' + "1" * 65 + "}", "65 digits"),
    "million-digit-float": ('{"Tp": 0.' + "1" * 10**6 + "}", "characters"),
    "deep-lists": ("[" * 10**5 + "]" * 10**5, "nested"),
    "deep-objects": ('{"a":' * 10**5 + "1" + "}" * 10**5, "nested"),
    "deep-but-parsable": ('{"a":' * 40 + "1" + "}" * 40, "more than 32 levels"),
    "duplicate-key": ('{"Tp": 0.01, "Tp": 1000}', "'Tp' twice"),
    "duplicate-evil-key": ('{"' + EVIL + '": 1, "' + EVIL + '": 2}', "twice"),
    "lone-surrogate": ('{"robot": {"name": "\\ud800"}}', "surrogate"),
    "control-char": ('{"a": "x\x00y"}', "not valid JSON"),
    "single-quotes": ("{'a': 1}", "not valid JSON"),
    "comment": ('{"a": 1 // no comments\n}', "not valid JSON"),
    "trailing-comma": ('{"a": 1,}', "not valid JSON"),
    "truncated": ('{"a": [1, 2', "not valid JSON"),
    "extra-data": ("{} {}", "Extra data"),
    "unterminated-evil": ('{"a": "' + EVIL, "not valid JSON"),
    "evil-bare-word": ("{" + EVIL + "}", "not valid JSON"),
    "too-large": ("{}" + " " * (1 << 20), "more than the limit of 1048576 bytes"),
    "bom-text": ("\ufeff{}", "not valid JSON"),
    "bytes-not-utf8": (b'{"a": "\xff\xfe"}', "not UTF-8"),
    "bytes-bom": (b"\xef\xbb\xbf{}", "not valid JSON"),
    "bytes-too-large": (b"{}" + b" " * (1 << 20), "more than the limit"),
    "not-text": (12345, "not JSON text"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_JSON))
def test_hostile_json_is_refused_in_one_line(case):
    text, words = HOSTILE_JSON[case]
    # the refusals take milliseconds; the bound catches a parse whose cost grows faster than
    # linearly on the 10⁵–10⁶-character cases. CPU time of this process, not the wall clock:
    # other jobs on a busy machine do not count, and 1 s leaves a margin of 100 or more.
    start = time.process_time()
    with pytest.raises(DataError) as info:
        parse_json_object(text, source=SOURCE, where=WHERE)
    assert time.process_time() - start < 1.0
    assert words in check_refusal(info.value, WHERE)


def test_error_class_where_and_limits_are_the_callers():
    with pytest.raises(ModelFileError) as info:
        parse_json_object("[", source="m.npz", where="key 'meta'", error=ModelFileError)
    check_refusal(info.value, "key 'meta'", source="m.npz", cls=ModelFileError)
    with pytest.raises(DataError) as info:
        parse_json_object('{"a": "' + "x" * 200 + '"}', source="log.csv",
                          where="line 1 '# meta:'", max_bytes=100)
    check_refusal(info.value, "line 1 '# meta:'", source="log.csv")
    with pytest.raises(DataError, match="more than 2 levels"):
        parse_json_object('{"a": {"b": {}}}', source=SOURCE, where=WHERE, max_depth=2)
    assert parse_json_object('{"a": {"b": 1}}', source=SOURCE, where=WHERE, max_depth=2)


def test_odd_source_names_stay_on_one_line():
    with pytest.raises(DataError) as info:
        parse_json_object("[", source="bad\nname.npz", where=WHERE)
    assert str(info.value).startswith("bad\\nname.npz: ") and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        '{"robot": {"name": "puma560"}, "Tp": 0.01, "seed": 12345678901234567890123456789012345678}',
        '{"a": [1, 2.5, -3e-5, true, false, null, "s", {"b": []}]}',
        '{"name": "Łódź \\u00e9 \\ud83e\\udd16"}',
        "{}",
    ],
)
def test_good_json_round_trips(text):
    for value in (text, text.encode("utf-8"), bytearray(text.encode("utf-8"))):
        assert parse_json_object(value, source=SOURCE, where=WHERE) == json.loads(text)


def test_numbers_keep_their_types():
    doc = parse_json_object('{"i": 3, "f": 3.0, "e": 1e-300}', source=SOURCE, where=WHERE)
    assert type(doc["i"]) is int and type(doc["f"]) is float and doc["e"] == 1e-300


# ------------------------------------------------------------------- dataset meta

GOOD_DATASET_META = {
    "robodyn_version": "0.1.0",
    "robot": {"name": "puma560", "gravity": 9.81},
    "controller": {"kind": "sliding_mode", "lam": [1.0, 2.0]},
    "trajectory": {"kind": "cosine", "q_min": [0.0]},
    "Tp": 0.01,
    "T": 10,
    "substeps": 10,
    "measurement": None,
    "source": "simulation",
    "preset": "paper-train",
    "controller_name": "smc",
    "seed": None,
    "episodes": [0, 500, 1000],
    "unknown": {"anything": [1, "x"]},
}


def test_good_dataset_meta_is_returned_unchanged():
    meta = json.loads(json.dumps(GOOD_DATASET_META))
    assert validate_dataset_meta(meta, SOURCE) is meta
    assert meta == json.loads(json.dumps(GOOD_DATASET_META))
    assert validate_dataset_meta({}, SOURCE) == {}


def test_robot_controller_and_trajectory_may_be_plain_names():
    meta = {"robot": "puma560", "controller": "smc", "trajectory": "paper-train"}
    assert validate_dataset_meta(meta, SOURCE) is meta
    with pytest.raises(DataError) as info:
        validate_dataset_meta({"robot": ["puma560"]}, SOURCE)
    assert 'or to a name (string)' in check_refusal(info.value, "meta.robot")


BAD_DATASET_META = [
    ("robot", 3, "meta.robot must be an object, got the integer 3"),
    ("robot", True, "meta.robot must be an object, got true"),
    ("robot", [1], "meta.robot must be an object, got a list"),
    ("robot", {"name": 5}, "meta.robot.name must be a string, got the integer 5"),
    ("robot", {"name": ["x"]}, "meta.robot.name must be a string"),
    ("controller", 1.5, "meta.controller must be an object"),
    ("controller", {"kind": 1}, "meta.controller.kind must be a string"),
    ("trajectory", [1, 2], "meta.trajectory must be an object"),
    ("trajectory", {"kind": {}}, "meta.trajectory.kind must be a string"),
    ("Tp", "nan", "meta.Tp must be a number > 0, got the string 'nan'"),
    ("Tp", "0.01", "got the string '0.01'"),
    ("Tp", "inf", "got the string 'inf'"),
    ("Tp", 0, "meta.Tp is 0, not > 0"),
    ("Tp", -0.01, "not > 0"),
    ("Tp", True, "meta.Tp must be a number > 0, got true"),
    ("Tp", [0.01], "got a list"),
    ("Tp", {"v": 1}, "got an object"),
    ("Tp", math.nan, "not a finite number"),
    ("Tp", math.inf, "not a finite number"),
    ("Tp", EVIL, "got the string 'EVILEVIL"),
    ("T", "10", "meta.T must be a number > 0"),
    ("T", -5.0, "meta.T is -5.0, not > 0"),
    ("seed", 1.5, "meta.seed must be an integer ≥ 0, got the number 1.5"),
    ("seed", 1.0, "got the number 1.0"),
    ("seed", True, "meta.seed must be an integer ≥ 0, got true"),
    ("seed", "1", "got the string '1'"),
    ("seed", -1, "less than the minimum 0"),
    ("seed", [1], "meta.seed must be an integer ≥ 0, got a list"),
    ("substeps", 0, "meta.substeps is 0, less than the minimum 1"),
    ("measurement", "none", "meta.measurement must be an object"),
    ("source", 1, "meta.source must be a string"),
    ("preset", ["paper-train"], "meta.preset must be a string"),
    ("controller_name", False, "meta.controller_name must be a string, got false"),
    ("robodyn_version", 0.1, "meta.robodyn_version must be a string, got the number 0.1"),
    ("episodes", [0, 5, 3], "not strictly increasing at [2] (5 then 3)"),
    ("episodes", [0, 0], "not strictly increasing"),
    ("episodes", [0, 1.5], "meta.episodes[1] must be an integer, got the number 1.5"),
    ("episodes", [True, 3], "meta.episodes[0] must be an integer, got true"),
    ("episodes", [-1, 2], "meta.episodes[0] is -1, less than the minimum 0"),
    ("episodes", "0,5", "meta.episodes must be a list of integers"),
    ("episodes", 0, "meta.episodes must be a list of integers"),
    ("episodes", ["nan"], "got the string 'nan'"),
]


@pytest.mark.parametrize("key, value, words", BAD_DATASET_META,
                         ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(BAD_DATASET_META)])
def test_dataset_meta_wrong_type_at_each_known_key(key, value, words):
    meta = {**GOOD_DATASET_META, key: value}
    with pytest.raises(DataError) as info:
        validate_dataset_meta(meta, SOURCE)
    msg = check_refusal(info.value, f"meta.{key}")
    assert words in msg


@pytest.mark.parametrize("meta", [[], "x", None, 3, [{"Tp": 1}]])
def test_dataset_meta_must_be_an_object(meta):
    with pytest.raises(DataError) as info:
        validate_dataset_meta(meta, SOURCE)
    check_refusal(info.value, "meta")


def test_parse_then_validate_end_to_end():
    text = '{"Tp": "nan", "robot": {"name": "puma560"}}'
    with pytest.raises(DataError) as info:
        validate_dataset_meta(parse_json_object(text, source=SOURCE, where=WHERE), SOURCE)
    check_refusal(info.value, "meta.Tp", "'nan'")


# --------------------------------------------------------------------- model meta

GOOD_MODEL_META = {
    "format_version": 2,
    "kind": "niim",
    "n": 6,
    "Tp": 0.01,
    "params": {"hidden": [10], "epochs": 1000},
    "state": {"scaling": {"q": [1.0] * 6}},
    "robodyn_version": "0.1.0",
}


def test_good_model_meta():
    meta = dict(GOOD_MODEL_META)
    assert validate_model_meta(meta, "m.npz", format_versions={2}, kinds={"niim", "iim"}) is meta
    del meta["robodyn_version"]
    assert validate_model_meta(meta, "m.npz") is meta


BAD_MODEL_META = [
    ("format_version", "2", "meta.format_version must be an integer ≥ 1, got the string '2'"),
    ("format_version", 2.0, "got the number 2.0"),
    ("format_version", True, "got true"),
    ("format_version", 0, "less than the minimum 1"),
    ("format_version", None, "meta.format_version is null"),
    ("kind", 3, "meta.kind must be a string"),
    ("kind", ["niim"], "meta.kind must be a string"),
    ("n", 0, "meta.n is 0, less than the minimum 1"),
    ("n", 65, "meta.n is 65, more than the maximum 64"),
    ("n", 2.0, "meta.n must be an integer in 1..64, got the number 2.0"),
    ("n", True, "got true"),
    ("n", "6", "got the string '6'"),
    ("n", 10**100, "more than the maximum 64"),
    ("Tp", 0, "meta.Tp is 0, not > 0"),
    ("Tp", -0.01, "not > 0"),
    ("Tp", "0.01", "meta.Tp must be a number > 0"),
    ("Tp", "nan", "got the string 'nan'"),
    ("Tp", True, "got true"),
    ("Tp", math.nan, "not a finite number"),
    ("params", [], "meta.params must be an object, got a list"),
    ("params", "x", "meta.params must be an object"),
    ("state", None, "meta.state is null"),
    ("state", 1, "meta.state must be an object"),
    ("robodyn_version", 1, "meta.robodyn_version must be a string"),
]


@pytest.mark.parametrize("key, value, words", BAD_MODEL_META,
                         ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(BAD_MODEL_META)])
def test_model_meta_wrong_type_at_each_key(key, value, words):
    meta = {**GOOD_MODEL_META, key: value}
    with pytest.raises(ModelFileError) as info:
        validate_model_meta(meta, "m.npz")
    msg = check_refusal(info.value, f"meta.{key}", source="m.npz", cls=ModelFileError)
    assert words in msg and "retrain" in msg


@pytest.mark.parametrize("key", ["format_version", "kind", "n", "Tp", "params", "state"])
def test_model_meta_missing_key_lists_what_was_found(key):
    meta = {k: v for k, v in GOOD_MODEL_META.items() if k != key}
    with pytest.raises(ModelFileError) as info:
        validate_model_meta(meta, "m.npz")
    msg = check_refusal(info.value, f"meta.{key}", source="m.npz", cls=ModelFileError)
    assert "is missing (found: " in msg


def test_model_meta_versions_kinds_and_non_objects():
    with pytest.raises(ModelFileError) as info:
        validate_model_meta({**GOOD_MODEL_META, "format_version": 3}, "m.npz", format_versions={1, 2})
    assert "version 3 is not supported (this robodyn reads 1, 2)" in check_refusal(
        info.value, source="m.npz", cls=ModelFileError)
    with pytest.raises(ModelFileError) as info:
        validate_model_meta({**GOOD_MODEL_META, "kind": EVIL}, "m.npz", kinds=["niim", "iim"])
    assert "not one of 'niim', 'iim'" in check_refusal(info.value, "meta.kind", source="m.npz",
                                                       cls=ModelFileError)
    for meta in ([], "x", None):
        with pytest.raises(ModelFileError):
            validate_model_meta(meta, "m.npz")


# ---------------------------------------------------------------------------- get


def test_get_reads_typed_values_and_defaults():
    meta = {"robot": {"name": "planar2"}, "Tp": 1, "q0": [0, 1.5], "a.b": {"c": 2}, "x": None}
    assert get(meta, "robot.name", str, source=SOURCE) == "planar2"
    tp = get(meta, "Tp", float, source=SOURCE, positive=True)
    assert tp == 1.0 and type(tp) is float
    assert get(meta, "q0", "number-list", source=SOURCE, length=2) == [0.0, 1.5]
    assert get(meta, ("a.b", "c"), int, source=SOURCE) == 2
    assert get(meta, "missing.deeper", int, source=SOURCE, default=7) == 7
    assert get(meta, "x", float, source=SOURCE, default=0.5) == 0.5  # null is absent
    assert get(meta, "robot.name", str, source=SOURCE, choices=["planar2"]) == "planar2"


@pytest.mark.parametrize(
    "meta, path, kind, kwargs, words",
    [
        ({"robot": [1]}, "robot.name", str, {}, "meta.robot must be an object holding 'name', got a list"),
        ({"robot": "x"}, "robot.name", str, {}, "meta.robot must be an object holding 'name'"),
        ({"flag": 1}, "flag", bool, {}, "meta.flag must be true or false, got the integer 1"),
        ({"flag": "true"}, "flag", bool, {}, "got the string 'true'"),
        ({"n": True}, "n", int, {}, "meta.n must be an integer, got true"),
        ({"x": "1e3"}, "x", float, {}, "meta.x must be a number, got the string '1e3'"),
        ({"x": 2.0}, "x", float, {"maximum": 1.0}, "more than the maximum 1.0"),
        ({"x": 10**400}, "x", float, {}, "too large for a float"),
        ({"q0": [0, "nan"]}, "q0", "number-list", {}, "meta.q0[1] must be a number"),
        ({"q0": [0, math.inf]}, "q0", "number-list", {}, "meta.q0[1] is inf, not a finite number"),
        ({"q0": [0, 1]}, "q0", "number-list", {"length": 3}, "has 2 entries, expected 3"),
        ({"q0": [0, True]}, "q0", "number-list", {}, "got true"),
        ({"k": "iim"}, "k", str, {"choices": ["niim"]}, "is 'iim', not one of 'niim'"),
        ({"d": []}, "d", dict, {}, "meta.d must be an object, got a list"),
        ({"l": {}}, "l", list, {}, "meta.l must be a list, got an object"),
        ({EVIL: 1}, "x", int, {"required": True}, "meta.x is missing (found: 'EVILEVIL"),
        ({"x": 1}, "x.y", int, {}, "meta.x must be an object holding 'y', got the integer 1"),
        ({"odd key": 1}, ("odd key",), str, {}, "meta['odd key'] must be a string"),
        ({"x": EVIL}, "x", int, {}, "got the string 'EVILEVIL"),
    ],
)
def test_get_refusals(meta, path, kind, kwargs, words):
    with pytest.raises(DataError) as info:
        get(meta, path, kind, source=SOURCE, **kwargs)
    assert words in check_refusal(info.value)


def test_get_error_class_root_and_fix():
    with pytest.raises(ModelFileError) as info:
        get({}, "params.hidden", list, source="m.npz", error=ModelFileError, root="meta",
            required=True, fix="retrain the model")
    msg = check_refusal(info.value, "meta.params", source="m.npz", cls=ModelFileError)
    assert msg.endswith("fix: retrain the model")
    with pytest.raises(DataError, match="traj.period must be a number > 0"):
        get({"period": "2"}, "period", float, source="t.json", root="traj", positive=True)


def test_get_unknown_kind_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown kind") as info:
        get({}, "x", complex, source=SOURCE)
    assert not isinstance(info.value, DataError)


# ------------------------------------------------------------------- output and text


def test_dumps_json_writes_non_finite_as_null():
    obj = {
        "a": float("nan"), "b": [1.0, float("inf"), -float("inf")],
        "c": np.array([[1.0, np.nan], [np.inf, 2.0]]), "d": np.float32("nan"),
        "e": np.int64(3), "f": (np.float64(1.5), None, True), "g": {"h": np.array(np.nan)},
        np.str_("k"): np.bool_(True),
    }
    text = dumps_json(obj, sort_keys=True)
    assert json.loads(text) == {
        "a": None, "b": [1.0, None, None], "c": [[1.0, None], [None, 2.0]], "d": None,
        "e": 3, "f": [1.5, None, True], "g": {"h": None}, "k": True,
    }
    assert parse_json_object(text, source=SOURCE, where=WHERE)  # standard JSON, strictly
    assert "NaN" not in text and "Infinity" not in text
    assert dumps_json({"a": 1}, indent=2) == '{\n  "a": 1\n}'


def test_dumps_json_refuses_allow_nan_and_unknown_types():
    with pytest.raises(ValueError, match="allow_nan"):
        dumps_json({"a": 1.0}, allow_nan=True)
    with pytest.raises(TypeError):
        dumps_json({"a": 1j})


@pytest.mark.parametrize(
    "value, shown",
    [
        ("abc", "'abc'"),
        ("a\nb", "'a\\nb'"),
        ("x" * 50, "'" + "x" * 40 + "…'"),
        ("\u2028\u202e", "'\\u2028\\u202e'"),
        (b"\x00\xff", "b'\\x00\\xff'"),
        (12, "'12'"),
    ],
)
def test_quote_escapes_and_cuts(value, shown):
    assert quote(value) == shown


def test_quote_of_a_huge_int_and_clean_source():
    assert "too long" in quote(10**5000)
    assert clean_source("data/log.npz") == "data/log.npz"
    assert clean_source("a\rb") == "a\\rb"
