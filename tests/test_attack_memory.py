"""The memory goal of a run with the compiled engine (docs/performance.md, "Memory"): once the
kernels are loaded, the compiler's pages (``libllvmlite.so``) are given back, and the kernels
still compute what they did."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc, madvise")

PROBE = textwrap.dedent(
    """
    import json, numpy as np
    from hgcli import compiled
    from hgcli.core import fused

    def llvm_kib():
        total, current = 0, False
        for line in open("/proc/self/smaps"):
            head = line.split(maxsplit=1)[0]
            if not head.endswith(":"):
                current = "libllvmlite" in line
            elif head == "Rss:" and current:
                total += int(line.split()[1])
        return total

    k = compiled.kernels()
    after_load = llvm_kib()
    # the kernel once more after the release, against the plain Python kernel
    rng = np.random.default_rng(17)
    T = np.eye(4); T[:3, 3] = rng.normal(size=3)
    J = rng.normal(size=(6, 7)); Tt = np.eye(4); Tt[:3, 3] = [0.0, 0.0, 0.12]; Ts = np.eye(4)
    K1, K2 = np.empty(fused.K_J + 42), np.empty(fused.K_J + 42)
    k.snapshot_kernel(T, J, Tt, Ts, K1)
    fused.snapshot_kernel(T, J, Tt, Ts, K2)
    compiled._warm_up(k)
    print(json.dumps({"after_load_kib": after_load, "same": bool(np.array_equal(K1, K2))}))
    """
)


def test_the_compiler_pages_are_released_and_the_kernels_still_compute() -> None:
    import json

    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=600, check=True
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    # about 68 MB resident before the release (52 MB of code, 16 MB read-only data)
    assert r["after_load_kib"] < 16 * 1024
    assert r["same"]


def test_only_clean_read_only_mappings_are_dropped() -> None:
    from hgcli import compiled

    chosen = set(compiled._clean_readonly_mappings(".so"))  # every library's, this process
    assert chosen
    current = None
    with open("/proc/self/smaps", encoding="utf-8", errors="replace") as f:
        for line in f:
            head = line.split(maxsplit=1)[0]
            if not head.endswith(":"):
                fields = line.split()
                start, end = (int(x, 16) for x in fields[0].split("-"))
                current = (start, end, fields[1])
            elif current and (current[0], current[1]) in chosen:
                assert "w" not in current[2]
                # No copied-on-write page (Anonymous): what madvise drops is read again from
                # the file. Private_Dirty may be non-zero: the page cache's own dirty pages of a
                # library written moments ago (a fresh install), kept by the page cache.
                if head == "Anonymous:":
                    assert int(line.split()[1]) == 0, (current, line)


COLD = textwrap.dedent(
    """
    import json
    from hgcli import compiled

    compiled.kernels()
    status = dict(line.split(":", 1) for line in open("/proc/self/status"))
    print(json.dumps({"hwm_kib": int(status["VmHWM"].split()[0])}))
    """
)


@pytest.mark.slow
def test_an_empty_cache_is_filled_by_a_child_not_the_runs_process(tmp_path) -> None:  # noqa: ANN001
    import json
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", COLD], capture_output=True, text=True, timeout=1800, check=True,
        env=env,
    )  # fmt: skip
    hwm = json.loads(out.stdout.strip().splitlines()[-1])["hwm_kib"]
    # compiled here, the process peaked at about 230 MB (the compilation's heap); loaded, 125
    assert hwm < 180 * 1024
    data = list(tmp_path.rglob("*.nbc"))
    assert len(data) == 1  # the kernel for its signature, and no other specialisation
    again = subprocess.run(
        [sys.executable, "-c", COLD], capture_output=True, text=True, timeout=600, check=True,
        env=env,
    )  # fmt: skip
    assert json.loads(again.stdout.strip().splitlines()[-1])["hwm_kib"] < 180 * 1024
    assert list(tmp_path.rglob("*.nbc")) == data
