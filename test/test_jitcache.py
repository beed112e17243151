"""The numba cache is dropped when a compiled module's source changes (amb_plant.kernel.jitcache)."""

import os

from amb_plant.kernel import jitcache


def test_a_changed_source_drops_the_cached_machine_code(tmp_path, monkeypatch):
    root = tmp_path / "amb_plant"
    for name in jitcache.SOURCES:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("x = 1\n")
    cache = root / "model" / "bearings" / "__pycache__"
    cache.mkdir(parents=True)
    monkeypatch.setattr(jitcache, "ROOT", root)
    monkeypatch.setattr(jitcache, "STAMP", root / "__pycache__" / "numba_sources.fingerprint")
    assert jitcache.check()                                   # no fingerprint yet: start clean
    (cache / "rolling.friction-1.py311.nbi").write_text("")
    (cache / "rolling.friction-1.py311.1.nbc").write_text("")
    assert not jitcache.check() and len(list(cache.iterdir())) == 2        # nothing changed: kept
    contact = root / "model" / "contact.py"
    contact.write_text("x = 2\n")
    os.utime(contact, ns=(1, 10**9))
    assert jitcache.check() and list(cache.iterdir()) == []               # the contact law changed: dropped
    assert not jitcache.check()


def test_every_compiled_function_the_kernel_can_reach_is_fingerprinted():
    # a compiled function whose file is not in SOURCES would be loaded stale after an edit of that file
    import importlib
    import pkgutil
    from pathlib import Path

    from numba.core.registry import CPUDispatcher

    import amb_plant
    import amb_plant.kernel.tick  # noqa: F401  (loads the compiled modules)

    seen = set()
    for info in pkgutil.walk_packages(amb_plant.__path__, "amb_plant."):
        if ".nodes" in info.name or info.name.endswith(".__main__"):    # __main__ runs the command
            continue
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher):
                path = Path(value.py_func.__code__.co_filename).resolve()
                seen.add(path)
    fingerprinted = {(jitcache.ROOT / name).resolve() for name in jitcache.SOURCES}
    assert seen and seen <= fingerprinted, sorted(map(str, seen - fingerprinted))
    assert (jitcache.ROOT / "kernel" / "substeps.py").resolve() in seen
