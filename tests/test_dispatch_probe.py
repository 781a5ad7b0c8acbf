"""scripts/dispatch_probe.py (`make portability`): a variant lowers one library's dispatch on top of the pinned one,
and a file written by only one of the two runs is a difference, not skipped."""
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("dispatch_probe", ROOT / "scripts" / "dispatch_probe.py")
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


def test_a_variant_adds_to_the_pinned_feature_lists_instead_of_replacing_them():
    pinned = {"OPENCV_CPU_DISABLE": "AVX512-SKX,AVX512-CLX", "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL",
              "OPENBLAS_CORETYPE": "Haswell", "HOME": "/h"}
    env = probe.variant_env(pinned, probe.VARIANTS["opencv_sse42"][1])
    assert env["OPENCV_CPU_DISABLE"].split(",") == ["AVX512-SKX", "AVX512-CLX", "AVX", "FP16", "AVX2"]
    env = probe.variant_env(pinned, probe.VARIANTS["numpy_v2"][1])
    assert env["NPY_DISABLE_CPU_FEATURES"].split() == ["X86_V4", "AVX512_ICL", "X86_V3", "AVX512_SPR"]
    # a scalar setting is replaced; the rest of the environment is kept; nothing pinned: the variant's value
    assert probe.variant_env(pinned, {"OPENBLAS_CORETYPE": "Sandybridge"})["OPENBLAS_CORETYPE"] == "Sandybridge"
    assert env["HOME"] == "/h" and pinned["OPENCV_CPU_DISABLE"] == "AVX512-SKX,AVX512-CLX"  # input not changed
    assert probe.variant_env({}, {"OPENCV_CPU_DISABLE": "AVX2"}) == {"OPENCV_CPU_DISABLE": "AVX2"}


def test_files_written_by_one_run_only_are_reported():
    plain = {"results/values/a.json": b"1", "results/tables/t.csv": b"x"}
    got = {"results/values/a.json": b"1", "results/figures/f.png": b"p"}
    assert probe.one_sided(plain, got) == [("results/tables/t.csv", "plain run only"),
                                           ("results/figures/f.png", "variant run only")]
    assert probe.one_sided(plain, dict(plain)) == []
