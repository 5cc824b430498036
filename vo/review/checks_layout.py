"""Checks of the file and its layout: one recording store of application ``vo``, the footer, the
blueprint (1 or 2 sent: at open and the final one at close; 3D, 2D and time-series views), that its
views show the data, that every entity it names exists, that the raw ground truth starts hidden, and
``world``'s view coordinates."""
from __future__ import annotations

from vo.review.context import Review
from vo.review.report import Check
from vo.review.views import views_showing
from vo.viz import ENTITY as E, blueprint_entities


def recording_store(r: Review):
    apps = sorted({rec.application_id for rec in r.recordings})
    yield Check("recording", len(r.recordings) == 1 and apps == ["vo"],
                f"{len(r.recordings)} recording store(s), application id {', '.join(apps)}")


def footer(r: Review):
    yield Check("footer", True if r.rep.footer else (None if r.allow_missing_footer else False),
                "RRD footer present (writer closed cleanly)" if r.rep.footer else
                "no RRD footer: the writer was not closed (interrupted run)")


def blueprint(r: Review):
    if r.blueprint_error is not None:
        yield Check("blueprint", False, f"blueprint cannot be read ({r.blueprint_error})")
    kinds = sorted(v["kind"] for v in r.views)
    if not r.blueprints:
        yield Check("blueprint", False, "no blueprint in the file: the viewer would guess a layout")
    elif r.views:
        yield Check("blueprint", len(r.blueprints) in (1, 2) and {"3D", "2D", "TimeSeries"} <= set(kinds),
                    f"{len(r.blueprints)} blueprint(s); views: " + ", ".join(
                        f"{v['kind']} '{v['name']}'" for v in r.views))


def world_view_coordinates(r: Review):
    ok = r.col.view_coordinates
    yield Check("world view coordinates", ok, f"ViewCoordinates on {E['world']}" if ok
                else f"no ViewCoordinates on {E['world']}")


def _shown_paths(r: Review) -> list[tuple[str, tuple[str, ...]]]:
    """(entity path, view kinds that may show it) a reviewer expects to see."""
    col = r.col
    est0 = next(iter(sorted(col.est_blocks)), E["estimate"] + "/b0000")
    return ([(E["camera"], ("3D",)), (est0, ("3D",)), (E["points"], ("3D",)), (E["image"], ("2D", "3D")),
             (E["keypoints"], ("2D",))]
            + ([(E["gt_aligned"], ("3D",)), (E["gt_raw"], ("3D",))] if col.gt_strips else [])
            + [(f"{E['stats']}/{k}", ("TimeSeries",)) for k in sorted(col.stats)])


def blueprint_shows_data(r: Review):
    """Every expected entity in some view, every named entity present, the raw ground truth hidden."""
    views, col = r.views, r.col
    if not views:
        return
    missing = [p for p, kinds in _shown_paths(r) if not views_showing(views, p, kinds)]
    panels = {k: views_showing(views, f"{E['stats']}/{k}", ("TimeSeries",)) for k in sorted(col.stats)}
    yield Check("blueprint shows the data", not missing,
                ("every entity is in a view; stats panels: "
                 + "; ".join(f"{k} -> {', '.join(v)}" for k, v in panels.items()))
                if not missing else f"not shown by any view: {', '.join(missing)}")
    # every entity the blueprint names (the logger's declared paths) holds data
    named = set(blueprint_entities(bool(col.gt_strips)))
    named |= {v["origin"] for v in views if v["origin"]} | {p for v in views for p in v["overrides"]}
    absent = sorted(n for n in named if not any(e == n or e.startswith(n + "/") for e in col.entities))
    yield Check("blueprint entities exist", not absent,
                f"{len(named)} entity paths named, all present" if not absent
                else f"named by the blueprint but not in the recording: {', '.join(absent)}")
    if col.gt_strips:
        hidden = [v["name"] for v in views if v["kind"] == "3D"
                  and v["overrides"].get(E["gt_raw"], {}).get("visible") is False]
        yield Check("raw ground truth hidden", bool(hidden),
                    f"{E['gt_raw']} hidden by default in: {', '.join(hidden)}" if hidden
                    else f"{E['gt_raw']} is visible by default in the 3D view")
