"""The proof cache (modelctl.safety.proof_cache): keys that follow every input, entries read
back as written, a broken entry or an unwritable folder ignored; the enclosure and pruning
proofs the same with it as without."""

from __future__ import annotations

import numpy as np

from modelctl.kinematics.chain import Chain
from modelctl.safety import pruning
from modelctl.safety.enclosure import check_enclosure
from modelctl.safety.proof_cache import ENV, ProofCache, default_folder, digest


def test_keys_follow_every_input():
    a = np.arange(6.0).reshape(2, 3)
    assert digest(a, 0.1, "x") == digest(a.copy(), 0.1, "x")
    b = a.copy()
    b[1, 2] += 1e-15 * b[1, 2]
    for other in (digest(b, 0.1, "x"), digest(a.reshape(3, 2), 0.1, "x"),
                  digest(a.astype(np.float32), 0.1, "x"), digest(a, 0.1000001, "x"),
                  digest(a, 0.1, "y"), digest((a,), 0.1, "x")):
        assert other != digest(a, 0.1, "x")


def test_entries_round_trip_and_failures_are_ignored(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(tmp_path / "c"))
    assert default_folder() == tmp_path / "c"
    cache = ProofCache()
    assert cache.load("k", "1") is None
    cache.store("k", "1", {"a": [1, 2.5, None]})
    assert cache.load("k", "1") == {"a": [1, 2.5, None]} and (cache.hits, cache.stored) == (1, 1)
    (tmp_path / "c" / "k-2.json").write_text("{broken")
    assert cache.load("k", "2") is None
    (tmp_path / "file").write_text("")
    blocked = ProofCache(tmp_path / "file" / "below")       # a file where a folder should be
    blocked.store("k", "1", {"a": 1})
    assert blocked.stored == 0 and blocked.load("k", "1") is None


def test_proofs_with_the_cache_are_the_proofs_without(arm, spheres, tmp_path):
    cache = ProofCache(tmp_path)
    first = check_enclosure(arm, spheres, cache=cache)      # proven, and stored
    again = check_enclosure(arm, spheres, cache=cache)      # read back
    assert first == again and cache.hits == cache.stored == len(first)
    assert all(e.ok for e in again)
    full = spheres.unpruned()
    args = (Chain.from_model(arm), arm.lower, arm.upper, full.joints, full.local, full.pair_i,
            full.pair_j, full.pair_limit)
    want = pruning.far_pairs(*args)
    pruning._memo.clear()                   # in-process memo off: the disk entry answers
    pruning.far_pairs(*args, cache=cache)
    pruning._memo.clear()
    hits = cache.hits
    got = pruning.far_pairs(*args, cache=cache)
    assert cache.hits == hits + 1
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
