"""The views of a recording's blueprint as the viewer would build them: [{kind, name, origin, contents,
overrides}], and which views show an entity path (entity-path filters ``+ a/**``, ``- a/b``, ``$origin``)."""
from __future__ import annotations


def _filter_includes(rules: list[str], origin: str, path: str) -> bool:
    """Whether a view's entity-path filter (``+ a/**``, ``- a/b``, ``$origin/**``) includes ``path``."""
    inc = exc = False
    for rule in rules:
        r = rule.strip()
        sign = "+"
        if r[:1] in "+-":
            sign, r = r[0], r[1:].strip()
        r = r.replace("$origin", origin).strip("/")
        if r.endswith("**"):
            pre = r[:-2].rstrip("/")
            hit = pre == "" or path == pre or path.startswith(pre + "/")
        else:
            hit = path == r
        if hit:
            inc, exc = (True, exc) if sign == "+" else (inc, True)
    return inc and not exc


def read_blueprint(reader, store) -> list[dict]:
    """The views of one blueprint store: [{kind, name, origin, contents}]."""
    views: dict[str, dict] = {}
    for chunk in reader.stream(store=store):
        ent = chunk.entity_path.strip("/")
        if not ent.startswith("view/"):
            continue
        d = chunk.to_record_batch().to_pydict()
        vid = ent.split("/")[1]
        v = views.setdefault(vid, {"kind": None, "name": None, "origin": "", "contents": [], "overrides": {}})
        if "/ViewContents/overrides/" in ent:  # per-entity overrides: .../overrides/<entity path>/visualizers
            target = ent.split("/ViewContents/overrides/", 1)[1].rsplit("/visualizers", 1)[0]
            vis = [x for x in d.get("EntityBehavior:visible", []) if x]
            v["overrides"][target] = {"visible": bool(vis[-1][0])} if vis else {}
            continue

        def last(key):
            vals = [x for x in d.get(key, []) if x]
            return vals[-1] if vals else None

        if last("ViewBlueprint:class_identifier"):
            v["kind"] = last("ViewBlueprint:class_identifier")[0]
        if last("ViewBlueprint:display_name"):
            v["name"] = last("ViewBlueprint:display_name")[0]
        if last("ViewBlueprint:space_origin"):
            v["origin"] = last("ViewBlueprint:space_origin")[0].strip("/")
        if last("ViewContents:query"):
            v["contents"] = list(last("ViewContents:query"))
    return [v for v in views.values() if v["kind"]]


def latest_blueprint(reader, blueprints):
    """The blueprint store written last (by its rows' log_time): the final layout the logger sends at close
    (``RrdReader.blueprints()`` is not in file order)."""
    def last_time(bp):
        t = 0
        for chunk in reader.stream(store=bp):
            rb = chunk.to_record_batch()
            if "log_time" in rb.schema.names:
                vals = [v for v in rb.column("log_time").cast("int64").to_pylist() if v is not None]
                t = max([t] + vals)
        return t
    return max(blueprints, key=last_time) if len(blueprints) > 1 else blueprints[0]


def views_showing(views: list[dict], path: str, kinds) -> list[str]:
    return [v["name"] or v["kind"] for v in views
            if v["kind"] in kinds and _filter_includes(v["contents"], v["origin"], path)]
