"""The real-time pipeline between ``dragons sim --serve`` and ``dragons host``, measured from
their timing logs (``--timing-log``: :class:`envs.sim_server.SimServer`'s ``S`` lines, one
per simulator frame, and :class:`host.rserver.Rserver`'s ``H`` lines, one per radio frame
the host sent).

:func:`analyse` joins the two by the radio frame's sequence number and returns, as
distributions (percentiles, ms):

* ``vision_rx_minus_capture``: the host's receive time of its newest vision packet minus
  that packet's ``t_capture`` (the host clock against SSL-Vision's stamps);
* ``vision_age_at_prediction``: the time the host's world is predicted to minus the newest
  capture in it (the env: 50 ms, its 45 ms latency and the frame phase);
* ``host_phase``: when the host sent a frame, after the simulator's last frame began (its
  radio drain), in ``[0, 1/60 s)``;
* ``frames_per_sim_frame``: how many of the host's frames the simulator drained in each of
  its frames (1 everywhere in the env: one command a frame; 0 keeps the command in force a
  second frame, 2 drops the older one);
* ``prediction_minus_applied``: the time the host predicted its world to, minus the
  simulated time from which the simulator applied that command (the env: 0; positive: the
  host looked ahead of when its command acts);
* ``command_age_wall``: wall time from the host sending a frame to the simulator taking it.

``python -m baselines.host_timing HOST_LOG SIM_LOG [--json PATH]`` prints them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

FRAME_DT = 1.0 / 60.0
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)


def _rows(path: str | Path, tag: str) -> np.ndarray:
    out = []
    for line in Path(path).read_text(encoding="ascii").splitlines():
        parts = line.split()
        if parts and parts[0] == tag:
            try:
                out.append([float(v) for v in parts[1:]])
            except ValueError:
                continue  # a line cut short by the process's end
    width = max((len(r) for r in out), default=0)
    return np.array([r for r in out if len(r) == width], dtype=np.float64).reshape(-1, width)


def distribution(values: np.ndarray, scale: float = 1000.0) -> dict:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)] * scale
    if v.size == 0:
        return {"n": 0}
    out = {"n": int(v.size), "mean": round(float(v.mean()), 3), "std": round(float(v.std()), 3)}
    out.update({f"p{p}": round(float(np.percentile(v, p)), 3) for p in PERCENTILES})
    return out


def analyse(host_log: str | Path, sim_log: str | Path, team: int = 0) -> dict:
    """The measures of the module docstring (``team``: 0 blue, 1 yellow: the host's)."""
    h = _rows(host_log, "H")  # seq, t_send, world_t, newest_t_capture, newest_t_rx, t_poll
    s = _rows(sim_log, "S")  # t_wall, t_sim, blue n, blue seq, yellow n, yellow seq, lag
    if h.size == 0 or s.size == 0:
        raise ValueError(f"no timing lines in {host_log} or {sim_log}")
    n_col, seq_col = (2, 3) if team == 0 else (4, 5)
    # the simulator's frames while the host was sending
    live = (s[:, 0] >= h[0, 1]) & (s[:, 0] <= h[-1, 1] + FRAME_DT)
    s_live = s[live]
    counts = s_live[:, n_col].astype(int)
    hist = {str(k): int((counts == k).sum()) for k in range(3)}
    hist["3+"] = int((counts >= 3).sum())
    # the host's phase against the simulator's frame starts
    drains = s[:, 0]
    idx = np.searchsorted(drains, h[:, 1], side="right") - 1
    ok = idx >= 0
    phase = h[ok, 1] - drains[idx[ok]]
    phase = phase[phase < 2 * FRAME_DT]  # a gap in the simulator's frames left out
    # the commands the simulator took, joined by sequence (sequences wrap at 65536)
    taken = s_live[s_live[:, seq_col] >= 0]
    by_seq: dict[int, list[int]] = {}
    for i, q in enumerate(h[:, 0].astype(int)):
        by_seq.setdefault(q, []).append(i)
    pred, age = [], []
    for t_wall, t_sim, q in zip(taken[:, 0], taken[:, 1], taken[:, seq_col].astype(int),
                                strict=True):  # fmt: skip
        cands = by_seq.get(q, [])
        if not cands:
            continue
        # one per 65536 frames (18 min); of several, the nearest in time
        i = min(cands, key=lambda j: abs(h[j, 1] - t_wall))
        pred.append(h[i, 2] - t_sim)
        age.append(t_wall - h[i, 1])
    sent_seqs = set(h[:, 0].astype(int).tolist())
    taken_seqs = set(taken[:, seq_col].astype(int).tolist())
    return {
        "host_frames": int(len(h)),
        "sim_frames_while_host_sent": int(len(s_live)),
        "host_frames_never_taken": len(sent_seqs - taken_seqs),
        "frames_per_sim_frame": hist,
        "vision_rx_minus_capture": distribution(h[:, 4] - h[:, 3]),
        "vision_age_at_prediction": distribution(h[:, 2] - h[:, 3]),
        "host_phase": distribution(phase),
        "prediction_minus_applied": distribution(np.array(pred)),
        "command_age_wall": distribution(np.array(age)),
        "sim_lag": distribution(s_live[:, 6]),
    }


def table(m: dict) -> str:
    """The distributions as a markdown table (ms)."""
    rows = ["| measure (ms) | n | mean | p1 | p5 | p50 | p95 | p99 |", "| --- |" + " --- |" * 7]
    for key in ("vision_rx_minus_capture", "vision_age_at_prediction", "host_phase",
                "prediction_minus_applied", "command_age_wall", "sim_lag"):  # fmt: skip
        d = m[key]
        if not d.get("n"):
            continue
        rows.append(f"| {key} | {d['n']} | {d['mean']} | {d['p1']} | {d['p5']} | {d['p50']} | "
                    f"{d['p95']} | {d['p99']} |")  # fmt: skip
    hist = m["frames_per_sim_frame"]
    rows.append("")
    rows.append("host frames drained per simulator frame: " +
                ", ".join(f"{k}: {v}" for k, v in hist.items()))  # fmt: skip
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    args = list(argv)
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    if len(args) != 2:
        print("usage: python -m baselines.host_timing HOST_LOG SIM_LOG [--json PATH]")
        return 2
    m = analyse(args[0], args[1])
    print(table(m))
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(m, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
