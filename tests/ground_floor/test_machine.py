"""What a run records of the machine: the BLAS that numpy and scipy load and the kernels it chose."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from fosc_mj import machine

_SCRIPT = "import json, numpy, scipy; from fosc_mj import machine; print(json.dumps(machine.fingerprint()))"


def _fingerprint_under(core: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    if core:
        env["OPENBLAS_CORETYPE"] = core
    done = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def test_the_fingerprint_names_the_kernels_openblas_chose_and_why():
    here, other = _fingerprint_under(None), _fingerprint_under("Sandybridge")
    assert here["blas_numpy"].startswith("OpenBLAS 0.") and "kernels: " in here["blas_numpy"]
    assert "kernels: Sandybridge" in other["blas_numpy"] and "kernels: Sandybridge" in other["blas_scipy"]
    assert other["environment"] == "OPENBLAS_CORETYPE=Sandybridge" and here["environment"] == "none"
    # the same machine and libraries: only the setting and the kernels it chose differ
    assert {k for k in here if here[k] != other[k]} <= {"blas_numpy", "blas_scipy", "environment"}
    assert here["cpu"] and len(here["cpu_flags_sha256"]) == 16


def test_versions_name_scipys_blas_only_where_the_process_loaded_scipy():
    script = "import json; from fosc_mj import machine; print(json.dumps(machine.versions()))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    versions = json.loads(done.stdout)
    assert versions["blas_scipy"] == "not loaded" and "kernels: " in versions["blas_numpy"]
    assert machine.versions(load=True)["blas_scipy"].startswith("OpenBLAS")
