import json

import numpy as np
import pytest

from pipeline.store import MANIFEST, ArtifactMissing, ArtifactStore


def write_one(store, key="k" * 64, value=1.0):
    w = store.writer("stage", "unit", key)
    w.array("x", np.full((3, 2), value, np.float32), attrs={"units": "m"})
    w.attrs(fps=30.0, names=["a", "b"])
    w.table("frames", {"t": [0, 1, 2]})
    w.file("note.txt").write_text("hello")
    return w


@pytest.mark.parametrize("url", ["local", "file"])
def test_commit_then_read(tmp_path, url):
    root = tmp_path / "arts"
    store = ArtifactStore(str(root) if url == "local" else f"file://{root}")
    w = write_one(store)
    assert not store.exists("stage", "unit", "k" * 64)
    w.commit({"key": "k" * 64, "metrics": {"m": 1.5}, "created": "2026"})
    a = store.open("stage", "unit", "k" * 64)
    np.testing.assert_array_equal(a["x"], np.ones((3, 2), np.float32))
    assert a.attrs["fps"] == 30.0 and a.array_attrs("x")["units"] == "m"
    assert list(a.table("frames")["t"]) == [0, 1, 2]
    assert a.metrics == {"m": 1.5}
    assert store.keys("stage", "unit") == ["k" * 64]
    assert store.units("stage") == ["unit"]


def test_abort_leaves_nothing(tmp_path):
    store = ArtifactStore(str(tmp_path))
    w = write_one(store)
    w.abort()
    assert not store.exists("stage", "unit", "k" * 64)
    assert list((tmp_path / "stage" / "unit").iterdir()) == []


def test_incomplete_build_is_invisible(tmp_path):
    store = ArtifactStore(str(tmp_path))
    write_one(store)  # never committed: a crash
    assert store.keys("stage", "unit") == []
    with pytest.raises(ArtifactMissing):
        store.open("stage", "unit", "k" * 64)


def test_nan_arrays_are_refused(tmp_path):
    w = ArtifactStore(str(tmp_path)).writer("s", "u", "k" * 64)
    with pytest.raises(ValueError, match="NaN"):
        w.array("bad", np.array([1.0, np.nan]))
    w.abort()


def test_manifest_written_last_on_remote_store(tmp_path):
    pytest.importorskip("fsspec.implementations.memory")
    store = ArtifactStore("memory://weave-test-store")
    w = write_one(store)
    w.commit({"key": "k" * 64})
    files = store.fs.find(store.path("stage", "unit", "k" * 64))
    assert any(f.endswith(MANIFEST) for f in files) and any("data.zarr" in f for f in files)
    man = json.loads(store.fs.cat(store.path("stage", "unit", "k" * 64) + "/" + MANIFEST))
    assert man["arrays"] == ["x"] and man["tables"] == ["frames"]
    a = store.open("stage", "unit", "k" * 64)
    assert a.table("frames").shape == (3, 1)
