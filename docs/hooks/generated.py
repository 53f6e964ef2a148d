"""MkDocs hook: the reference tables that come from the code itself, so the
documentation cannot drift from it. A page asks for one with a marker line
``<!-- generated: NAME -->``; an unknown name fails the build."""

from __future__ import annotations

import argparse
import os
import re
from typing import Any

MARKER = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.MULTILINE)


def _cli() -> str:
    from memmae.cli import build_parser

    os.environ["COLUMNS"] = "88"  # argparse wraps the help at this width
    parts: list[str] = []

    def walk(parser: argparse.ArgumentParser, name: str, level: int) -> None:
        parts.append(f"{'#' * level} `{name}`\n\n```text\n{parser.format_help().rstrip()}\n```\n")
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, p in action.choices.items():
                    walk(p, f"{name} {sub}", level + 1 if level < 3 else level)

    walk(build_parser(), "memmae", 2)
    return "\n".join(parts)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _config_keys() -> str:
    from memmae.config import KEYS, SpacecraftConfig

    ref = SpacecraftConfig.reference().to_dict()

    def default(table: str, key: str) -> str:
        v = ref[table][0][key] if table == "wheels" else ref[table][key]
        return "per wheel" if key == "axis" else f"`{v}`"

    rows = [
        [f"`[{'[wheels]' if t == 'wheels' else t}]`", f"`{k}`", u, default(t, k), r, m]
        for t, k, u, m, r in KEYS
    ]
    return _table(["table", "key", "unit", "reference value", "accepted", "meaning"], rows)


def _options() -> str:
    from memmae.estimators import OPTIONS

    rows = [
        [
            f"`[{o['table']}]`",
            f"`{o['key']}`",
            o["unit"],
            f"`{o['default']:g}`",
            ", ".join(o["methods"]),
            o["doc"],
        ]
        for o in OPTIONS
    ]
    return _table(["table", "key", "unit", "default", "used by", "meaning"], rows)


def _scenarios() -> str:
    from memmae.scenarios import SCENARIOS

    rows = [
        [
            f"`{s.name}`",
            f"{s.duration:g} s",
            s.maneuver.kind,
            "; ".join(
                f"RW{f.wheel} {f.kind} {f.onset:g}-{'end' if f.end is None else f'{f.end:g}'} s"
                for f in s.faults
            )
            or "none",
            s.description,
        ]
        for s in SCENARIOS.values()
    ]
    return _table(["name", "duration", "maneuver", "faults", "what it is"], rows)


def _causes() -> str:
    from memmae.estimators import CAUSES

    rows = [[f"`{c['letter']}`", c["unit"], c["meaning"]] for c in CAUSES]
    return _table(["cause", "unit of its estimate", "meaning"], rows)


GENERATORS = {
    "cli": _cli,
    "config-keys": _config_keys,
    "options": _options,
    "scenarios": _scenarios,
    "causes": _causes,
}


def on_page_markdown(markdown: str, **_: Any) -> str:
    def replace(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in GENERATORS:
            raise KeyError(f"unknown generated section {name!r} (have {', '.join(GENERATORS)})")
        return GENERATORS[name]()

    return MARKER.sub(replace, markdown)
