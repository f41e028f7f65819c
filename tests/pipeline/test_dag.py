import textwrap

import pytest

from pipeline.dag import DagError, load_dag, parse_set

GOOD = """\
store: {root: arts}
stages:
  load:
    module: stages.load
    params: {source: bundled}
  other:
    module: stages.load
    inputs: [load]
profiles:
  p1: {load: {fps: 60.0}}
"""


def write(tmp_path, text):
    p = tmp_path / "dag.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_good_dag_resolves_profiles_and_sets(tmp_path):
    dag = load_dag(write(tmp_path, GOOD), profile="p1", overrides={"load": {"quat_tolerance": 0.01}})
    assert dag.order == ["load", "other"]
    assert dag.params["load"] == {"source": "bundled", "fps": 60.0, "quat_tolerance": 0.01}
    assert dag.downstream("load") == {"other"} and dag.upstream("other") == {"load"}
    assert dag.store_root == str((tmp_path / "arts").resolve())


def test_store_root_env_override(tmp_path, monkeypatch):
    monkeypatch.setenv("WEAVE_ARTIFACTS", "s3://bucket/weave")
    assert load_dag(write(tmp_path, GOOD)).store_root == "s3://bucket/weave"


def test_unknown_param_names_stage_key_and_line(tmp_path):
    bad = GOOD.replace("{source: bundled}", "\n      source: bundled\n      sorce: x")
    with pytest.raises(DagError) as e:
        load_dag(write(tmp_path, bad))
    msg = str(e.value)
    assert "stage 'load'" in msg and "unknown param 'sorce'" in msg and "dag.yaml:7" in msg


def test_bad_param_value(tmp_path):
    with pytest.raises(DagError, match="stage 'load': param 'fps'"):
        load_dag(write(tmp_path, GOOD), overrides={"load": {"fps": -1}})


def test_missing_input(tmp_path):
    with pytest.raises(DagError, match="stage 'other': input 'nope' is not a stage"):
        load_dag(write(tmp_path, GOOD.replace("inputs: [load]", "inputs: [nope]")))


def test_cycle(tmp_path):
    text = GOOD.replace("    params: {source: bundled}", "    inputs: [other]\n    params: {source: bundled}")
    with pytest.raises(DagError, match="cycle in inputs"):
        load_dag(write(tmp_path, text))


def test_unknown_stage_in_profile_and_set(tmp_path):
    with pytest.raises(DagError, match="profile 'p1': unknown stage 'ghost'"):
        load_dag(write(tmp_path, GOOD.replace("p1: {load:", "p1: {ghost:")))
    with pytest.raises(DagError, match="--set: unknown stage 'ghost'"):
        load_dag(write(tmp_path, GOOD), overrides={"ghost": {"a": 1}})
    with pytest.raises(DagError, match="unknown profile 'zzz'"):
        load_dag(write(tmp_path, GOOD), profile="zzz")


def test_unknown_top_level_key(tmp_path):
    with pytest.raises(DagError, match="stagez"):
        load_dag(write(tmp_path, GOOD.replace("stages:", "stagez:")))


def test_parse_set():
    assert parse_set(["a.b=3", "a.c=x", "d.e=[1, 2]"]) == {"a": {"b": 3, "c": "x"}, "d": {"e": [1, 2]}}
    with pytest.raises(DagError):
        parse_set(["novalue"])
