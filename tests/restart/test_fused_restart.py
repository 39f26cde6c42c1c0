"""A pipeline run wide enough for the fused forcing sweeps (160 x-cells,
kernels/ibm/pipeline.py) continues bit for bit after a stop in its release phase.
Marked slow (about 25 s); the default suite's restart tests run a narrower box, where
the sweeps go one after the other."""

from __future__ import annotations

import pytest

import saltation_cli.particles.ibm as ibm
from tests.restart import test_pipeline_restart as base

pytestmark = pytest.mark.slow

WIDE = base.CASE.replace(
    "lengths = [0.008, 0.005, 0.004]", "lengths = [0.020, 0.005, 0.004]"
).replace("count = 80", "count = 200")


def test_a_fused_run_stopped_in_the_release_continues_bit_for_bit(tmp_path, monkeypatch):
    assert WIDE != base.CASE
    calls = [0]
    fused = ibm._fused_forcing

    def counted(*args, **kwargs):
        calls[0] += 1
        return fused(*args, **kwargs)

    monkeypatch.setattr(ibm, "_fused_forcing", counted)
    generated = tmp_path / "wide.toml"
    generated.write_text(WIDE, encoding="utf-8")
    rc, run = base.new_run(generated, tmp_path / "ref")
    labels = []

    def progress(label, n, t, dt, cfl, t0, t1, extras=None):
        labels.append(label)

    reference = base.final_arrays(base.Pipeline(rc, run, 2, progress).run())
    assert calls[0] > 0  # the forcing took the fused sweeps
    bed = f'kind = "file"\npath = "{run.path / "particles" / "bed.h5"}"'
    from_file = tmp_path / "wide_file.toml"
    from_file.write_text(
        WIDE.replace('kind = "generator"\ncount = 200\ncrest_height = 0.0025', bed),
        encoding="utf-8",
    )
    steps = [k for k, label in enumerate(labels, start=1) if label == "5:release"]
    stopped = base.stopped_run(from_file, tmp_path / "stopped", steps[len(steps) // 2 + 1])
    arrays, _, _ = base.continued(stopped.path)
    base.assert_same_run(reference, run.path, arrays, stopped.path)
