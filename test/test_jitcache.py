"""The numba cache is dropped when a compiled module's source changes (amb_plant.jitcache)."""

import os

from amb_plant import jitcache


def test_a_changed_source_drops_the_cached_machine_code(tmp_path, monkeypatch):
    root = tmp_path / "amb_plant"
    for name in jitcache.SOURCES:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("x = 1\n")
    cache = root / "bearings" / "__pycache__"
    cache.mkdir(parents=True)
    monkeypatch.setattr(jitcache, "ROOT", root)
    monkeypatch.setattr(jitcache, "STAMP", root / "__pycache__" / "numba_sources.fingerprint")
    assert jitcache.check()                                   # no fingerprint yet: start clean
    (cache / "rolling.friction-1.py311.nbi").write_text("")
    (cache / "rolling.friction-1.py311.1.nbc").write_text("")
    assert not jitcache.check() and len(list(cache.iterdir())) == 2        # nothing changed: kept
    contact = root / "contact.py"
    contact.write_text("x = 2\n")
    os.utime(contact, ns=(1, 10**9))
    assert jitcache.check() and list(cache.iterdir()) == []               # the contact law changed: dropped
    assert not jitcache.check()
