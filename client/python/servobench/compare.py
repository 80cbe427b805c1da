"""Two runs side by side, B - A, as ``servobench results compare`` prints them.

:func:`compare_metrics` pairs the vehicles of two runs' metrics by name and
their mission segments by position, and returns plain data (JSON-ready)::

    {"a": {"job_id": ..., "scenario": ..., "seed": ...}, "b": {...},
     "vehicles": [
       {"name": "uav0",
        "status": {"a": "converged", "b": "crashed", "same": False},
        "reason": {"a": ..., "b": ..., "same": ...},
        "labels": {"controller": {"a": "ibvs_mpc", "b": "remote", "same": False},
                   "kind": ..., "command_level": ...},
        "metrics": {"max_tilt_deg": {"a": 4.1, "b": 9.0, "delta": 4.9}, ...},
        "solver":  {"solve_us.p50": {...}, "fallbacks": {...}, ...},
        "segments": [
          {"index": 0, "name": "hold", "name_b": "hold",
           "status": {"a": ..., "b": ..., "same": ...},
           "metrics": {"settle_time_s": {"a": ..., "b": ..., "delta": ...}, ...}}],
        "unpaired_segments": {"a": 0, "b": 0}}],
     "only_in_a": ["vehicle names"], "only_in_b": [...]}

``delta`` is b - a when both are numbers, else None (a metric that is null,
e.g. ``settle_time_s`` of a segment that never settled).
:func:`format_comparison` renders it as the CLI's table.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional

VEHICLE_METRICS = ("features_lost_steps", "max_tilt_deg", "commands_clipped")
VEHICLE_LABELS = ("controller", "kind", "command_level")
SOLVER_METRICS = ("count", "infeasible", "fallbacks", "iterations_mean", "solve_us.min", "solve_us.p50",
                  "solve_us.mean", "solve_us.p99", "solve_us.max")
SEGMENT_METRICS = ("duration_s", "settle_time_s", "steady_state_px", "feature_rms_px", "initial_feature_rms_px",
                   "final_feature_rms_px", "overshoot_m", "max_tilt_deg", "min_altitude_m", "max_speed_mps",
                   "constraint_violations", "features_lost_steps", "mixer_saturated_steps")


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _lookup(obj: Any, dotted: str) -> Any:
    for key in dotted.split("."):
        if not isinstance(obj, dict):
            return None
        obj = obj.get(key)
    return obj


def _pair(a: Any, b: Any) -> Dict[str, Any]:
    return {"a": a, "b": b, "delta": b - a if _is_number(a) and _is_number(b) else None}


def _same(a: Any, b: Any) -> Dict[str, Any]:
    return {"a": a, "b": b, "same": a == b}


def _vehicles(m: dict, which: str) -> List[dict]:
    if not isinstance(m, dict) or not isinstance(m.get("vehicles"), list):
        kind = "a Monte Carlo summary" if isinstance(m, dict) and "per_variant" in m else "not a run's metrics"
        raise ValueError(f"compare: {which} is {kind} (expected an object with a vehicles array)")
    return [v for v in m["vehicles"] if isinstance(v, dict)]


def compare_metrics(a: dict, b: dict, a_job_id: Optional[str] = None, b_job_id: Optional[str] = None) -> dict:
    """The comparison structure of the module docstring for two runs' metrics."""
    va, vb = _vehicles(a, "A"), _vehicles(b, "B")
    b_by_name = {v.get("name"): v for v in vb}
    a_names = {v.get("name") for v in va}
    out: Dict[str, Any] = {
        "a": {"job_id": a_job_id, "scenario": a.get("scenario"), "seed": a.get("seed")},
        "b": {"job_id": b_job_id, "scenario": b.get("scenario"), "seed": b.get("seed")},
        "vehicles": [],
        "only_in_a": [v.get("name") for v in va if v.get("name") not in b_by_name],
        "only_in_b": [v.get("name") for v in vb if v.get("name") not in a_names],
    }
    for x in va:
        y = b_by_name.get(x.get("name"))
        if y is None:
            continue
        sa = [s for s in x.get("segments") or [] if isinstance(s, dict)]
        sb = [s for s in y.get("segments") or [] if isinstance(s, dict)]
        n = min(len(sa), len(sb))
        out["vehicles"].append({
            "name": x.get("name"),
            "status": _same(x.get("status"), y.get("status")),
            "reason": _same(x.get("reason"), y.get("reason")),
            "labels": {k: _same(x.get(k), y.get(k)) for k in VEHICLE_LABELS},
            "metrics": {k: _pair(x.get(k), y.get(k)) for k in VEHICLE_METRICS},
            "solver": {k: _pair(_lookup(x.get("solver"), k), _lookup(y.get("solver"), k)) for k in SOLVER_METRICS},
            "segments": [{
                "index": i,
                "name": sa[i].get("name"),
                "name_b": sb[i].get("name"),
                "status": _same(sa[i].get("status"), sb[i].get("status")),
                "metrics": {k: _pair(sa[i].get(k), sb[i].get(k)) for k in SEGMENT_METRICS},
            } for i in range(n)],
            "unpaired_segments": {"a": len(sa) - n, "b": len(sb) - n},
        })
    return out


def _f(x: Any, spec: str) -> str:
    if not _is_number(x) or (isinstance(x, float) and not math.isfinite(x)):
        return "nan"
    if spec.endswith("d"):
        return format(int(x), spec) if float(x).is_integer() else format(x, "g")
    return format(x, spec)


def format_comparison(c: dict) -> str:
    """The table of ``servobench results compare`` for a :func:`compare_metrics` structure."""
    lines = [f"compare {c['a']['job_id'] or 'A'} (A, {c['a']['scenario']}) with "
             f"{c['b']['job_id'] or 'B'} (B, {c['b']['scenario']})",
             f"{'vehicle':<12} {'segment':<14} {'status A':<14} {'status B':<14} {'settle A':>10} {'settle B':>10} "
             f"{'steady A':>10} {'steady B':>10} {'tilt A':>10} {'tilt B':>10}"]
    for v in c["vehicles"]:
        for s in v["segments"]:
            m = s["metrics"]
            lines.append(
                f"{v['name']:<12} {s['name'] or '':<14} {s['status']['a'] or '':<14} {s['status']['b'] or '':<14} "
                f"{_f(m['settle_time_s']['a'], '10.2f'):>10} {_f(m['settle_time_s']['b'], '10.2f'):>10} "
                f"{_f(m['steady_state_px']['a'], '10.3g'):>10} {_f(m['steady_state_px']['b'], '10.3g'):>10} "
                f"{_f(m['max_tilt_deg']['a'], '10.2f'):>10} {_f(m['max_tilt_deg']['b'], '10.2f'):>10}")
        sv = v["solver"]
        lines.append(f"{v['name']:<12} solver p50 {_f(sv['solve_us.p50']['a'], '.2f')} -> "
                     f"{_f(sv['solve_us.p50']['b'], '.2f')} us, p99 {_f(sv['solve_us.p99']['a'], '.2f')} -> "
                     f"{_f(sv['solve_us.p99']['b'], '.2f')} us, fallbacks {_f(sv['fallbacks']['a'], 'd')} -> "
                     f"{_f(sv['fallbacks']['b'], 'd')}")
    for name in c["only_in_a"]:
        lines.append(f"{name:<12} only in A")
    for name in c["only_in_b"]:
        lines.append(f"{name:<12} only in B")
    return "\n".join(lines) + "\n"
