"""The JUnit XML report (Jenkins, GitLab): one testsuite per input, one testcase per rule that ran;
a rule with error findings fails (its findings in the failure's text), warnings and infos go to the
testcase's system-out; an unreadable input is a testsuite with one erroring testcase."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from suture.pipeline.core.staging import atomic_write_text
from suture.pipeline.validate.results import ValidateResult


def junit_xml(result: ValidateResult) -> str:
    root = ET.Element("testsuites", name="suture validate")
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for a in result.assets:
        suite = ET.SubElement(root, "testsuite", name=a.input)
        if not a.readable:
            case = ET.SubElement(
                suite, "testcase", classname="suture.validate", name="read", file=a.input
            )
            ET.SubElement(
                case, "error", message=a.problem or "unreadable", type="unreadable"
            ).text = a.problem
            counts = {"tests": 1, "failures": 0, "errors": 1}
        else:
            for rule in a.rules:
                mine = [f for f in a.findings if f.rule == rule]
                case = ET.SubElement(suite, "testcase", name=rule, file=a.file or a.input,
                                     classname=f"suture.validate.{rule.split('/')[0]}")  # fmt: skip
                errors = [f for f in mine if f.severity == "error"]
                if errors:
                    fail = ET.SubElement(case, "failure", type="error",
                                         message=f"{len(errors)} error{'s' if len(errors) > 1 else ''}: {errors[0].message}")  # fmt: skip
                    fail.text = "\n".join(f.line() for f in errors)
                rest = [f for f in mine if f.severity != "error"]
                if rest:
                    ET.SubElement(case, "system-out").text = "\n".join(f.line() for f in rest)
            counts = {"tests": len(a.rules), "failures": len(a.failed_rules), "errors": 0}
        for k, v in counts.items():
            suite.set(k, str(v))
            totals[k] += v
    for k, v in totals.items():
        root.set(k, str(v))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(result: ValidateResult, path: Path) -> None:
    atomic_write_text(Path(path), junit_xml(result))
