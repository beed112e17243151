"""The kernel's layouts (amb_plant.layout): every index constant names the row of its table at its place,
and the layouts are importable without numba."""

import subprocess
import sys

from amb_plant import layout as L


def check(table, constant_of):
    for i, (name, unit, meaning) in enumerate(table):
        assert getattr(L, constant_of(name)) == i, f"{constant_of(name)} is not row {i} ({name})"
        assert unit and meaning


def test_each_constant_indexes_its_own_row():
    check(L.PARAMETERS, lambda n: {"e": "ECC"}.get(n, n.upper()))
    check(L.STATE, lambda n: n.replace("_", "").upper())
    check(L.MONITOR, lambda n: "MON_" + n.upper())
    check(L.RECORD, lambda n: "R_" + n.replace("_", "").upper())
    assert (L.N_PARAMS, L.MON_SIZE, len(L.REC_COLUMNS)) == (len(L.PARAMETERS), len(L.MONITOR), len(L.RECORD))


def test_the_layouts_load_no_numba():
    code = "import sys, amb_plant.layout; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
