"""benchmarks/soak.py at a tiny size: both phases run and print parseable resident-memory lines."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STEP_LINE = re.compile(r"soak (envs|train): (\d+) env steps, RSS (\d+\.\d) MB")
SUMMARY_LINE = re.compile(
    r"soak (envs|train): RSS (\d+\.\d) MB at (\d+) env steps \(first tenth\), (\d+\.\d) MB at (\d+): "
    r"growth ([+-]\d+\.\d\d) % \(limit 5 %\) (PASS|FAIL)"
)


@pytest.mark.slow  # a training run and an env run in a fresh process: about 30 s
def test_soak_prints_rss_every_thousand_env_steps_of_both_phases(nbv_dataset):
    args = [sys.executable, str(ROOT / "benchmarks" / "soak.py"), "--dataset", str(nbv_dataset), "--num-envs", "4"]
    args += ["--env-steps", "2000", "--train-steps", "2048"]
    result = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert result.returncode == 0, result.stderr[-4000:]
    steps = [(m[1], int(m[2]), float(m[3])) for m in STEP_LINE.finditer(result.stdout)]
    # Phase 1: 4 envs, 4 env steps a step: a line at 1000 and 2000. Training: 8 envs, a line at 1000 and 2000.
    assert [(phase, n) for phase, n, _ in steps] == [("envs", 1000), ("envs", 2000), ("train", 1000), ("train", 2000)]
    assert all(rss > 0 for *_, rss in steps)
    summaries = [m.groups() for m in SUMMARY_LINE.finditer(result.stdout)]
    assert [s[0] for s in summaries] == ["envs", "train"]
    for phase, tenth_mb, tenth_at, last_mb, last_at, growth, verdict in summaries:
        rss = {n: mb for p, n, mb in steps if p == phase}
        # the first sample at or after a tenth of the phase (here the first one), and the last
        assert (float(tenth_mb), float(last_mb)) == (rss[int(tenth_at)], rss[int(last_at)]) and int(last_at) == 2000
        expected = 100 * (float(last_mb) - float(tenth_mb)) / float(tenth_mb)
        assert abs(float(growth) - expected) < 0.02  # the printed MB are rounded
        assert verdict == ("PASS" if float(growth) < 5.0 else "FAIL")
    assert result.stdout.rstrip().splitlines()[-1] in ("soak: PASS", "soak: FAIL")
