"""One input validated: opened, every selected rule that applies run on it, findings resolved,
fixes applied (or listed), pictures made for the HTML report."""

from __future__ import annotations

from pathlib import Path

from pxr import Tf
from suture.pipeline.core.diagnostics import captured
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.usd_paths import tf_problem
from suture.pipeline.validate import pictures, subject
from suture.pipeline.validate.findings import Finding, Issue
from suture.pipeline.validate.fix import FixLayer
from suture.pipeline.validate.inputs import kind_of
from suture.pipeline.validate.options import ValidateOptions
from suture.pipeline.validate.results import AssetReport
from suture.pipeline.validate.selection import Selection
from suture.pipeline.validate.subject import Subject, Tools, clock


def _unreadable(path: Path, kind: str | None, problem: str) -> AssetReport:
    return AssetReport(input=str(path), kind=kind, readable=False, rules=(), findings=(), errors=0,
                       warnings=0, infos=0, failed_rules=(), problem=problem)  # fmt: skip


def _problem_of(path: Path) -> str:
    if not path.exists():
        return "no such file"
    if path.is_dir():
        return "not a suture asset (no asset.usda)"
    return f"unsupported format '{path.suffix or path.name}'"


class Pending:
    """An input whose rules ran but for those collecting background work (the Khronos validator's
    answers), the last rules, fixes and pictures: ``finish()`` makes its report. Beginning the next
    input before finishing this one keeps the validator busy while this process works."""

    def __init__(self, s: Subject, selection: Selection, rules: list) -> None:
        self.s, self.selection, self.rules = s, selection, rules
        self.found: dict[str, list[Finding]] = {}
        self.seconds: dict[str, float] = {}  # per rule (and "(open)"), wall
        self.cpu: dict[str, float] = {}  # the same, CPU time of the thread running it (and of
        # the background work it queued: the exporter thread's, ``Subject.background``), only
        # with ``subject.measure_cpu``

    def ready(self) -> bool:
        """Whether its background work is done (``finish`` waits for nothing)."""
        return self.s.ready()

    def timed(self, key: str, t0: float, c0: float) -> None:
        t1, c1 = clock()
        self.seconds[key] = self.seconds.get(key, 0.0) + t1 - t0
        if subject.CPU_SECONDS:
            self.cpu[key] = self.cpu.get(key, 0.0) + c1 - c0

    def run(self, rule) -> None:
        s = self.s
        t0, c0 = clock()
        try:
            issues = list(rule.check(s))
        except InputError as e:
            issues = [Issue(f"cannot check: {e.problem}", e.path or "", "unreadable")]
        except (TypeError, ValueError, Tf.ErrorException) as e:
            # a value of an unregistered type or wrong shape, a relationship authored as an
            # attribute: the input's data, reported as the rule's finding
            detail = (
                tf_problem(e) if isinstance(e, Tf.ErrorException) else f"{type(e).__name__}: {e}"
            )
            problem = f"malformed data ({detail})"
            issues = [Issue(f"cannot check: {problem}", str(s.path), "unreadable")]
        self.timed(rule.id, t0, c0)
        out = self.found.setdefault(rule.id, [])
        for issue in issues:
            f = self.selection.finding(rule, issue, rule.fixer is not None)
            if f is not None:
                out.append(f)

    def finish(self) -> AssetReport:
        s = self.s
        try:
            for rule in self.rules:
                if rule.start is not None and not rule.last:
                    self.run(rule)
            for rule in self.rules:
                if rule.last and rule.applies(s):
                    self.run(rule)
        finally:
            s.close()
        for key, (wall, cpu) in s.background.items():
            self.seconds[key] = self.seconds.get(key, 0.0) + wall
            if subject.CPU_SECONDS:
                self.cpu[key] = self.cpu.get(key, 0.0) + cpu
        ran = [r for r in self.rules if r.id in self.found]  # registry order
        findings = [f for r in ran for f in self.found[r.id]]
        changes, fix_layer = _fix(s, ran, findings) if s.options.fix else ((), None)
        if s.options.pictures:
            with captured():
                _pictures(s)
        errors = sum(f.severity == "error" for f in findings)
        return AssetReport(
            input=str(s.path), kind=s.kind, readable=True, rules=tuple(r.id for r in ran),
            findings=tuple(findings), errors=errors,
            warnings=sum(f.severity == "warning" for f in findings),
            infos=sum(f.severity == "info" for f in findings),
            failed_rules=tuple(r.id for r in ran if any(f.severity == "error" for f in self.found[r.id])),
            fixes=tuple(changes), file=str(s.file), fix_layer=fix_layer, golden=s.notes.get("golden"),
            pictures=s.pictures, seconds=self.seconds, cpu_seconds=self.cpu,
        )  # fmt: skip


def begin_input(
    path: Path, key: str, options: ValidateOptions, tools: Tools, selection: Selection
) -> Pending | AssetReport:
    """Opens one input, queues its background work and runs its rules but those that collect it
    and the last ones; an input that cannot be read is its report at once. ``key`` names its
    golden image."""
    path = Path(path)
    kind = kind_of(path) if path.exists() else None
    if kind is None:
        return _unreadable(path, kind, _problem_of(path))
    s = Subject(path, kind, key, options, tools)
    chosen = selection.rules()
    s.selected = {r.id for r in chosen}
    pending = Pending(s, selection, [])
    with captured() as posted:
        early = [
            r for r in chosen if r.early and r.start is not None and not r.last and r.applies(s)
        ]
        for rule in early:  # before the model is read: the validator works while this process does
            t0, c0 = clock()
            rule.start(s)
            pending.timed(rule.id, t0, c0)
        t0, c0 = clock()
        try:
            s.open()
        except InputError as e:
            s.close()
            return _unreadable(path, kind, e.problem)
        rules = pending.rules = [r for r in chosen if r.last or r.applies(s)]
        pending.timed("(open)", t0, c0)
        for rule in rules:
            if rule.start is not None and not rule.last and rule not in early:
                t0, c0 = clock()
                rule.start(s)
                pending.timed(rule.id, t0, c0)
        for rule in rules:
            if rule.start is None and not rule.last:
                pending.run(rule)
    s.diagnostics += [d for d in posted if d not in s.diagnostics]
    return pending


def validate_input(
    path: Path, key: str, options: ValidateOptions, tools: Tools, selection: Selection
) -> AssetReport:
    """The report of one input; ``key`` names its golden image."""
    begun = begin_input(path, key, options, tools, selection)
    return begun.finish() if isinstance(begun, Pending) else begun


def _fix(s: Subject, ran: list, findings: list[Finding]):
    """The fixers' changes of the findings; applied into the fix layer unless dry_run."""
    if s.kind != "usd":
        return (), None
    planned, seen = [], set()
    for rule in ran:
        mine = [f for f in findings if f.rule == rule.id]
        if rule.fixer is None or not mine:
            continue
        for change, apply in rule.fixer(s, mine):
            if (change.location, change.change) not in seen:  # two rules, one fix
                seen.add((change.location, change.change))
                planned.append((change, apply))
    if not planned or s.options.dry_run:
        return tuple(c for c, _ in planned), None
    layer = FixLayer(s, s.options.force)
    with captured():
        for _, apply in planned:
            apply(layer)
        written = layer.save()
    return tuple(c for c, _ in planned), str(written)


def _pictures(s: Subject) -> None:
    """The thumbnail, cluster preview, influence map and seam heat map of what the input has."""
    if s.kind == "usd" and s.asset is None:
        return
    try:
        s.pictures["thumbnail"] = pictures.png(s.tools.render(s.file, pictures.THUMBNAIL, 4))
    except InputError:
        return
    preview = pictures.cluster_preview(s.asset)
    if preview is not None:
        s.pictures["clusters"] = pictures.png(preview, srgb=False)
    if s.stage is not None and any(
        "SutureCageBindingAPI" in p.GetAppliedSchemas() and p.HasAttribute("primvars:displayColor")
        for p in s.stage.Traverse()
    ):
        image = s.tools.render(s.file, pictures.THUMBNAIL, 4, aov="albedo")
        s.pictures["influence"] = pictures.png(image, srgb=False)
    measured = s.notes.get("seam-errors", {})
    if measured:
        key = max(measured, key=lambda k: k[1])  # the continuity map's where there is one
        s.pictures["seams"] = pictures.png(pictures.seam_heat_map(*measured[key]), srgb=False)
