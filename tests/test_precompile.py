"""tisim.precompile: kernels compiled in child processes land in the offline cache, once."""

import pytest

from tisim.precompile import KernelKey, precompile, precompiled


def test_key_text_round_trips_and_bad_keys_are_refused():
    for key in (KernelKey("advance", 12, 3, "f64"), KernelKey("stiffness_bound", None, 0, "f32")):
        assert KernelKey.parse(key.text()) == key
    with pytest.raises(ValueError, match="expected advance"):
        KernelKey.parse("advanse:0:3:f64")


def test_precompile_fills_the_cache_and_then_is_a_no_op(tmp_path, monkeypatch):
    """One kernel into an empty cache folder: its file appears (written by the child at its exit),
    with the marker; the same call again does nothing; another key compiles again."""
    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path))
    key = KernelKey("stiffness_bound", None, 0, "f64")  # the smallest kernel (~0.3 s to compile)
    assert not precompiled([key]) and precompile([key], jobs=2) and precompiled([key])
    assert len(list(tmp_path.glob("*.tic"))) == 1 and len(list(tmp_path.glob("tisim-precompiled-*"))) == 1
    assert not precompile([key])
    assert precompile([key, KernelKey("stiffness_bound", None, 2, "f64")])
    assert len(list(tmp_path.glob("*.tic"))) == 2
