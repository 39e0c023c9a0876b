"""The ``component.variable`` name syntax of scenario files, resolved against FMU interfaces.

- ``plant.x`` or ``plant.omega[2]``: one variable (FMI structured names, 1-based).
- ``plant.omega[1:4]``: the elements ``omega[1]`` .. ``omega[4]`` (both ends included).
- ``plant.omega``: when no scalar ``omega`` exists, every element ``omega[i]`` in index order.
- In recordings and plots, ``plant.*`` (or any glob) matches the component's *outputs* by name.
- A component name that is not an identifier (SSP allows any name: ``DP Controller``, a
  nested system's qualified ``Vessel.Thruster 1``) is written in quotes, single or double:
  ``"DP Controller".x``, ``'DP Controller'.force[1]``; a variable name may be quoted the same
  way (``plant.'flow rate'``). Unquoted, the longest component name that the text starts with
  (followed by ``.``) is taken, so ``Vessel.Thruster.rpm`` finds component ``Vessel.Thruster``.

Names stay verbatim everywhere else: a signal of component ``DP Controller`` is
``DP Controller.x`` in results, plots, metrics and exports (:attr:`Ref.name`), and
:attr:`Ref.text` is the form to write back in a scenario file.

Every failure is a :class:`~orchestration.errors.ScenarioError` naming the file, the
component and the variable, with the nearest valid names as suggestions.
"""

from __future__ import annotations

import fnmatch
import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import ScenarioError, suggest

if TYPE_CHECKING:
    from .interface import FMUInterface, Variable

__all__ = ["Ref", "compress_names", "element_of", "format_name", "is_expression", "quote", "resolve_names",
           "resolve_pattern", "split_known", "split_name", "split_text"]

_RANGE = re.compile(r"^(?P<base>.+)\[(?P<a>\d+):(?P<b>\d+)\]$")
_ELEM = re.compile(r"^(?P<base>.+)\[(?P<i>\d+)\]$")
_PLAIN = re.compile(r"^[A-Za-z_]\w*$")
_QUOTES = ('"', "'")


def quote(name: str) -> str:
    """``name`` as written in a scenario file: bare if an identifier, else in quotes."""
    if _PLAIN.match(name):
        return name
    q = '"' if '"' not in name else "'"
    if q in name:
        raise ScenarioError(f"the name {name!r} holds both quote characters and cannot be written in a scenario",
                            variable=name)
    return f"{q}{name}{q}"


def format_name(component: str, variable: str) -> str:
    """``component.variable`` as written in a scenario file (the component quoted when needed)."""
    return f"{quote(component)}.{variable}"


def _unquote(text: str) -> str:
    t = text.strip()
    if len(t) >= 2 and t[0] in _QUOTES and t[-1] == t[0]:
        return t[1:-1]
    return t


def split_text(text: str) -> tuple[str, str] | None:
    """``(component, variable)`` of ``component.variable`` as written, or None without a component part.

    A quoted component ends at its closing quote; a bare one at the first ``.`` (use
    :func:`split_name` to match the longest known component name instead).
    """
    t = text.strip()
    if t[:1] in _QUOTES:
        end = t.find(t[0], 1)
        if end < 0 or t[end + 1:end + 2] != "." or end == 1:
            return None
        comp, var = t[1:end], t[end + 2:]
    else:
        comp, dot, var = t.partition(".")
        if not dot:
            return None
    var = _unquote(var)
    return (comp, var) if comp and var else None


@dataclass(frozen=True)
class Ref:
    """A resolved ``component.variable``."""

    component: str
    variable: Variable

    @property
    def name(self) -> str:
        """``component.variable``, verbatim (the signal's name in results)."""
        return f"{self.component}.{self.variable.name}"

    @property
    def text(self) -> str:
        """The name as written in a scenario file (component quoted when needed)."""
        return format_name(self.component, self.variable.name)


def element_of(name: str) -> tuple[str, int] | None:
    """``(base, i)`` of a vector element name ``base[i]``, else None."""
    m = _ELEM.match(name)
    return (m["base"], int(m["i"])) if m else None


def compress_names(names: Sequence[str]) -> list[str]:
    """Compress consecutive vector elements: ``x[1], x[2], x[3], y`` -> ``x[1:3], y``."""
    out: list[str] = []
    i = 0
    while i < len(names):
        e = element_of(names[i])
        if e is None:
            out.append(names[i])
            i += 1
            continue
        base, a = e
        j = i + 1
        while j < len(names):
            ej = element_of(names[j])
            if ej is None or ej[0] != base or ej[1] != a + (j - i):
                break
            j += 1
        out.append(f"{base}[{a}:{a + j - i - 1}]" if j - i > 1 else names[i])
        i = j
    return out


def split_known(text: str, components: Iterable[str]) -> tuple[str, str] | None:
    """``(component, variable)`` of ``component.variable`` given the component names there are.

    A bare component is the longest of ``components`` that the text starts with (followed by ``.``),
    so ``Vessel.Thruster.rpm`` finds ``Vessel.Thruster``; otherwise (quoted, or no known name) as
    :func:`split_text`. The component returned need not be one of ``components``: check it.
    """
    t = text.strip()
    if t[:1] not in _QUOTES:
        known = [c for c in components if t.startswith(c + ".") and len(t) > len(c) + 1]
        if known:
            comp = max(known, key=len)
            return comp, _unquote(t[len(comp) + 1:])
    return split_text(t)


def split_name(text: str, interfaces: Mapping[str, Any], file: str, where: str) -> tuple[str, str]:
    """``(component, variable)`` of ``component.variable``; the component must be a key of ``interfaces``.

    A bare component is the longest component name the text starts with (followed by ``.``).
    """
    parts = split_known(text, interfaces)
    if parts is None:
        raise ScenarioError(f"{where}: expected 'component.variable' (quote a component name that is not an "
                            f"identifier: \"DP Controller\".x), got '{text}'", file=file, variable=text)
    comp, var = parts
    if comp not in interfaces:
        raise ScenarioError(f"{where}: unknown component '{comp}' in '{text}'", file=file, component=comp,
                            variable=var, suggestions=suggest(comp, interfaces))
    return comp, var


def _candidates(itf: FMUInterface, causality: str | None = None) -> list[str]:
    """Names to suggest: variables (of one causality first) and ``base[a:b]`` vector forms."""
    first = itf.names(causality) if causality else []
    return first + [n for n in itf.names() if n not in first] + itf.vector_names()


def _resolve_range(text: str, comp: str, var: str, itf: FMUInterface, m: re.Match[str], file: str, where: str,
                   causality: str | None) -> list[Ref]:
    a, b = int(m["a"]), int(m["b"])
    if b < a:
        raise ScenarioError(f"{where}: empty range [{a}:{b}] in '{text}'", file=file, component=comp, variable=var)
    base = m["base"]
    names: list[str] = []
    if b - a + 1 > len(itf.variables):  # more names than the FMU has variables (a typo: [1:1000000000]): the first
        # missing ones, found without building the range (which took 8.6 GB and minutes)
        absent = (n for i in range(a, b + 1) if (n := f"{base}[{i}]") not in itf.variables)
        missing = list(itertools.islice(absent, 5))
    else:
        names = [f"{base}[{i}]" for i in range(a, b + 1)]
        missing = [n for n in names if n not in itf.variables]
    if missing:
        have = [g for g in itf.vector_names() if g.startswith(base + "[")]
        raise ScenarioError(
            f"{where}: '{text}' names {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}, "
            f"which the FMU does not have" + (f" (it has {', '.join(have)})" if have else ""),
            file=file, component=comp, variable=var,
            suggestions=have or suggest(m["base"], _candidates(itf, causality)))
    return [Ref(comp, itf.variables[n]) for n in names]


def resolve_names(text: str, interfaces: Mapping[str, FMUInterface], *, file: str = "<scenario>",
                  where: str = "name", causality: str | None = None) -> list[Ref]:
    """Resolve ``component.variable`` (with ranges or a vector base name) to variables.

    Parameters
    ----------
    text : str
        ``comp.var``, ``comp.var[i]``, ``comp.var[a:b]`` or ``comp.vector``.
    interfaces : mapping of str to FMUInterface
    file, where : str
        For messages.
    causality : str, optional
        Only used to rank suggestions.

    Raises
    ------
    ScenarioError
        Unknown component or variable, or a bad range.
    """
    comp, var = split_name(text, interfaces, file, where)
    itf = interfaces[comp]
    if var in itf.variables:
        return [Ref(comp, itf.variables[var])]
    m = _RANGE.match(var)
    if m:
        return _resolve_range(text, comp, var, itf, m, file, where, causality)
    elems = []
    for n, v in itf.variables.items():
        e = element_of(n)
        if e is not None and e[0] == var:
            elems.append((e[1], v))
    if elems:
        return [Ref(comp, v) for _, v in sorted(elems, key=lambda e: e[0])]
    raise ScenarioError(f"{where}: component '{comp}' ({itf.model_name}) has no variable '{var}'", file=file,
                        component=comp, variable=var, suggestions=suggest(var, _candidates(itf, causality)))


def resolve_pattern(text: str, interfaces: Mapping[str, FMUInterface], file: str, where: str) -> list[Ref]:
    """A name (as :func:`resolve_names`) or a glob over a component's outputs (``plant.*``)."""
    comp, var = split_name(text, interfaces, file, where)
    if not any(ch in var for ch in "*?") and not (var.startswith("[") and "]" in var):
        return resolve_names(text, interfaces, file=file, where=where)
    itf = interfaces[comp]
    refs = [Ref(comp, v) for n, v in itf.variables.items()
            if v.causality == "output" and fnmatch.fnmatchcase(n, var)]
    if not refs:
        raise ScenarioError(f"{where}: pattern '{text}' matches no output of '{comp}'", file=file,
                            component=comp, variable=var, suggestions=suggest(var, itf.names("output")))
    return refs


def is_expression(text: str) -> bool:
    """An operator, a call or a space outside index brackets and quotes; a '*' right after '.' is a pattern."""
    bare = re.sub(r"\[[^\]]*\]", "", re.sub(r"\"[^\"]*\"|'[^']*'", "q", text))
    return bool(re.search(r"[\s+\-/()%]|(?<!\.)\*", bare))
