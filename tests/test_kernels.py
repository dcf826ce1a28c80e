"""configs.kernels: a compiled kernel is used only if it was built from the C file now in the tree; a stale
build is refused with a warning that says how to rebuild, and the Python path runs."""
from __future__ import annotations

import hashlib
import sys
import warnings
from pathlib import Path

import pytest

from configs import kernels


@pytest.fixture
def fake_tree(tmp_path, monkeypatch):
    """A tree with a C file and a 'built' module (a .py standing in for the .so) beside it."""
    monkeypatch.setattr(kernels, "ROOT", tmp_path)
    # this process's record of its real kernels stays as it was (the benchmarks in this session report it)
    monkeypatch.setattr(kernels, "_STATUS", dict(kernels._STATUS))
    monkeypatch.setattr(kernels, "_DISABLE_ENV", dict(kernels._DISABLE_ENV))
    monkeypatch.syspath_prepend(str(tmp_path))
    src = tmp_path / "fake_kernel.c"
    src.write_text("int answer(void) { return 42; }\n")

    def build(digest: str, name: str) -> None:
        (tmp_path / f"{name}.py").write_text(f"SOURCE_SHA256 = {digest!r}\n")
        sys.modules.pop(name, None)

    yield src, build
    for name in ("fk_fresh", "fk_stale", "fk_old"):
        sys.modules.pop(name, None)


def test_a_fresh_build_is_used_and_a_stale_one_refused(fake_tree):
    src, build = fake_tree
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    build(digest, "fk_fresh")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning for a fresh build
        assert kernels.load_kernel("fk_fresh", "fake_kernel.c") is not None
    build("0" * 64, "fk_stale")
    with pytest.warns(RuntimeWarning, match=r"fk_stale was built from another version of fake_kernel.c.*"
                                            r"build_ext --inplace"):
        assert kernels.load_kernel("fk_stale", "fake_kernel.c") is None
    build("none", "fk_old")  # a build from before the hash was compiled in
    with pytest.warns(RuntimeWarning, match="refused"):
        assert kernels.load_kernel("fk_old", "fake_kernel.c") is None
    report = kernels.kernel_report()
    assert report["fk_fresh"] == "c" and report["fk_stale"] == "stale" and report["fk_old"] == "stale"


def test_absent_unshipped_and_disabled(fake_tree, monkeypatch):
    _, build = fake_tree
    assert kernels.load_kernel("fk_never_built", "fake_kernel.c") is None
    assert kernels.kernel_report()["fk_never_built"] == "absent"
    build("whatever", "fk_fresh")
    assert kernels.load_kernel("fk_fresh", "not_shipped.c") is not None  # an installed wheel has no C file
    assert kernels.kernel_report()["fk_fresh"] == "c, source not shipped"
    build(hashlib.sha256((kernels.ROOT / "fake_kernel.c").read_bytes()).hexdigest(), "fk_fresh")
    kernels.load_kernel("fk_fresh", "fake_kernel.c", "FK_NO_KERNEL")
    monkeypatch.setenv("FK_NO_KERNEL", "1")
    assert kernels.kernel_report()["fk_fresh"] == "disabled by FK_NO_KERNEL"
    monkeypatch.setenv("FK_NO_KERNEL", "0")
    assert kernels.kernel_report()["fk_fresh"] == "c"


@pytest.mark.parametrize(("module", "source"), [("autopilot.control._care", "autopilot/control/_care.c"),
                                                ("sitl.vehicle._sixdof", "sitl/vehicle/_sixdof.c")])
def test_the_trees_kernels_carry_their_sources_hash(module, source):
    import importlib

    try:
        mod = importlib.import_module(module)
    except ImportError:
        pytest.skip(f"{module} is not built (no C compiler): the Python path runs")
    root = Path(__file__).resolve().parents[1]
    assert mod.SOURCE_SHA256 == kernels.source_sha256(root / source)
