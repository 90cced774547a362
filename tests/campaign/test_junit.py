"""``rigctl bench antiskid --junit FILE``: JUnit XML that the schema CI systems read accepts, one testcase per
cell × controller, failures carrying the cell's figures; ``--json`` and the exit codes as before."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import xmlschema

import rigctl.campaign.bench as bench
from rigctl.campaign.results import junit_xml
from rigctl.cli.main import main

XSD = Path(__file__).resolve().parents[1] / "data" / "junit.xsd"
CELLS = [
    bench.BenchCell("mu0.4 50km/h 16t", 50.0, 16.0, 0.4),
    bench.BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14),
]
ARGS = ["bench", "antiskid", "--plant", "model", "--jobs", "1"]


@pytest.fixture(scope="module")
def schema() -> xmlschema.XMLSchema:
    return xmlschema.XMLSchema(str(XSD))


@pytest.fixture
def two_cells(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench, "bench_cells", lambda which="all", quick=False, programme=None: list(CELLS))


@pytest.mark.usefixtures("two_cells")
def test_junit_validates_and_carries_the_figures(
    tmp_path: Path, schema: xmlschema.XMLSchema, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "reports" / "bench.xml"
    rc = main([*ARGS, "--json", "--controllers", "none,default", "--junit", str(out)])
    assert rc == 0  # `none` fails cells, but only `default` sets the exit code
    data = json.loads(capsys.readouterr().out)  # --json still prints only JSON on stdout
    schema.validate(str(out))
    root = ET.parse(out).getroot()
    suites = {s.get("name"): s for s in root.iter("testsuite")}
    assert set(suites) == {"antiskid.none", "antiskid.default"}
    cases = list(root.iter("testcase"))
    assert len(cases) == 4 == len(data["results"])
    assert root.get("tests") == "4"
    failed = [c for c in cases if c.find("failure") is not None]
    rows = {(r["cell"], r["controller"]): r for r in data["results"]}
    assert root.get("failures") == str(sum(not r["pass"] for r in rows.values())) == str(len(failed))
    assert failed and all(c.get("classname") == "antiskid.none" for c in failed)
    for c in failed:
        r = rows[(c.get("name"), "none")]
        f = c.find("failure")
        assert f is not None and f.text is not None
        assert f"ratio {r['ratio']:.3f}" in f.text and f"wheel lock {r['wheel_lock_s']:.3f} s" in f.text
        assert f"ratio {r['ratio']:.3f} > 1.100" in (f.get("message") or "")


@pytest.mark.usefixtures("two_cells")
def test_junit_with_default_failing_exits_one_and_still_validates(
    tmp_path: Path, schema: xmlschema.XMLSchema, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(bench, "RATIO_LIMIT", 0.5)
    out = tmp_path / "bench.xml"
    assert main([*ARGS, "--controllers", "default", "--junit", str(out)]) == 1
    schema.validate(str(out))
    root = ET.parse(out).getroot()
    assert root.get("failures") == "2"
    assert all("> 0.500" in (f.get("message") or "") for f in root.iter("failure"))


def test_the_schema_rejects_what_ci_readers_reject(schema: xmlschema.XMLSchema) -> None:
    """The validation above can fail: a testcase without a name, or with two outcomes, is not JUnit."""
    r = bench.CellResult("c", "x", 50.0, 12.0, 0.4, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, True)
    good = junit_xml([r], "model")
    assert schema.is_valid(good)
    assert not schema.is_valid(good.replace(' name="c"', ""))
    two = '<testcase name="c" classname="antiskid.x" time="0"><failure type="a"/><error type="b"/></testcase>'
    assert not schema.is_valid(good.replace('<testcase name="c" classname="antiskid.x" time="0.000" />', two))
    assert two not in good and '<testcase name="c" classname="antiskid.x" time="0.000" />' in good
    assert not schema.is_valid(good.replace('tests="1"', 'tests="one"', 1))


def test_crashed_cells_are_errors(schema: xmlschema.XMLSchema) -> None:
    xml = junit_xml([], "stack", errors={("mu0.4 50km/h 12t", "mine"): "ValueError: boom\ntraceback"})
    assert schema.is_valid(xml)
    root = ET.fromstring(xml)
    assert root.get("errors") == "1" and root.find("testsuite/testcase/error") is not None
