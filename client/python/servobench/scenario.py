"""Scenario text helpers (no YAML library: the standard library has none)."""

from __future__ import annotations

import re
from typing import Iterable, List, Optional, Tuple, Union

from .messages import COMMAND_LEVELS

_TOP_KEY = re.compile(r"^[A-Za-z_][\w-]*\s*:")
_ITEM = re.compile(r"^(\s*)-\s+(\S)")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _blank_or_comment(line: str) -> bool:
    s = line.strip()
    return s == "" or s.startswith("#")


def _scalar(text: str) -> str:
    text = re.sub(r"\s+#.*$", "", text).strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        text = text[1:-1]
    return text


def _vehicle_items(lines: List[str]) -> List[Tuple[int, int, int]]:
    """(first line, end line, key indent) of each block-style item of the top-level ``vehicles:``."""
    start = next((i for i, l in enumerate(lines) if re.match(r"^vehicles\s*:\s*(#.*)?$", l.rstrip("\n"))), None)
    if start is None:
        raise ValueError("with_remote_controller: no block-style top-level 'vehicles:' key in the scenario")
    end = len(lines)
    for i in range(start + 1, len(lines)):
        l = lines[i].rstrip("\n")
        if _TOP_KEY.match(l):
            end = i
            break
    items: List[Tuple[int, int, int]] = []
    item_indent: Optional[int] = None
    for i in range(start + 1, end):
        m = _ITEM.match(lines[i])
        if m and (item_indent is None or len(m.group(1)) == item_indent):
            item_indent = len(m.group(1))
            items.append((i, end, m.start(2)))
            if len(items) > 1:
                items[-2] = (items[-2][0], i, items[-2][2])
    return items


def _key_at(line: str, first: bool, key_indent: int, key: str) -> Optional[str]:
    """The rest of the line after ``key:`` when the line holds that key at key_indent."""
    body = line.rstrip("\n")
    if first:
        body = " " * key_indent + body[key_indent:]
    if _indent(body) != key_indent:
        return None
    m = re.match(r"^\s*" + re.escape(key) + r"\s*:(.*)$", body)
    return m.group(1) if m else None


def with_remote_controller(scenario_text: str, command: str = "wrench",
                           vehicles: Optional[Iterable[Union[str, int]]] = None) -> str:
    """The scenario with the ``controller:`` of its vehicles (all, or those
    named or indexed in ``vehicles``) replaced by
    ``controller: {type: remote, command: COMMAND}`` (a vehicle without one
    gets it). Works on block-style ``vehicles:`` items, as the shipped
    scenarios write them; ValueError when it finds none or a listed vehicle
    is missing."""
    if command not in COMMAND_LEVELS:
        raise ValueError(f"command: expected one of {', '.join(COMMAND_LEVELS)}, got {command!r}")
    lines = scenario_text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    items = _vehicle_items(lines)
    if not items:
        raise ValueError("with_remote_controller: 'vehicles:' has no block-style items ('- name: ...')")
    wanted = None if vehicles is None else {str(v) for v in vehicles}
    found = set()
    edits = []  # (first, end, replacement lines), applied from the bottom
    for index, (first, end, key_indent) in enumerate(items):
        name = None
        for i in range(first, end):
            v = _key_at(lines[i], i == first, key_indent, "name")
            if v is not None:
                name = _scalar(v)
                break
        if wanted is not None and str(index) not in wanted and name not in wanted:
            continue
        found.update({str(index), name})
        remote = f"controller: {{type: remote, command: {command}}}\n"
        for i in range(first, end):
            if _key_at(lines[i], i == first, key_indent, "controller") is None:
                continue
            j = i + 1
            while j < end and (lines[j].strip() == "" or _indent(lines[j]) > key_indent):
                j += 1
            while j > i + 1 and lines[j - 1].strip() == "":
                j -= 1  # keep the blank lines after the block
            prefix = lines[i][:key_indent] if i == first else " " * key_indent
            edits.append((i, j, [prefix + remote]))
            break
        else:
            last = end
            while last > first + 1 and _blank_or_comment(lines[last - 1]):
                last -= 1
            edits.append((last, last, [" " * key_indent + remote]))
    if wanted is not None and not wanted <= found:
        raise ValueError(f"with_remote_controller: no vehicle {', '.join(sorted(wanted - found))}")
    for first, end, new in sorted(edits, reverse=True):
        lines[first:end] = new
    return "".join(lines)
