"""``drake-lvdt safety``: the probability per flight hour of losing the surface and of
uncommanded surface motion, per architecture, from part failure rates and the monitors'
measured coverage and latency (a fault tree per flight).

Inputs:

* ``failure_rates.csv`` beside this module: a failure rate per part and mode, each with its
  source (MIL-HDBK-217F Notice 2 part-stress models where the part is a microcircuit, the
  factors written out) or marked assumed; its scope (one per ``channel``, or ``shared`` by
  every channel: the servovalve's hydraulic stage and the actuator) and its effect, a failure
  case of ``actuator.failures`` (or ``wiring``: the LVDT interface faults of
  ``drake-lvdt faults``; ``lane``: the computer lane; ``pressure_loss``);
* the coverage (fraction of the campaign's cases of that effect detected) and the excursion
  beyond ``UNCOMMANDED_DEG`` before passivation, from ``drake-lvdt fdi``'s ``fdi.json``
  (``--fdi``; default the packaged ``fdi_coverage.json`` it was summarised into); the wiring
  faults' from ``drake-lvdt faults`` (every short and open detected within 2 ms, at most
  0.65 deg of uncommanded motion with the monitors, ``tests/reference/faults_quick.json``);
  the lane's, the pressure transducer's and the redundancy's coverage are stated
  assumptions (``ASSUMPTIONS``) until measured.

Model (per flight of ``FLIGHT_H`` hours; a part of rate lambda fails in it with probability
1 - exp(-lambda T); a failure that stays latent is present at a flight with probability
1 - exp(-lambda tau) for its check interval tau):

* simplex: any failure loses the surface (a detected one passivates the actuator, an
  undetected one leaves it wrong or stuck), as does a false alarm (the monitor's budget);
  uncommanded motion: an undetected failure that moves the surface (``MOVES``), or a
  detected one whose excursion to 50 ms after the passivation exceeded the angle;
* duplex: two channels (each its own LVDT, chain, lane, driver, torque-motor coil and
  pressure transducer) on one servovalve and actuator: the surface is lost when both channels
  are (in the same flight, or one latent from an earlier flight), when a single erroneous
  channel cannot be isolated (neither its own monitors nor the model-based monitor's verdict,
  the arbitration of a duplex disagreement, identify it), or when a shared part fails;
  uncommanded motion: a shared part's, or a channel's erroneous failure missed by the
  cross-channel comparison;
* triplex: three channels voted (mid-value): lost when two are, or a shared part fails;
  uncommanded motion when two channels are erroneous in the same direction in one flight,
  or from a shared part.

The fault tree is evaluated exactly for independent basic events (OR: 1 - prod(1 - p), AND:
prod p); ``dominant`` is the part with the largest Fussell-Vesely importance (the share of the
top event's probability carried by the minimal cut sets that contain it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from drake_lvdt.studies.options import writable_dir
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError, check_positive, check_range

RATES_FILE = Path(__file__).with_name("failure_rates.csv")
COVERAGE_FILE = Path(__file__).with_name("fdi_coverage.json")
#: A typical transport flight [h] (assumed) and the surface's uncommanded-motion criterion.
FLIGHT_H = 3.0
UNCOMMANDED_DEG = 1.0
#: AMC 25.1309: catastrophic <= 1e-9 per flight hour.
TARGET_PER_FH = 1e-9
#: What the effects do when undetected: move the surface beyond the angle (1) or hold it (0).
MOVES = {"wiring": 1.0, "gain_drift": 1.0, "lvdt_core_disconnect": 1.0, "lane": 1.0,
         "driver_hardover": 1.0, "driver_stuck": 1.0, "ofc_liquid_current": 1.0,
         "torque_motor_open": 0.0, "pressure_loss": 1.0, "rod_jam": 0.0, "spool_jam": 1.0}
#: Stated assumptions (not measured here), each with its reason.
ASSUMPTIONS = {
    "lane_coverage": (0.99, "the lane's own BIT and watchdog detect 99 % of its failures"),
    "pressure_loss_coverage": (0.99, "the limit cycle that follows a lost pressure feedback "
                               "is caught by the OFC test (not simulated here)"),
    "cross_channel_coverage": (0.999, "a duplex cross-channel comparison sees an erroneous "
                               "channel (the redundancy study's figure when measured)"),
    "isolation_excursion": (0.0, "isolation within 20 ms moves the surface at most 0.25 deg "
                            "(the redundancy study's target): never beyond 1 deg"),
    "latent_fraction": (0.1, "a tenth of a channel's failures leave it silently unable to "
                        "take over (its monitor or its output stage), found by the "
                        "power-up test"),
    "latent_check_h": (FLIGHT_H, "the power-up built-in test runs before every flight"),
    "false_alarm_per_fh": (1e-5, "the monitor's design budget (studies.fdi.BUDGET_PER_FH); the "
                           "healthy campaign's bound is reported beside it"),
    "wiring_coverage": (1.0, "drake-lvdt faults: every short and open detected within 2 ms"),
    "wiring_excursion": (0.0, "drake-lvdt faults: at most 0.65 deg with the monitors"),
}


@dataclass(frozen=True)
class Rate:
    """One row of the failure-rate table."""

    part: str
    mode: str
    rate_per_1e6_h: float
    fraction: float
    scope: str
    effect: str
    source: str

    def __post_init__(self):
        check_positive(f"{self.part}: rate_per_1e6_h", self.rate_per_1e6_h)
        check_range(f"{self.part}: fraction", self.fraction, 0.0, 1.0)
        if self.scope not in ("channel", "shared"):
            raise ParameterError(f"{self.part}: scope", self.scope,
                                 "is invalid: choose 'channel' or 'shared'")
        if self.effect not in MOVES:
            raise ParameterError(f"{self.part}: effect", self.effect,
                                 "is unknown: choose one of " + ", ".join(MOVES))

    @property
    def per_h(self) -> float:
        return self.rate_per_1e6_h * self.fraction * 1e-6

    @property
    def name(self) -> str:
        return f"{self.part}: {self.mode}"


def load_rates(path=None) -> tuple[Rate, ...]:
    """The failure-rate table (default ``failure_rates.csv``), read through the checked CSV
    reader: every error names ``--rates``, or the file, line and column."""
    from drake_lvdt.tolerance.model import number, table_records

    path = RATES_FILE if path is None else Path(path)
    rows = []
    for where, r in table_records(path, RATE_COLUMNS, "--rates"):
        try:
            rows.append(Rate(r["part"], r["mode"],
                             number(r["rate_per_1e6_h"], "rate_per_1e6_h", where),
                             number(r["fraction"], "fraction", where), r["scope"], r["effect"],
                             r["source"]))
        except ParameterError as err:
            raise ParameterError(f"{where} ({err.name})", err.value, err.rule,
                                 err.unit or None) from None
    if not rows:
        raise ParameterError("--rates", str(path), "is invalid: no rows", None)
    return tuple(rows)


#: The failure-rate table's columns.
RATE_COLUMNS = ("part", "mode", "rate_per_1e6_h", "fraction", "scope", "effect", "source")


# ------------------------------------------------------------------------ fault trees

@dataclass(frozen=True)
class Basic:
    """A basic event: ``part`` (for the importance), probability ``p`` per flight."""

    name: str
    part: str
    p: float


@dataclass(frozen=True)
class Gate:
    kind: str          # "or" | "and"
    children: tuple


def OR(*children) -> Gate:
    return Gate("or", tuple(c for c in children if c is not None))


def AND(*children) -> Gate:
    return Gate("and", tuple(children))


def probability(node) -> float:
    """Exact for independent basic events."""
    if isinstance(node, Basic):
        return node.p
    ps = [probability(c) for c in node.children]
    if node.kind == "and":
        return math.prod(ps)
    return 1.0 - math.prod(1.0 - p for p in ps)


def cut_sets(node) -> list[frozenset]:
    """The minimal cut sets (sets of basic events) of a small tree, by expansion."""
    if isinstance(node, Basic):
        return [frozenset([node])]
    if node.kind == "or":
        sets = [s for c in node.children for s in cut_sets(c)]
    else:
        sets = [frozenset()]
        for c in node.children:
            sets = [a | b for a in sets for b in cut_sets(c)]
    sets = list(dict.fromkeys(sets))
    return [s for s in sets if not any(o < s for o in sets)]


def importance(node) -> dict:
    """{part: Fussell-Vesely importance}: the cut sets containing a part's events, their
    probability (rare-event sum) over the top's."""
    sets = cut_sets(node)
    weight = [math.prod(e.p for e in s) for s in sets]
    total = sum(weight)
    out = {}
    for s, w in zip(sets, weight):
        for part in {e.part for e in s}:
            out[part] = out.get(part, 0.0) + w
    return {k: v / total for k, v in out.items()} if total > 0 else out


def per_flight(rate_per_h: float, hours: float) -> float:
    return -math.expm1(-rate_per_h * hours)


# ------------------------------------------------------------------------- coverage

def coverage_from_fdi(fdi: dict, angle_deg: float = UNCOMMANDED_DEG) -> dict:
    """{effect: (coverage, fraction of detected cases beyond the angle)} from ``fdi.json``'s
    detection rows (current OFC: the cases at 0.9 mA and above, the benchmark's smallest)."""
    out = {}
    rows = [r for r in fdi["detection"] if not r.get("error")]
    for effect in MOVES:
        mine = [r for r in rows if r["case"] == effect and (
            effect != "ofc_liquid_current" or (r["amplitude"] or 0.0) >= 0.9)]
        if effect == "gain_drift":
            mine = [r for r in rows if r["case"] == "lvdt_gain_drift"]
        if not mine:
            continue
        detected = [r for r in mine if r["detected"]]
        late = [r for r in detected if r["excursion_deg"] > angle_deg]
        out[effect] = (len(detected) / len(mine), len(late) / len(detected) if detected
                       else 1.0)
    return out


def effect_coverage(effect: str, measured: dict) -> tuple[float, float]:
    """(coverage, late fraction) of an effect: measured, or the stated assumption."""
    a = {k: v[0] for k, v in ASSUMPTIONS.items()}
    if effect == "wiring":
        return a["wiring_coverage"], a["wiring_excursion"]
    if effect == "lane":
        return a["lane_coverage"], 0.0
    if effect == "pressure_loss":
        return a["pressure_loss_coverage"], 0.0
    if effect not in measured:
        raise ParameterError("coverage", effect, "is not in the campaign's results: run "
                             "drake-lvdt fdi with that failure case")
    return measured[effect]


# ---------------------------------------------------------------------- architectures

def _channel_events(rates, measured, hours, tag):
    """Per channel: (lost events, erroneous-undetected events, latent events)."""
    a = {k: v[0] for k, v in ASSUMPTIONS.items()}
    lost, erroneous, latent = [], [], []
    for r in rates:
        if r.scope != "channel":
            continue
        c, late = effect_coverage(r.effect, measured)
        lost.append(Basic(f"{tag} {r.name}", r.part, per_flight(r.per_h, hours)))
        erroneous.append(Basic(f"{tag} {r.name} undetected", r.part,
                               per_flight(r.per_h * (1.0 - c) * MOVES[r.effect], hours)))
        latent.append(Basic(f"{tag} {r.name} latent", r.part,
                            per_flight(r.per_h * a["latent_fraction"], a["latent_check_h"])))
    return lost, erroneous, latent


def _single_events(rates, measured, hours, scope):
    """(lost, moving the surface) events of the parts of ``scope`` when one of them is all
    there is: any failure loses the surface; it moves when undetected and moving
    (``MOVES``) or detected too late."""
    lost, moves = [], []
    for r in rates:
        if r.scope != scope:
            continue
        c, late = effect_coverage(r.effect, measured)
        lost.append(Basic(r.name, r.part, per_flight(r.per_h, hours)))
        moves.append(Basic(f"{r.name} moving the surface", r.part, per_flight(
            r.per_h * ((1.0 - c) * MOVES[r.effect] + c * late), hours)))
    return lost, moves


def _shared_events(rates, measured, hours):
    return _single_events(rates, measured, hours, "shared")


def simplex(rates, measured, hours=FLIGHT_H):
    shared_lost, shared_moves = _shared_events(rates, measured, hours)
    lost, moves = _single_events(rates, measured, hours, "channel")
    return OR(*lost, *shared_lost, _alarm(hours)), OR(*moves, *shared_moves)


def _alarm(hours: float, tag: str = "") -> Basic:
    """A false alarm of a channel's monitor (it passivates the channel)."""
    rate = ASSUMPTIONS["false_alarm_per_fh"][0]
    return Basic(f"{tag} monitor false alarm".strip(), "monitor false alarm",
                 per_flight(rate, hours))


def _isolation(rates, measured, hours, tag):
    """A channel's erroneous failure that neither its own monitors nor the model-based
    verdict identifies (the duplex disagreement left unresolved: both passivated)."""
    events = []
    for r in rates:
        if r.scope != "channel" or MOVES[r.effect] == 0.0:
            continue
        c, _ = effect_coverage(r.effect, measured)
        events.append(Basic(f"{tag} {r.name} not isolated", r.part,
                            per_flight(r.per_h * (1.0 - c), hours)))
    return events


def duplex(rates, measured, hours=FLIGHT_H):
    a = {k: v[0] for k, v in ASSUMPTIONS.items()}
    shared_lost, shared_moves = _shared_events(rates, measured, hours)
    chans = [_channel_events(rates, measured, hours, t) for t in ("A", "B")]
    down = [OR(*lost, *latent, _alarm(hours, t)) for (lost, _, latent), t in zip(chans, "AB")]
    miss = 1.0 - a["cross_channel_coverage"]
    moves = [Basic(f"{e.name}, missed by the comparison", e.part, e.p * miss)
             for _, err, _ in chans for e in err]
    loss = OR(*shared_lost, AND(down[0], down[1]),
              *_isolation(rates, measured, hours, "A"), *_isolation(rates, measured, hours, "B"))
    return loss, OR(*shared_moves, *moves)


def triplex(rates, measured, hours=FLIGHT_H):
    shared_lost, shared_moves = _shared_events(rates, measured, hours)
    chans = [_channel_events(rates, measured, hours, t) for t in ("A", "B", "C")]
    down = [OR(*lost, *latent, _alarm(hours, t)) for (lost, _, latent), t in zip(chans, "ABC")]
    wrong = [OR(*err) for _, err, _ in chans]
    pairs = ((0, 1), (0, 2), (1, 2))
    half = Basic("the two erroneous channels agree in direction", "voting", 0.5)
    loss = OR(*shared_lost, *[AND(down[i], down[j]) for i, j in pairs])
    moves = OR(*shared_moves, *[AND(wrong[i], wrong[j], half) for i, j in pairs])
    return loss, moves


ARCHITECTURES = {"simplex": simplex, "duplex": duplex, "triplex": triplex}


def assess(rates=None, measured=None, hours: float = FLIGHT_H) -> dict:
    """``safety.json``: a row per architecture (per flight hour) with the dominant parts."""
    rates = load_rates() if rates is None else rates
    measured = load_coverage() if measured is None else measured
    check_positive("flight hours", hours, "h")
    rows = []
    for name, build in ARCHITECTURES.items():
        loss, moves = build(rates, measured, hours)
        imp_loss, imp_moves = importance(loss), importance(moves)
        rows.append({"architecture": name,
                     "p_loss_per_fh": probability(loss) / hours,
                     "p_uncommanded_per_fh": probability(moves) / hours,
                     "dominant": {"loss": _top(imp_loss), "uncommanded": _top(imp_moves)},
                     "meets_1e-9": {"loss": probability(loss) / hours <= TARGET_PER_FH,
                                    "uncommanded": probability(moves) / hours
                                    <= TARGET_PER_FH}})
    return {"rows": rows, "flight_h": hours, "uncommanded_deg": UNCOMMANDED_DEG,
            "coverage": {k: list(v) for k, v in measured.items()},
            "assumptions": {k: {"value": v, "why": why} for k, (v, why) in ASSUMPTIONS.items()},
            "rates": [r.__dict__ for r in rates]}


def _top(imp: dict, n: int = 3) -> list:
    return [[k, v] for k, v in sorted(imp.items(), key=lambda kv: -kv[1])[:n]]


def load_coverage(path=None) -> dict:
    """{effect: (coverage, late fraction)} of a ``fdi.json`` (or the packaged summary)."""
    path = COVERAGE_FILE if path is None else Path(path)
    if not path.is_file():
        raise ParameterError("--fdi", str(path), "is not a file: run drake-lvdt fdi first "
                             "(its fdi.json)")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ParameterError("--fdi", str(path), f"cannot be read as JSON: {err}",
                             None) from None
    if not isinstance(data, dict) or ("detection" not in data and "coverage" not in data):
        raise ParameterError("--fdi", str(path), "is invalid: neither a drake-lvdt fdi "
                             "fdi.json nor its coverage.json", None)
    if "detection" in data:
        return coverage_from_fdi(data)
    return {k: tuple(v) for k, v in data["coverage"].items()}


# --- the command --------------------------------------------------------------------------

class Safety(Study, name="safety",
             help="probability per flight hour of losing the surface and of uncommanded motion, "
                  "per architecture"):
    """Probability per flight hour of losing the surface and of uncommanded motion."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/safety", help="output folder")
        p.add_argument("--fdi", default=None, metavar="FILE",
                       help="the coverage: a drake-lvdt fdi fdi.json (default: the packaged "
                            "drake_lvdt/studies/fdi_coverage.json)")
        p.add_argument("--rates", default=None, metavar="FILE",
                       help="failure-rate table (CSV; default "
                            "drake_lvdt/studies/failure_rates.csv)")
        p.add_argument("--flight-hours", type=float, default=3.0,
                       help="exposure time per flight [h]")

    def run(self, args) -> int:
        import json

        from drake_lvdt.validation import check_positive

        check_positive("--flight-hours", args.flight_hours, "h")
        rates = load_rates(args.rates)
        coverage = load_coverage(args.fdi)
        out = writable_dir("--out", args.out)
        result = assess(rates, coverage, args.flight_hours)
        (out / "safety.json").write_text(json.dumps(result, indent=1))
        from drake_lvdt.studies.safety_report import write_report
        write_report(result, out)
        for r in result["rows"]:
            print(f"{r['architecture']:>8s}: loss {r['p_loss_per_fh']:.3g} /FH (dominant "
                  f"{r['dominant']['loss'][0][0]}), uncommanded > {result['uncommanded_deg']:g} "
                  f"deg {r['p_uncommanded_per_fh']:.3g} /FH (dominant "
                  f"{r['dominant']['uncommanded'][0][0]})")
        print(f"wrote {out / 'safety.json'} and {out / 'safety.md'}")
        return 0
