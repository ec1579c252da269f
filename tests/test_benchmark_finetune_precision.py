"""The precision benchmark reads the CPU's bfloat16 instructions from /proc/cpuinfo's flags."""

from pathlib import Path

from benchmarks.finetune_precision import cpu_bf16_flags


def test_bf16_flags_are_read_from_the_cpu_flags(tmp_path: Path) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor : 0\nflags : fpu avx2 avx512f avx512_bf16 amx_tile\n")
    assert cpu_bf16_flags(cpuinfo) == ["avx512_bf16"]
    cpuinfo.write_text("flags : fpu avx2 fma amx_bf16 avx512_bf16\n")
    assert cpu_bf16_flags(cpuinfo) == ["avx512_bf16", "amx_bf16"]


def test_a_cpu_without_them_or_without_cpuinfo_has_none(tmp_path: Path) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("flags : fpu avx avx2 fma avx512f\n")
    assert cpu_bf16_flags(cpuinfo) == []
    assert cpu_bf16_flags(tmp_path / "absent") == []
