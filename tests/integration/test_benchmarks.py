"""Benchmarks that cannot rot: every script in benchmarks/ runs here at a tiny size
(``--smoke``), its numbers unchecked, its code exercised (docs/performance.md)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks"
#: script -> the arguments of its tiny run
SMOKE = {
    "bench_step.py": ["--smoke"],
    "bench_batch.py": ["--smoke"],
    "bench_work_precision.py": ["--smoke"],
    "bench_mpc.py": ["--smoke"],
    "bench_mpc_robust.py": ["--smoke"],
    "bench_mpc_c.py": ["--smoke"],
    "bench_lmi.py": ["--smoke"],
    "bench_cli_start.py": ["--smoke"],
    "bench_flight.py": ["--smoke"],
    "bench_sensors.py": ["--smoke"],
    "bench_falsify.py": ["--smoke"],
    "study_mpc_envelope_mc.py": ["--smoke"],
    "fuzz_entry_points.py": ["--smoke"],
}
#: modules of benchmarks/ that are not scripts, with what runs them
NOT_SCRIPTS = {"timing.py": "imported by the benchmarks above",
               "compare_summary.py": "tests/unit/test_compare_summary.py"}


def test_every_benchmark_script_has_a_smoke_run():
    scripts = {p.name for p in BENCH.glob("*.py")}
    assert scripts == set(SMOKE) | set(NOT_SCRIPTS), scripts ^ (set(SMOKE) | set(NOT_SCRIPTS))


@pytest.mark.parametrize("script", sorted(SMOKE))
def test_benchmark_runs_at_a_tiny_size(script, tmp_path):
    out = subprocess.run([sys.executable, str(BENCH / script), *SMOKE[script]],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0, f"{script}:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    assert out.stdout.strip(), f"{script} printed nothing"
