"""Property tests of the config loader (roughsense.config.from_dict / load_config; issue 14 items 6
and 7): any nested value under any key — numbers huge, tiny, non-finite, strings, lists, maps,
dates, booleans, nulls — either gives a valid Config or a ConfigError on one line that names the
key (``section.key``, or the section / file); YAML text cut, bit-flipped or generated at random
gives a Config or a ConfigError naming the file, never another exception."""

from __future__ import annotations

import dataclasses
import datetime
import math

import yaml
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.config import Config, describe, from_dict, load_config, to_dict
from roughsense.errors import ConfigError
from tests.property._settings import bounded
from tests.property.test_cloud_readers import mutated

DEFAULTS = to_dict(Config())
SECTIONS = sorted(DEFAULTS)
KEYS = [(s, k) for s in SECTIONS for k in sorted(DEFAULTS[s])]

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.sampled_from([10**400, -(10**400), 2**64, 2**32, 2**31 - 1, 0, 1, -1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-300, 1e300, 5e-324, -0.0, 1e-6, 1e6]),
    st.text(max_size=20),
    st.sampled_from(["", "nan", "1e6", "s", "g", "ros2", "m/s^2", "batched", "x" * 5000]),
    st.dates(),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


@st.composite
def near_default(draw, section: str, key: str):
    """A value like the default of ``section.key``: each element of a list edited, scaled, or the
    list shortened / lengthened; or any value at all."""
    d = DEFAULTS[section][key]
    if isinstance(d, list) and d and draw(st.booleans()):
        v = list(d)
        how = draw(st.sampled_from(["drop", "add", "edit"]))
        if how == "drop":
            v.pop(draw(st.integers(0, len(v) - 1)))
        elif how == "add":
            v.append(draw(values))
        else:
            v[draw(st.integers(0, len(v) - 1))] = draw(values)
        return v
    if isinstance(d, (int, float)) and not isinstance(d, bool) and draw(st.booleans()):
        return draw(st.sampled_from([0, -1, 1e308, 1e-308, 10**400, d * 1e6, d / 1e6, -d]))
    return draw(values)


def _named(msg: str, section: str, key: str) -> bool:
    return f"{section}.{key}" in msg or f"'{section}'" in msg or section in msg


@bounded(300)
@given(data=st.data())
def test_one_edited_key_gives_a_config_or_an_error_naming_it(data):
    section, key = data.draw(st.sampled_from(KEYS))
    v = data.draw(near_default(section, key))
    try:
        cfg = from_dict({section: {key: v}})
    except ConfigError as e:
        msg = str(e)
        assert "\n" not in msg and len(msg) < 2000, msg
        # a value checked against other keys (e.g. a window of too many cells) names one of them
        assert _named(msg, section, key) or any(f"{s}.{k}" in msg for s, k in KEYS), msg
        event("refused")
        return
    event("accepted")
    got = getattr(getattr(cfg, section), key)
    # what was accepted is what was asked for (ints given for floats are floats)
    if isinstance(v, float) and math.isnan(v):
        raise AssertionError(f"{section}.{key} accepted NaN")
    assert got == v or (isinstance(got, float) and got == float(v)) or list(got) == list(v)
    # and it survives a trip through its own YAML
    assert from_dict(yaml.safe_load(describe(cfg))) == cfg


@bounded(150)
@given(
    doc=st.dictionaries(
        st.one_of(st.sampled_from(SECTIONS), st.text(max_size=8)),
        st.one_of(
            st.dictionaries(st.sampled_from([k for _, k in KEYS]) | st.text(max_size=6), values, max_size=4),
            values,
        ),
        max_size=4,
    )
)
def test_any_document_gives_a_config_or_a_config_error(tmp_path_factory, doc):
    p = tmp_path_factory.mktemp("cfg") / "config.yaml"
    try:
        p.write_text(yaml.safe_dump(doc, allow_unicode=True))
    except (yaml.YAMLError, UnicodeEncodeError):
        return
    try:
        cfg = load_config(p)
    except ConfigError as e:
        msg = str(e)
        assert str(p) in msg and "\n" not in msg, msg
        event("refused")
        return
    assert isinstance(cfg, Config)
    for s in SECTIONS:
        for f in dataclasses.fields(getattr(cfg, s)):
            v = getattr(getattr(cfg, s), f.name)
            assert not (isinstance(v, float) and not math.isfinite(v)), (s, f.name, v)
            assert not isinstance(v, datetime.date), (s, f.name, v)


DEFAULT_YAML = describe(Config()).encode()


@bounded(150)
@given(data=st.data())
def test_mutated_config_files_give_a_config_or_an_error_naming_the_file(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("cfg") / "config.yaml"
    p.write_bytes(data.draw(mutated(DEFAULT_YAML)))
    try:
        cfg = load_config(p)
    except ConfigError as e:
        msg = str(e)
        assert str(p) in msg and "\n" not in msg and len(msg) < 2000, msg
        event("refused")
        return
    assert isinstance(cfg, Config)
