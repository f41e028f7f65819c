import math

import pytest

from pipeline.keys import canonical_json, content_key


def base(**kw):
    args = dict(stage="s", unit="u", code="c", params={"a": 1, "b": [1, 2]}, inputs={"up": {"x": "k1"}}, extra={})
    args.update(kw)
    return content_key(**args)


def test_canonical_json_is_order_independent():
    assert canonical_json({"b": 1, "a": {"d": 2, "c": 3}}) == canonical_json({"a": {"c": 3, "d": 2}, "b": 1})
    assert canonical_json({"a": 1}) == '{"a":1}'


def test_canonical_json_rejects_nan():
    with pytest.raises(ValueError):
        canonical_json({"a": math.nan})


@pytest.mark.parametrize(
    "change",
    [dict(stage="t"), dict(unit="v"), dict(code="d"), dict(params={"a": 2, "b": [1, 2]}),
     dict(inputs={"up": {"x": "k2"}}), dict(extra={"sha256": "f"})],
)
def test_every_component_changes_the_key(change):
    assert base(**change) != base()


def test_key_is_stable_and_hex():
    k = base()
    assert k == base(params={"b": [1, 2], "a": 1})
    assert len(k) == 64 and int(k, 16) >= 0
