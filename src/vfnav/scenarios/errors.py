"""Scenario errors: one message per mistake, each with its key path (``robot.mass: ...``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["ScenarioError", "format_path", "from_pydantic"]


class ScenarioError(ValueError):
    """A scenario file that cannot be run, with every problem found.

    Parameters
    ----------
    problems : sequence of (str, str)
        ``(key path, message)`` pairs, e.g. ``("robot.mass", "must be > 0, got -1")``.
    source : str, optional
        File or scenario name, for the first line of the message.

    Attributes
    ----------
    problems : tuple of (str, str)
        The problems, in the order found.
    """

    def __init__(self, problems: Sequence[tuple[str, str]], source: str | None = None) -> None:
        self.problems = tuple((str(p), str(m)) for p, m in problems)
        self.source = source
        super().__init__(self._text())

    def _text(self) -> str:
        lines = [f"{p}: {m}" if p else m for p, m in self.problems]
        head = f"invalid scenario {self.source}" if self.source else "invalid scenario"
        if len(lines) == 1:
            return f"{head}: {lines[0]}"
        return head + ":\n" + "\n".join("  " + ln for ln in lines)

    @property
    def messages(self) -> list[str]:
        """``"path: message"`` for each problem.

        Returns
        -------
        list of str
            One line per problem.
        """
        return [f"{p}: {m}" if p else m for p, m in self.problems]


def format_path(loc: Iterable[Any]) -> str:
    """``("obstacles", 1, "radius")`` -> ``"obstacles[1].radius"``.

    Parameters
    ----------
    loc : iterable
        Keys (str) and list indices (int).

    Returns
    -------
    str
        The dotted key path.
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _strip_tags(loc: tuple[Any, ...], data: Any) -> list[Any]:
    """Drop the union tags pydantic inserts in paths (``curve.named.name`` -> ``curve.name``).

    Pydantic puts the tag right after the key of a discriminated union, so the first part
    met at a mapping that equals its ``type`` is the tag, even where a key has the same name
    (``curve.points.points[2]`` -> ``curve.points[2]`` for ``type: points``).
    """
    out: list[Any] = []
    node = data
    fresh = True                      # no part consumed yet at this mapping
    for part in loc:
        if isinstance(node, dict):
            if fresh and node.get("type") == part:
                fresh = False
                continue  # a discriminated-union tag, not a key of the file
            if part in node:
                out.append(part)
                node = node[part]
                fresh = True
            else:
                out.append(part)
                node = None
        elif isinstance(node, list) and isinstance(part, int):
            out.append(part)
            node = node[part] if 0 <= part < len(node) else None
            fresh = True
        else:
            if isinstance(part, str) and part in {"function-after", "function-before"}:
                continue
            out.append(part)
            node = None
    return out


def _show(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list" if value else "an empty list"
    if value is None:
        return "nothing (null)"
    return repr(value)


def _num(x: Any) -> str:
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


_TYPE_WORDS = {
    "float_type": "a number", "int_type": "an integer", "bool_type": "true or false",
    "string_type": "a string", "list_type": "a list", "dict_type": "a mapping",
    "model_type": "a mapping", "model_attributes_type": "a mapping",
    "int_from_float": "an integer", "literal_error": None,
}


def _message(err: dict[str, Any], known: Sequence[str] | None) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind == "missing":
        return "missing (required)"
    if kind == "extra_forbidden":
        hint = f"; expected one of: {', '.join(known)}" if known else ""
        return f"unknown key{hint}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[kind]
        lim = ctx.get({">": "gt", ">=": "ge", "<": "lt", "<=": "le"}[op])
        return f"must be {op} {_num(lim)}, got {_show(value)}"
    if kind == "finite_number":
        return f"must be a finite number, got {_show(value)}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {_show(value)}"
    if kind == "union_tag_invalid":
        return (f"unknown type {ctx.get('tag')!r}; expected one of "
                f"{ctx.get('expected_tags')}")
    if kind == "union_tag_not_found":
        return "missing `type:` (it says which kind this is)"
    if kind in ("too_short", "too_long"):
        n = ctx.get("actual_length")
        want = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        word = "at least" if kind == "too_short" else "at most"
        return f"must have {word} {want} item(s), got {n}"
    if kind == "string_pattern_mismatch":
        return ("must be lower-case letters, digits, '-' or '_' (a short name), got "
                f"{_show(value)}")
    if kind == "value_error":
        return str(err.get("msg", "")).removeprefix("Value error, ")
    if kind in _TYPE_WORDS or kind.endswith("_type") or kind.endswith("_parsing"):
        word = _TYPE_WORDS.get(kind)
        if word is None:
            base = kind.replace("_type", "").replace("_parsing", "")
            word = {"float": "a number", "int": "an integer", "bool": "true or false",
                    "string": "a string", "list": "a list", "dict": "a mapping"}.get(base, base)
        return f"must be {word}, got {_show(value)}"
    return str(err.get("msg", kind))


def _model_for(annotation: Any, node: Any) -> Any:
    """The model class a value of ``annotation`` is parsed with (following unions and lists)."""
    import typing

    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return _model_for(args[0], node)
    if origin is list:
        return _model_for(args[0], None) if node is None else _ListOf(args[0])
    members = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
    for a in args:
        if typing.get_origin(a) in (typing.Annotated, list) or typing.get_args(a):
            sub = _model_for(a, node)
            if sub is not None:
                members.append(sub)
    if isinstance(node, dict) and "type" in node:
        for m in members:
            f = m.model_fields.get("type") if isinstance(m, type) else None
            if f is not None and node["type"] in typing.get_args(f.annotation):
                return m
    return members[0] if len(members) == 1 else None


class _ListOf:
    """Marker: a list whose items are parsed with ``item``; indexing continues inside it."""

    def __init__(self, item: Any) -> None:
        self.item = item


def from_pydantic(exc: Any, model: Any, data: Any, source: str | None = None) -> ScenarioError:
    """Turn a pydantic ``ValidationError`` into a :class:`ScenarioError` with key paths.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The error.
    model : type
        The model that was validated.
    data : Any
        The data that was validated (to strip union tags from the paths).
    source : str, optional
        File or scenario name.

    Returns
    -------
    ScenarioError
        One problem per pydantic error, duplicates removed.
    """
    problems: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()
    for err in exc.errors():
        loc = _strip_tags(tuple(err["loc"]), data)
        known = _known_keys_resolved(model, loc, data) if err["type"] == "extra_forbidden" else None
        item = (format_path(loc), _message(err, known))
        if item not in seen:
            seen.add(item)
            problems.append(item)
    return ScenarioError(problems, source)


def _known_keys_resolved(model: Any, loc: list[Any], data: Any) -> list[str] | None:
    """Like :func:`_known_keys` but walking list markers too."""
    from pydantic import BaseModel

    node: Any = data
    cls: Any = model
    for part in loc[:-1]:
        if isinstance(cls, _ListOf):
            if not isinstance(part, int):
                return None
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            cls = _model_for(cls.item, node)
            continue
        if isinstance(part, int) or not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            return None
        node = node.get(part) if isinstance(node, dict) else None
        field = cls.model_fields.get(part)
        if field is None:
            return None
        cls = _model_for(field.annotation, node)
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        return sorted(cls.model_fields)
    return None
