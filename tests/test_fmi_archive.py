"""Files that are not usable FMI 2.0 co-simulation FMUs each give a clear, typed error, and the
private extraction folder never outlives the error (nor is anything written outside it)."""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim.errors import CosimError
from cosim.fmi import FmuBlock, FmuCallError, FmuError, FmuFileError, FmuUnsupportedError, FmuVariableError
from cosim.fmi.export import export_fmu

DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="m" guid="{{0}}" variableNamingConvention="structured">
  {interface}
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""
COSIMULATION = '<CoSimulation modelIdentifier="m"/>'
MODEL_EXCHANGE = '<ModelExchange modelIdentifier="m"/>'


@pytest.fixture(autouse=True)
def private_tempdir(tmp_path, monkeypatch) -> Path:
    """Extraction folders go to a folder of this test only, so that leftovers can be counted."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def make_zip(path: Path, entries: dict[str, str]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, text in entries.items():
            archive.writestr(name, text)
    return path


def fmu_with(tmp_path: Path, version: str = "2.0", interface: str = COSIMULATION, **extra: str) -> Path:
    return make_zip(
        tmp_path / "model.fmu",
        {"modelDescription.xml": DESCRIPTION.format(version=version, interface=interface), **extra},
    )


def assert_refused(path: Path, private_tempdir: Path, error: type, words: str, **options) -> None:
    with pytest.raises(error, match=words) as info:
        FmuBlock("plant", path, **options)
    assert isinstance(info.value, CosimError)
    assert str(path) in str(info.value) and "instance 'plant'" in str(info.value)
    assert list(private_tempdir.iterdir()) == [], "the extraction folder was not removed"


def test_missing_file(tmp_path, private_tempdir):
    assert_refused(tmp_path / "absent.fmu", private_tempdir, FmuFileError, "no such file")


def test_file_that_is_no_zip(tmp_path, private_tempdir):
    path = tmp_path / "text.fmu"
    path.write_text("not an archive")
    assert_refused(path, private_tempdir, FmuFileError, "not a zip archive")


def test_zip_without_model_description(tmp_path, private_tempdir):
    path = make_zip(tmp_path / "empty.fmu", {"resources/readme.txt": "nothing"})
    assert_refused(path, private_tempdir, FmuFileError, "no modelDescription.xml")


def test_model_description_that_is_not_xml(tmp_path, private_tempdir):
    path = make_zip(tmp_path / "broken.fmu", {"modelDescription.xml": "<fmiModelDescription"})
    assert_refused(path, private_tempdir, FmuFileError, "not valid XML")


@pytest.mark.parametrize("version", ["4.0", "0.9"])
def test_fmi_versions_other_than_1_2_3(tmp_path, private_tempdir, version):
    assert_refused(
        fmu_with(tmp_path, version=version),
        private_tempdir,
        FmuFileError,
        f"FMI version '{version}' is not supported \\(FMI 1.0, 2.0 and 3.0 are\\)",
    )


def test_co_simulation_asked_of_a_model_exchange_only_fmu(tmp_path, private_tempdir):
    assert_refused(
        fmu_with(tmp_path, interface=MODEL_EXCHANGE),
        private_tempdir,
        FmuUnsupportedError,
        "kind 'cs' asked for, but the FMU has only model exchange",
        kind="cs",
    )


def test_neither_interface(tmp_path, private_tempdir):
    assert_refused(
        fmu_with(tmp_path, interface=""),
        private_tempdir,
        FmuUnsupportedError,
        "neither a co-simulation nor a model-exchange interface",
    )


def test_unknown_kind_and_feedthrough(tmp_path, private_tempdir):
    assert_refused(fmu_with(tmp_path), private_tempdir, FmuError, "kind must be one of auto, cs, me", kind="both")
    assert_refused(
        fmu_with(tmp_path),
        private_tempdir,
        FmuError,
        "feedthrough must be one of declared, none, all",
        feedthrough="some",
    )


def test_missing_binary_for_this_platform(tmp_path, private_tempdir):
    assert_refused(fmu_with(tmp_path), private_tempdir, FmuFileError, "no binary .*binaries/linux64/m.so")


@pytest.mark.parametrize(
    "entry",
    [
        "/tmp/cosim_evil_absolute.txt",
        "../cosim_evil_parent.txt",
        "resources/../../cosim_evil_deep.txt",
        "C:/cosim_evil_drive.txt",
    ],
)
def test_archive_entries_outside_the_folder_are_refused(tmp_path, private_tempdir, entry):
    path = fmu_with(tmp_path, **{entry: "evil"})
    assert_refused(path, private_tempdir, FmuFileError, "absolute paths or '..' are refused")
    name = Path(entry).name
    for place in (tmp_path, private_tempdir, Path("/tmp"), Path.cwd()):
        assert not (place / name).exists(), f"{name} was written to {place}"


def test_a_variable_the_diagram_needs_is_missing(tmp_path, private_tempdir):
    path = export_fmu("cosim.library:Integrator", tmp_path / "Integrator.fmu", {"x0": 0.0})
    block = FmuBlock("plant", path)
    try:
        with pytest.raises(FmuVariableError, match=r"instance 'plant'.*no input variable\(s\) tau\[1\], tau\[2\]"):
            block.check_ports({"u": 1, "tau": 8}, {"y": 1})
    finally:
        block.terminate()
    assert list(private_tempdir.iterdir()) == []


def test_a_failing_instantiation_is_a_call_error_and_cleans_up(tmp_path, private_tempdir):
    """An exported FMU whose block spec names a class that does not exist: fmi2Instantiate fails."""
    good = export_fmu("cosim.library:Integrator", tmp_path / "Integrator.fmu")
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/block_spec.txt":
                data = b"{'target': 'cosim.library:NoSuchBlock', 'arguments': {}}\n"
            dst.writestr(item, data)
    with pytest.raises(FmuCallError, match="fmi2Instantiate failed.*NoSuchBlock") as info:
        FmuBlock("plant", bad)
    assert info.value.call == "fmi2Instantiate"
    assert list(private_tempdir.iterdir()) == []


def test_a_working_fmu_leaves_no_folder_behind(tmp_path, private_tempdir):
    block = FmuBlock("plant", export_fmu("cosim.library:Integrator", tmp_path / "Integrator.fmu"))
    assert len(list(private_tempdir.iterdir())) == 1
    block.initialize(0.0)
    block.terminate()
    assert list(private_tempdir.iterdir()) == []
