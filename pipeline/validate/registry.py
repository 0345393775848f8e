"""The rule registry: every rule with its id, category, default severity, description, the inputs it
applies to and its optional fixer; and the ruff-style selection of rules and findings by selectors
(a category, a rule id, or a rule id and a code below it: ``gltf``, ``gltf/khronos``,
``gltf/khronos/UNUSED_OBJECT``; ``ALL``)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from suture.pipeline.validate.findings import Issue

CATEGORIES = ("usd", "gltf", "geometry", "texture", "suture", "render")
KINDS = ("usd", "gltf", "mesh")  # USD layers and asset folders; glTF/GLB; OBJ, PLY, STL, OFF


@dataclass(frozen=True)
class Rule:
    id: str
    severity: str
    description: str
    check: Callable  # (Subject) -> Iterable[Issue]
    kinds: tuple[str, ...] = KINDS
    needs: Callable | None = None  # (Subject) -> bool: whether the rule can run on this input
    fixer: Callable | None = None  # (Subject, [Finding]) -> [(Change, apply(FixLayer))]
    default: bool = True  # selected without being asked for
    last: bool = False  # runs after the others (it reports what they caused)
    # (Subject) -> None: queues background work (the Khronos validator) as soon as the input is
    # open; the check then runs after the other rules and collects it
    start: Callable | None = None
    # ``start`` needs only the file: it runs before the input is opened (queued before the model
    # is read, the validator works while this process reads it)
    early: bool = False

    @property
    def category(self) -> str:
        return self.id.split("/")[0]

    def applies(self, subject) -> bool:
        return subject.kind in self.kinds and (self.needs is None or bool(self.needs(subject)))


RULES: dict[str, Rule] = {}


def rule(
    id: str,
    severity: str,
    description: str,
    kinds: tuple[str, ...] = KINDS,
    needs: Callable | None = None,
    fixer: Callable | None = None,
    default: bool = True,
    last: bool = False,
    start: Callable | None = None,
    early: bool = False,
) -> Callable:
    """Registers the decorated check as a rule."""

    def register(check: Callable[..., Iterable[Issue]]) -> Callable:
        add(
            Rule(id, severity, description, check, kinds, needs, fixer, default, last, start, early)
        )
        return check

    return register


def add(r: Rule) -> None:
    if r.category not in CATEGORIES or r.id in RULES:
        raise ValueError(f"bad or repeated rule id {r.id}")
    RULES[r.id] = r


def matches(selector: str, key: str) -> bool:
    return selector == "ALL" or key == selector or key.startswith(selector + "/")


def known(selector: str) -> bool:
    """Whether a selector names a category, a rule, or a code below a rule."""
    return any(matches(selector, r) or selector.startswith(r + "/") for r in RULES)


def enabled(key: str, select: Iterable[str], ignore: Iterable[str]) -> bool:
    """Whether ``key`` is on: the most specific matching selector decides, an ignore winning a tie
    (as in ruff's configuration)."""
    best = None
    for rank, selectors in ((0, select), (1, ignore)):
        for s in selectors:
            if matches(s, key):
                score = (0 if s == "ALL" else len(s) + 1, rank)
                best = score if best is None or score > best else best
    return best is not None and best[1] == 0


def most_specific(key: str, table: dict[str, str]) -> str | None:
    """The value of the longest selector of ``table`` matching ``key``."""
    hits = [s for s in table if matches(s, key)]
    return table[max(hits, key=lambda s: 0 if s == "ALL" else len(s) + 1)] if hits else None


def ordered() -> list[Rule]:
    """Every rule, by category then id."""
    return sorted(RULES.values(), key=lambda r: (CATEGORIES.index(r.category), r.id))


def markdown_table() -> str:
    """Every rule as a Markdown table (``suture validate --list-rules``; the README carries it)."""
    lines = ["| rule | severity | inputs | fix | what it checks |", "|---|---|---|---|---|"]
    for r in ordered():
        default = "" if r.default else " (when selected)"
        text = r.description.replace("|", "\\|")
        lines.append(
            f"| `{r.id}` | {r.severity}{default} | {', '.join(r.kinds)} | {'yes' if r.fixer else ''} | {text} |"
        )
    return "\n".join(lines) + "\n"
