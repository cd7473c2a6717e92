"""``safety.md`` of ``drake-lvdt safety``: the rows per architecture against 1e-9, the
dominant parts, the coverage used, the failure rates with their sources, the assumptions."""

from __future__ import annotations

from pathlib import Path

from drake_lvdt.studies.safety import TARGET_PER_FH


def report_markdown(result: dict) -> str:
    lines = ["# Safety assessment: loss of the surface and uncommanded motion", "",
             f"Per flight hour, a flight of {result['flight_h']:g} h; uncommanded motion "
             f"beyond {result['uncommanded_deg']:g} deg; target {TARGET_PER_FH:g} per flight "
             "hour (AMC 25.1309, catastrophic).", "",
             "| architecture | P(loss) /FH | dominant (Fussell-Vesely) | P(uncommanded) /FH | "
             "dominant |", "|---|---|---|---|---|"]
    for r in result["rows"]:
        def dom(key):
            return ", ".join(f"{p} {v:.2f}" for p, v in r["dominant"][key])

        lines.append(f"| {r['architecture']} | {r['p_loss_per_fh']:.3g} | {dom('loss')} | "
                     f"{r['p_uncommanded_per_fh']:.3g} | {dom('uncommanded')} |")
    lines += ["", "## Coverage and late detections (from the campaigns)", "",
              "| effect | coverage | detected but beyond the angle |", "|---|---|---|"]
    for effect, (c, late) in result["coverage"].items():
        lines.append(f"| {effect} | {c:.3f} | {late:.3f} |")
    lines += ["", "## Assumptions", ""]
    for k, a in result["assumptions"].items():
        lines.append(f"- `{k}` = {a['value']:g}: {a['why']}")
    lines += ["", "## Failure rates", "", "| part | mode | rate [1/1e6 h] | fraction | scope | "
              "effect | source |", "|---|---|---|---|---|---|---|"]
    for r in result["rates"]:
        lines.append(f"| {r['part']} | {r['mode']} | {r['rate_per_1e6_h']:g} | "
                     f"{r['fraction']:g} | {r['scope']} | {r['effect']} | {r['source']} |")
    return "\n".join(lines) + "\n"


def write_report(result: dict, out) -> None:
    (Path(out) / "safety.md").write_text(report_markdown(result))
