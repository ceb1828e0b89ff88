"""A Markdown report of an evaluation run: the DTLD paper's tables and geolevel's breakdowns.

Examples
--------
>>> print(markdown_report({"instances": [], "metrics": {}}, "d", "test").splitlines()[0])
# geolevel evaluation: d [test]
"""

from __future__ import annotations

import numpy as np

from .evaluation import scored_records


def _num(value, fmt: str = ".2f") -> str:
    """``value`` formatted, or "n/a" where there is none (a median over no estimate is NaN)."""
    return "n/a" if value is None or not np.isfinite(value) else format(value, fmt)


def _skipped_lines(skipped) -> list:
    """The report's line on instances without liquid ground truth, if any (nothing is skipped silently)."""
    if not skipped or not skipped.get("n"):
        return []
    first = ", ".join("/".join(str(v) for v in k) for k in skipped.get("first", []))
    return [f"{skipped['n']} instances have no liquid ground truth (no entry in scene_gt_liquid.json) and are not "
            f"scored; the first: {first}.", ""]


def _hidden_count(m) -> str:
    n = (m.get("not_visible") or {}).get("n", 0)
    return f", {n} more with a hidden interface" if n else ""


def _not_visible_lines(hidden) -> list:
    """The report's line on filled instances whose interface is hidden (counted, not scored), if any."""
    if not hidden or not hidden.get("n"):
        return []
    first = ", ".join("/".join(str(v) for v in k) for k in hidden.get("first", []))
    return [f"{hidden['n']} filled instances show no part of their liquid interface (ground truth `visible` false: hidden "
            f"or outside the image) and are not scored; {hidden['estimated']} of them were given a level anyway. The first: "
            f"{first}.", ""]


def _breakdown(records, key, bins=None):
    groups = {}
    for r in scored_records(records):
        if r["gt"]["liquid_h_mm"] <= 0:
            continue
        v = r["gt"].get(key)
        if bins is not None and v is not None:
            v = next((f"{lo:g}-{hi:g}" for lo, hi in bins if lo <= v < hi), str(v))
        groups.setdefault(str(v), []).append(r)
    rows = []
    for k, rs in sorted(groups.items()):
        ok = [r for r in rs if r["status"] == "ok"]
        err = [abs(r["liquid_h_mm"] - r["gt"]["liquid_h_mm"]) for r in ok]
        mape = np.mean([abs((r["liquid_h_mm"] or 0.0) - r["gt"]["liquid_h_mm"]) / r["gt"]["liquid_h_mm"] if r["status"] == "ok" else 1.0 for r in rs])
        rows.append(f"| {k} | {len(rs)} | {len(ok)} | {_num(np.median(err)) if err else 'n/a'} | {mape:.3f} |")
    return [f"| {key} | instances | estimated | median abs err mm | MAPE |", "|---|---|---|---|---|"] + rows


def markdown_report(results: dict, dataset: str, split: str, plots: dict | None = None) -> str:
    """The report of a results dict ``{"instances": [...], "metrics": {...}}``.

    ``plots`` maps a plot's name (`geolevel.report_plots.error_plots`) to its image file,
    linked from the report.
    """
    m = results.get("metrics", {})
    rec = results.get("instances", [])
    if results.get("split") not in (None, split):
        from .errors import InputError

        raise InputError(f"`results` are of split {results['split']!r}, the report was asked for split {split!r}")
    lines = [f"# geolevel evaluation: {dataset} [{split}]", ""]
    if m:
        cl, e = m["cl"], m["height_abs_err_mm"]
        lines += [
            f"{m['instances']} instances ({m['filled']} with liquid scored{_hidden_count(m)}), {m['estimated']} estimated; "
            f"statuses {m['statuses']}.",
            "A result that is not ok counts as a miss in every metric.", "",
            *_skipped_lines(m.get("skipped_no_truth")), *_not_visible_lines(m.get("not_visible")),
            "## Contact line (DTLD CL-IoU, strict mode)", "",
            "| mean CL-IoU | P@0.5 | R@0.5 | F1@0.5 | F1@0.75 | mF1 |", "|---|---|---|---|---|---|",
            "| " + " | ".join(_num(cl[k], ".3f") for k in ("mean_iou", "p50", "r50", "f1_50", "f1_75", "mf1")) + " |", "",
            f"DTLD's released code skips missing predictions; in that mode F1@0.5 is {_num(m['cl_dtld_mode']['f1_50'], '.3f')}, "
            f"mF1 {_num(m['cl_dtld_mode']['mf1'], '.3f')}.", "",
            "## Liquid level", "",
            f"MAPE {_num(m['mape'], '.3f')} (misses as 100 %), {_num(m['mape_answered'], '.3f')} over answered; |height error| median "
            f"{_num(e['median'])} mm, p95 {_num(e['p95'])} mm, max {_num(e['max'])} mm; among {m['confident_n']} estimates with "
            f"confidence >= 0.5 the worst is {_num(m['confident_max_err_mm'])} mm.", "",
            f"Volume |error|: median {_num(m['volume_abs_err_ml']['median'])} mL ({_num(m['volume_abs_err_pct']['median'])} %).", "",
        ]
    if m.get("pose"):
        p = m["pose"]
        tr, rot = p["translation_err_mm"], p["rotation_err_deg"]
        lines += ["## Estimated poses", "",
                  f"{p['ok']} of {p['n']} containers got a pose (statuses {p['statuses']}); translation error median "
                  f"{_num(tr['median'])} mm, p95 {_num(tr['p95'])} mm; rotation error median {_num(rot['median'])} deg, p95 "
                  f"{_num(rot['p95'])} deg (up to each shape's symmetries); {_num(p['median_ms_per_container'], '.1f')} ms per container.", ""]
    for name, path in (plots or {}).items():
        lines += [f"![{name.replace('_', ' ')}]({path})", ""]
    for title, key, bins in (("By container", "container", None), ("By liquid", "liquid", None), ("By lighting", "lighting", None),
                             ("By camera elevation (degrees)", "elevation_deg", [(-90, 10), (10, 25), (25, 40), (40, 90)]),
                             ("By fill fraction", "fill_fraction", [(0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 1.01)])):
        lines += [f"## {title}", ""] + _breakdown(rec, key, bins) + [""]
    return "\n".join(lines)
