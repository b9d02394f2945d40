"""``ScenarioError`` and the formatting of pydantic errors into one line per field: path, value, rule."""

from __future__ import annotations

from typing import Any

from pydantic import (
    ValidationError,
)


class ScenarioError(ValueError):
    """An invalid scenario. ``problems`` holds one line per invalid field."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = f"invalid scenario {source}" if source else "invalid scenario"
        if len(self.problems) == 1:
            msg = f"{head}: {self.problems[0]}"
        else:
            msg = head + ":\n" + "\n".join(f"  {p}" for p in self.problems)
        super().__init__(msg)


_TAGS = {
    "insert",
    "settle",
    "vibrate",
    "run",
    "box",
    "cylinder",
    "slab",
    "uniform",
    "sizes",
    "discrete",
    "lognormal",
    # campaign design families (gravelbed.workflows.campaign.design) use the same formatter
    "bimodal",
    "fuller",
    "natural",
}


_TAG_OPTIONS = {
    "type": ("insert", "settle", "vibrate", "run"),
    "gsd": ("uniform", "sizes", "discrete", "lognormal"),
    "container": ("box", "cylinder"),
    "region": ("box", "cylinder", "slab"),
}


def _loc_path(loc: tuple, data: Any) -> str:
    """('stages', 2, 'insert', 'gsd', 'lognormal', 'sigma_g') -> 'stages[2].gsd.sigma_g'.

    Discriminated-union tags that pydantic inserts into the location are dropped (only when the key is not
    actually present in the input at that place); tuple-branch names like 'tuple[...]' too."""
    out = ""
    cur = data
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
            cur = cur[item] if isinstance(cur, list | tuple) and -len(cur) <= item < len(cur) else None
            continue
        s = str(item)
        if isinstance(cur, dict) and s in cur:
            out += ("." if out else "") + s
            cur = cur[s]
            continue
        if s in _TAGS or s.startswith(("tuple[", "list[", "function-", "literal[", "float", "int", "str")):
            continue
        out += ("." if out else "") + s
        cur = None
    return out or "(top level)"


def _fmt_num(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def _describe(err: dict) -> str:
    t = err["type"]
    ctx = err.get("ctx") or {}
    if t == "greater_than_equal":
        return f"must be ≥ {_fmt_num(ctx['ge'])}"
    if t == "greater_than":
        return f"must be > {_fmt_num(ctx['gt'])}"
    if t == "less_than_equal":
        return f"must be ≤ {_fmt_num(ctx['le'])}"
    if t == "less_than":
        return f"must be < {_fmt_num(ctx['lt'])}"
    if t == "missing":
        return "required field is missing"
    if t == "extra_forbidden":
        return "unknown field (check the spelling; see the scenario documentation)"
    if t == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if t == "union_tag_invalid":
        return f"{ctx.get('discriminator')} must be one of {ctx.get('expected_tags')}"
    if t == "union_tag_not_found":
        disc = str(ctx.get("discriminator", "")).strip("'")
        field = next((str(x) for x in reversed(err["loc"]) if isinstance(x, str)), "")
        options = _TAG_OPTIONS.get(disc if disc == "type" else field)
        return f"needs {disc}" + (f" = one of {', '.join(options)}" if options else "")
    if t in ("too_short", "too_long"):
        return err["msg"].lower()
    if t == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"][0].lower() + err["msg"][1:]


def format_validation_error(e: ValidationError, data: Any = None) -> list[str]:
    """One line per problem: ``<path> = <value>: <what is allowed>``."""
    grouped: dict[str, list[str]] = {}
    for err in e.errors(include_url=False):
        path = _loc_path(err["loc"], data)
        what = _describe(err)
        if err["type"] in ("missing", "union_tag_not_found") or (
            err["type"] == "value_error" and isinstance(err.get("input"), dict)
        ):
            head = path
        else:
            head = f"{path} = {_fmt_value(err.get('input'))}"
        whats = grouped.setdefault(head, [])
        if what not in whats:
            whats.append(what)
    # alternatives of one union field are reported on one line
    return [f"{head}: {'; or '.join(whats)}" for head, whats in grouped.items()]


def _fmt_value(v: Any) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_fmt_value(x)}" for k, x in v.items()) + "}"
    return str(v)
