"""import-linter contract of suture's stages (``lint-imports`` loads it; see pyproject.toml).

Under ``container`` (suture.pipeline) every child but the ``shared`` ones (core) is a stage: a package
whose ``entry`` module (``stage``) runs it on an asset, the rest being its library, or a single module
that is both. Across stages:

* a library module imports another stage only through that stage's package (its ``__init__``, the
  public API), never a submodule and never an entry point;
* an entry point may also import another stage's entry point (orchestrators compose stages);
* nobody imports another stage's underscore names;
* within a stage, the library does not import its own entry point.
"""

from __future__ import annotations

import re

from importlinter import Contract, ContractCheck, fields, output

_FROM = re.compile(r"^\s*from\s+(\S+)\s+import\s+\(?([^)#]*)")


def _from_import(line: str) -> tuple[str, list[str]] | None:
    """(module, names) of a ``from module import names`` line, else None."""
    m = _FROM.match(line)
    if not m:
        return None
    return m.group(1), [p.split(" as ")[0].strip() for p in m.group(2).split(",") if p.strip()]


class StageApiContract(Contract):
    type_name = "stage_api"

    container = fields.StringField()
    shared = fields.ListField(subfield=fields.StringField())
    entry = fields.StringField()

    def check(self, graph, verbose: bool) -> ContractCheck:
        container, entry = str(self.container), str(self.entry)
        shared = {f"{container}.{s}" for s in self.shared}
        stages = sorted(m for m in graph.find_children(container) if m not in shared)

        def stage_of(module: str) -> str | None:
            for s in stages:
                if module == s or module.startswith(s + "."):
                    return s
            return None

        def is_entry(module: str, stage: str) -> bool:
            return (
                module == stage and not graph.find_children(stage) or module == f"{stage}.{entry}"
            )

        problems = []
        for importer in sorted(graph.find_descendants(container)):
            a = stage_of(importer)
            if a is None:
                continue
            for imported in sorted(graph.find_modules_directly_imported_by(importer)):
                b = stage_of(imported)
                if b is None:
                    continue
                details = graph.get_import_details(importer=importer, imported=imported)
                where = [f"{importer}:{d['line_number']}" for d in details]
                if b == a:
                    if imported == f"{a}.{entry}" and not is_entry(importer, a):
                        problems.append(
                            f"{where[0]} the library of {a} imports its entry point {imported}"
                        )
                    continue
                allowed = {b} | ({f"{b}.{entry}"} if is_entry(importer, a) else set())
                if imported not in allowed:
                    problems.append(
                        f"{where[0]} imports {imported}: another stage is used through {b} (its package API)"
                        + (f" or {b}.{entry}" if is_entry(importer, a) else "")
                    )
                for d in details:
                    parsed = _from_import(d["line_contents"])
                    if parsed is None or stage_of(parsed[0]) != b:
                        continue  # names of another module (e.g. the container's __version__)
                    private = [n for n in parsed[1] if n.startswith("_")]
                    if private:
                        problems.append(
                            f"{importer}:{d['line_number']} imports {', '.join(private)} of {imported}: "
                            "an underscore name of another stage"
                        )
        return ContractCheck(kept=not problems, metadata={"problems": problems})

    def render_broken_contract(self, check: ContractCheck) -> None:
        for p in check.metadata["problems"]:
            output.print_error(p, bold=False)
            output.new_line()
