"""Loading a system: SSP 1.0 System Structure Description (.ssd) and its
parameter values (.ssv), from a folder or a packaged .ssp archive.

Only loading lives here; stepping is in ``master``, recording in
``observers``.  Every error names the file and the element.
"""
from __future__ import annotations

import zipfile
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..errors import InputError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


@dataclass
class Connector:
    name: str
    kind: str             # input | output | parameter | ...
    type: str             # Real | Integer | Boolean | ...
    unit: str | None


@dataclass
class ComponentSpec:
    name: str
    source: Path | None                 # resolved FMU path
    source_text: str                    # as written in the SSD
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    parameter_files: list[Path] = field(default_factory=list)

    @property
    def interface(self) -> str:
        """Interface name and implementation from the FMU file name:
        ``RearTire.fmu`` -> ("RearTire", "baseline"), ``RearTire_transient.fmu`` -> ("RearTire", "transient")."""
        stem = Path(self.source_text).stem
        base, _, impl = stem.partition("_")
        return base, impl or "baseline"


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str

    def __str__(self):
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class SystemSpec:
    name: str
    path: Path                          # the .ssd file
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    start_time: float | None = None
    stop_time: float | None = None


def default_ssd() -> Path:
    """The shipped system: ssp/SystemStructure.ssd (installed as topfuel.ssp)."""
    return Path(str(resources.files("topfuel.ssp") / "SystemStructure.ssd"))


def _parse_xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except ET.ParseError as exc:
        raise InputError(f"{path}: malformed XML: {exc}") from None


def read_ssv(path: Path) -> dict[str, tuple[float, str | None]]:
    """Parameter values of a .ssv file: name -> (value, unit)."""
    root = _parse_xml(path)
    if root.tag != f"{{{NS['ssv']}}}ParameterSet":
        raise InputError(f"{path}: root element is not ssv:ParameterSet")
    out = {}
    for par in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = par.get("name")
        if not name:
            raise InputError(f"{path}: ssv:Parameter without a name")
        val = None
        for t in TYPES:
            el = par.find(f"ssv:{t}", NS)
            if el is not None:
                raw = el.get("value")
                try:
                    val = (float(raw) if t != "Boolean" else float(raw in ("true", "1"))), el.get("unit")
                except (TypeError, ValueError):
                    raise InputError(f"{path}: parameter {name}: value {raw!r} is not a number") from None
                break
        if val is None:
            raise InputError(f"{path}: parameter {name} has no value element")
        out[name] = val
    return out


def _extract_ssp(path: Path) -> Path:
    from ..fmus.archive import safe_extract

    dest = Path(tempfile.mkdtemp(prefix="topfuel_ssp_"))
    safe_extract(path, dest)
    ssd = dest / "SystemStructure.ssd"
    if not ssd.exists():
        raise InputError(f"{path}: archive has no SystemStructure.ssd")
    return ssd


def load_system(path: str | Path | None = None, fmu_dir: str | Path | None = None) -> SystemSpec:
    """Read an .ssd file or .ssp archive.

    ``fmu_dir``: where to look for component sources when the SSD's own
    relative path does not exist (a source tree's ssp/ with FMUs built to
    ``build/``).
    """
    path = Path(path) if path is not None else default_ssd()
    if not path.exists():
        raise InputError(f"{path}: file not found")
    if path.suffix == ".ssp" or zipfile.is_zipfile(path):
        if not zipfile.is_zipfile(path):
            raise InputError(f"{path}: not a zip archive")
        path = _extract_ssp(path)
    root = _parse_xml(path)
    if root.tag != f"{{{NS['ssd']}}}SystemStructureDescription":
        raise InputError(f"{path}: root element is not ssd:SystemStructureDescription")
    system = root.find("ssd:System", NS)
    if system is None:
        raise InputError(f"{path}: no ssd:System element")
    base = path.parent
    comps: dict[str, ComponentSpec] = {}
    for el in system.iterfind("ssd:Elements/ssd:Component", NS):
        name = el.get("name")
        src = el.get("source") or ""
        if not name:
            raise InputError(f"{path}: ssd:Component without a name")
        if name in comps:
            raise InputError(f"{path}: duplicate component {name}")
        fmu = base / src
        if not fmu.exists() and fmu_dir is not None:
            fmu = Path(fmu_dir) / Path(src).name
        spec = ComponentSpec(name=name, source=fmu, source_text=src)
        for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
            t = next((tt for tt in TYPES if c.find(f"ssc:{tt}", NS) is not None), None)
            unit = c.find(f"ssc:{t}", NS).get("unit") if t else None
            spec.connectors[c.get("name")] = Connector(c.get("name"), c.get("kind"), t or "Real", unit)
        for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            bsrc = b.get("source")
            if bsrc is None:
                continue  # inline values are not used by this project
            ssv = base / bsrc
            spec.parameter_files.append(ssv)
            prefix = b.get("prefix") or ""
            for pname, (val, _unit) in read_ssv(ssv).items():
                if prefix and pname.startswith(prefix):
                    pname = pname[len(prefix):]
                spec.parameters[pname] = val
        comps[name] = spec
    conns = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        conn = Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for elem, con in ((conn.start_element, conn.start_connector), (conn.end_element, conn.end_connector)):
            if elem not in comps:
                raise InputError(f"{path}: connection {conn}: no component {elem!r}")
            if con not in comps[elem].connectors:
                raise InputError(f"{path}: connection {conn}: component {elem} has no connector {con!r}")
        conns.append(conn)
    spec = SystemSpec(name=system.get("name") or root.get("name") or "system", path=path, components=comps, connections=conns)
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        spec.start_time = float(de.get("startTime", 0.0))
        spec.stop_time = float(de.get("stopTime")) if de.get("stopTime") else None
    return spec

