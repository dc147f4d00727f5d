"""``dragons bench --only host``: one whole host frame for six robots of ours against six,
our free kick with the exported policy and normal play, closed-loop against the simulator
over loopback, and normal play with ``dragons view`` and a page attached, paired frame by
frame with the frames without it. A few dozen frames; the figures are only checked to be
positive finite numbers whose split adds up to about the whole (no timing assertions)."""

from __future__ import annotations

import json
import math
import tempfile

import pytest

from baselines import bench
from baselines.cli import main

SPLIT = {
    "freekick": ("tracker", "soccer", "policy", "encode"),
    "normal": ("tracker", "soccer", "encode"),
}


@pytest.fixture
def quick(monkeypatch, tmp_path):
    """A few dozen frames a strategy; the policy's export under ``tmp_path``."""
    monkeypatch.setattr(bench, "HOST_FRAMES", 24)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def test_host_section_through_the_cli(quick, tmp_path, capsys) -> None:
    out = tmp_path / "b.json"
    assert main(["bench", "--only", "host", "--repeats", "1", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    for case, parts in SPLIT.items():
        key = f"host_{case}"
        whole = [f"{key}_{s}_ms" for s in ("median", "p99", "mean")]
        split = [f"{key}_{p}_ms" for p in parts]
        for k in whole + split:
            assert k in printed, k
            assert math.isfinite(data[k]) and data[k] > 0, k
        assert data[f"{key}_median_ms"] <= data[f"{key}_p99_ms"]
        total = sum(data[k] for k in split)
        assert total <= data[f"{key}_mean_ms"] * 1.5 + 0.5, (case, total)
        assert data[f"{key}_mean_ms"] <= total * 1.5 + 0.5, (case, total)
        assert data["_targets"][f"{key}_median_ms"] == 2.0
    assert "host_normal_policy_ms" not in data
    by_key = {r["key"]: r for r in data["_rows"]}
    note = by_key["host_freekick_median_ms"]["note"]
    assert "FREE_KICK_OURS" in note and "6 blue robots" in note and "onnx, 1 thread" in note
    assert "NORMAL_PLAY" in by_key["host_normal_median_ms"]["note"]
    assert "24 frames" in note
    view = ("median", "p99", "off_median", "off_p99")  # the view attached, paired without
    for k in [f"host_view_{v}_ms" for v in view] + ["host_view_ratio", "host_view_publish_us",
                                                     "host_view_publish_median_us"]:  # fmt: skip
        assert k in printed and math.isfinite(data[k]) and data[k] > 0, k
    assert data["host_view_ratio"] == pytest.approx(
        data["host_view_median_ms"] / data["host_view_off_median_ms"]
    )
    view_note = by_key["host_view_median_ms"]["note"]
    assert "12 frames publishing" in view_note and "a page attached" in view_note
    assert " 0 datagrams sent" not in view_note
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith("dragons_bench_host_")]
    assert left == []  # the export folder is removed
