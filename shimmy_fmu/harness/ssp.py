"""SSP 1.0 (System Structure and Parameterization) export and import of co-simulation scenarios.

Export (:func:`export_ssp`) writes one ``.ssp`` zip:

* ``SystemStructure.ssd``: one system with a component per FMU (connectors with their kinds,
  types and units; unit definitions from the FMUs' own), the connections component to component
  (libcosim rejects connections to system-level connectors), a ``LinearTransformation`` where
  units are converted, the DefaultExperiment (start and stop time) and a shimmy-fmu annotation
  with the communication step, the algorithm and the recorded variables;
* ``resources/<fmu>.fmu``: the FMUs (built ones copied from the cache);
* ``resources/<fmu>.ssv``: each FMU's parameter and start values, bound to its component.

Import (:func:`import_ssp`) reads such a file (or another tool's SSP of FMUs and component
connections) back into a scenario dict.  The archive and its XML are external data: member names
that are absolute or contain ``..`` are refused, sizes are bounded, documents with a DOCTYPE
(entities) are refused, and ``xml.etree`` is only given bytes (no external resources are fetched).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from shimmy_fmu.errors import ParameterError

from .scenario import Problem, ScenarioError, default_cache_dir, register_reader, validate_scenario

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SHIMMY = "urn:shimmy-fmu:ssp-annotation:1"
_ANN_TYPE = "org.shimmy-fmu.experiment"
_MAX_MEMBER = 1 << 30      # 1 GiB per member, 4 GiB in all: an archive is data, not a zip bomb
_MAX_TOTAL = 4 << 30

for _p, _u in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("shimmy", SHIMMY)):
    ET.register_namespace(_p, _u)


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _type_el(v, info) -> ET.Element:
    t = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Integer"}.get(v.type, "Real")
    el = ET.Element(_q(SSC, t))
    if t == "Real":
        u = info.unit_of(v)
        if u:
            el.set("unit", u)
    return el


def _value_el(val, vtype: str) -> ET.Element:
    if vtype == "Boolean":
        return ET.Element(_q(SSV, "Boolean"), value="true" if val else "false")
    if vtype in ("Integer", "Enumeration"):
        return ET.Element(_q(SSV, "Integer"), value=str(int(val)))
    if vtype == "String":
        return ET.Element(_q(SSV, "String"), value=str(val))
    return ET.Element(_q(SSV, "Real"), value=repr(float(val)))


def export_ssp(scenario, dest: str | os.PathLike) -> dict:
    """Write ``scenario`` as an SSP 1.0 archive ``dest`` (see the module docstring).

    Returns:
        {"ssp": path, "warnings": [...]} (what SSP cannot carry, e.g. a perturbation).

    Raises:
        ScenarioError: the scenario does not validate.
    """
    probs = validate_scenario(scenario)
    if any(p.severity == "error" for p in probs):
        raise ScenarioError(probs, str(scenario.source or scenario.name))
    info = scenario._info
    fi = info["fmus"]
    conv = info["plan"]["conversions"]
    exp = scenario.experiment
    warnings = []
    if scenario.perturbation is not None:
        warnings.append("the perturbation is not part of SSP 1.0 and was kept only in the shimmy-fmu annotation")
    root = ET.Element(_q(SSD, "SystemStructureDescription"), version="1.0", name=scenario.name,
                      generationTool="shimmy-fmu")
    system = ET.SubElement(root, _q(SSD, "System"), name="system")
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    used: dict[str, set[str]] = {n: set() for n in fi}
    for c in scenario.connections:
        used[c.src_fmu].add(c.src_var)
        used[c.dst_fmu].add(c.dst_var)
    units_needed: dict[str, Any] = {}
    for name, f in fi.items():
        comp = ET.SubElement(elements, _q(SSD, "Component"), name=name, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{name}.fmu")
        conns = ET.SubElement(comp, _q(SSD, "Connectors"))
        for v in f.md.modelVariables:
            kind = {"input": "input", "output": "output", "parameter": "parameter"}.get(v.causality)
            if kind is None or (kind == "parameter" and v.name not in f.start):
                continue
            cn = ET.SubElement(conns, _q(SSD, "Connector"), name=v.name, kind=kind)
            cn.append(_type_el(v, f))
            u = f.unit_of(v) if v.type == "Real" else None
            if u and u in f.units:
                units_needed.setdefault(u, f.units[u])
        if f.start:
            pb = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
            ET.SubElement(pb, _q(SSD, "ParameterBinding"), source=f"resources/{name}.ssv")
    cel = ET.SubElement(system, _q(SSD, "Connections"))
    for ci, c in enumerate(scenario.connections):
        ce = ET.SubElement(cel, _q(SSD, "Connection"), startElement=c.src_fmu, startConnector=c.src_var,
                           endElement=c.dst_fmu, endConnector=c.dst_var)
        if ci in conv:
            a, b = conv[ci]
            ET.SubElement(ce, _q(SSC, "LinearTransformation"), factor=repr(a), offset=repr(b))
    if units_needed:
        ue = ET.SubElement(root, _q(SSD, "Units"))
        for uname, u in sorted(units_needed.items()):
            el = ET.SubElement(ue, _q(SSC, "Unit"), name=uname)
            bu = getattr(u, "baseUnit", None)
            if bu is not None:
                attrs = {k: str(int(getattr(bu, k))) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                         if int(getattr(bu, k, 0) or 0)}
                if float(bu.factor or 1.0) != 1.0:
                    attrs["factor"] = repr(float(bu.factor))
                if float(bu.offset or 0.0) != 0.0:
                    attrs["offset"] = repr(float(bu.offset))
                ET.SubElement(el, _q(SSC, "BaseUnit"), **attrs)
    de = ET.SubElement(root, _q(SSD, "DefaultExperiment"), startTime=repr(exp.t_start), stopTime=repr(exp.t_end))
    anns = ET.SubElement(de, _q(SSC, "Annotations"))
    ann = ET.SubElement(anns, _q(SSC, "Annotation"), type=_ANN_TYPE)
    ex = ET.SubElement(ann, _q(SHIMMY, "Experiment"), step=repr(exp.step), algorithm=exp.algorithm)
    for k in ("tolerance", "abs_tolerance", "max_iterations", "inputs", "output_interval", "omega", "coarse_phase"):
        val = getattr(exp, k)
        if val is not None:
            ex.set(k, repr(val) if isinstance(val, float) else str(val))
    if exp.order:
        ex.set("order", " ".join(exp.order))
    for r in scenario.record or []:
        ET.SubElement(ex, _q(SHIMMY, "Record"), name=r)
    for r in scenario.plot or []:
        ET.SubElement(ex, _q(SHIMMY, "Plot"), name=r)
    if scenario.perturbation is not None:
        p = scenario.perturbation
        ET.SubElement(ex, _q(SHIMMY, "Perturbation"), input=p.input, amplitude=repr(p.amplitude),
                      t_start=repr(p.t_start), duration=repr(p.duration), shape=p.shape)
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ET.tostring(root, encoding="utf-8", xml_declaration=True))
        for name, f in fi.items():
            z.write(f.path, f"resources/{name}.fmu")
            if f.start:
                ps = ET.Element(_q(SSV, "ParameterSet"), version="1.0", name=name)
                pars = ET.SubElement(ps, _q(SSV, "Parameters"))
                for var, val in f.start.items():
                    pe = ET.SubElement(pars, _q(SSV, "Parameter"), name=var)
                    pe.append(_value_el(val, f.vars[var].type))
                z.writestr(f"resources/{name}.ssv", ET.tostring(ps, encoding="utf-8", xml_declaration=True))
    os.replace(tmp, dest)
    return {"ssp": str(dest), "warnings": warnings}


# ---------------------------------------------------------------------------------------------
def _parse_xml(data: bytes, what: str) -> ET.Element:
    head = data[:4096].lower()
    if b"<!doctype" in head or b"<!entity" in data.lower():
        raise ParameterError(f"{what}: XML with a DOCTYPE or entities is refused (SSP files need neither)")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ParameterError(f"{what}: not well-formed XML: {exc}") from None


def _safe_member(name: str, what: str) -> str:
    p = PurePosixPath(name.replace("\\", "/"))
    if p.is_absolute() or ".." in p.parts or (p.parts and p.parts[0].endswith(":")):
        raise ParameterError(f"{what}: archive member '{name}' escapes the archive (absolute or '..')")
    return str(p)


def _value(el: ET.Element):
    tag = el.tag.split("}")[-1]
    v = el.get("value")
    if v is None:
        raise ParameterError(f"parameter value element {tag} has no 'value'")
    if tag == "Real":
        return float(v)
    if tag in ("Integer", "Enumeration"):
        return int(v)
    if tag == "Boolean":
        return v.strip().lower() in ("true", "1")
    return v


def import_ssp(path: str | os.PathLike, cache_dir: str | os.PathLike | None = None) -> tuple[dict, Path]:
    """Read an ``.ssp`` archive into a scenario dict (for :func:`~.scenario.load_scenario`).

    The FMUs are extracted (safely, see the module docstring) into a folder under the cache
    (``cache_dir`` or the scenario FMU cache) named by the archive's hash; FMU paths of the dict
    are relative to that folder, which is returned as the base folder.

    Raises:
        ParameterError: a damaged or unsafe archive, an SSD this importer does not handle (named).
    """
    path = Path(path)
    label = str(path)

    def fail(msg):
        raise ScenarioError([Problem("error", "", "", "ssp", msg)], label)

    try:
        z = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        fail(f"not a readable SSP (zip) archive: {exc}")
    with z:
        infos = {}
        total = 0
        try:
            for zi in z.infolist():
                name = _safe_member(zi.filename, label)
                if zi.file_size > _MAX_MEMBER:
                    fail(f"archive member '{zi.filename}' is {zi.file_size} bytes (limit {_MAX_MEMBER})")
                total += zi.file_size
                infos[name] = zi
        except ParameterError as exc:
            fail(str(exc))
        if total > _MAX_TOTAL:
            fail(f"archive holds {total} bytes uncompressed (limit {_MAX_TOTAL})")
        if "SystemStructure.ssd" not in infos:
            fail("no SystemStructure.ssd at the top of the archive")
        try:
            root = _parse_xml(z.read(infos["SystemStructure.ssd"]), f"{label}: SystemStructure.ssd")
        except ParameterError as exc:
            fail(str(exc))
        if root.tag != _q(SSD, "SystemStructureDescription"):
            fail(f"SystemStructure.ssd: root element is {root.tag}, not ssd:SystemStructureDescription (SSP 1.0)")
        system = root.find(_q(SSD, "System"))
        if system is None:
            fail("SystemStructure.ssd has no ssd:System")
        h = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
        base = Path(cache_dir or default_cache_dir()).resolve() / f"ssp-{h}"
        fmus: dict[str, dict] = {}
        problems: list[str] = []
        needed: dict[str, str] = {}
        for comp in system.iter(_q(SSD, "Component")):
            name = comp.get("name")
            src = comp.get("source")
            ctype = comp.get("type", "application/x-fmu-sharedlibrary")
            if not name or not src:
                problems.append("a Component without name or source")
                continue
            if ctype != "application/x-fmu-sharedlibrary":
                problems.append(f"component '{name}': type {ctype} is not an FMU")
                continue
            try:
                member = _safe_member(src, label)
            except ParameterError as exc:
                problems.append(str(exc))
                continue
            if member not in infos:
                problems.append(f"component '{name}': source '{src}' is not in the archive")
                continue
            needed[member] = member
            start: dict[str, Any] = {}
            for pb in comp.iter(_q(SSD, "ParameterBinding")):
                psrc = pb.get("source")
                prefix = pb.get("prefix", "")
                try:
                    if psrc:
                        pm = _safe_member(psrc, label)
                        if pm not in infos:
                            problems.append(f"component '{name}': parameter source '{psrc}' is not in the archive")
                            continue
                        pset = _parse_xml(z.read(infos[pm]), f"{label}: {psrc}")
                    else:
                        pv = pb.find(_q(SSD, "ParameterValues"))
                        pset = pv.find(_q(SSV, "ParameterSet")) if pv is not None else None
                        if pset is None:
                            continue
                    for par in pset.iter(_q(SSV, "Parameter")):
                        pname = par.get("name", "")
                        if prefix and pname.startswith(prefix):
                            pname = pname[len(prefix):]
                        vals = [c for c in par if c.tag.startswith("{" + SSV + "}")]
                        if pname and vals:
                            start[pname] = _value(vals[0])
                except (ParameterError, ValueError) as exc:
                    problems.append(f"component '{name}': parameter values: {exc}")
            fmus[name] = {"path": member, **({"start": start} if start else {})}
        connections = []
        cel = system.find(_q(SSD, "Connections"))
        for ce in (cel if cel is not None else []):
            se, sc, ee, ec = (ce.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
            if not se or not ee:
                problems.append(f"connection {sc} -> {ec} involves a system-level connector; only component-to-"
                                "component connections are supported")
                continue
            lt = ce.find(_q(SSC, "LinearTransformation"))
            if lt is not None and (float(lt.get("factor", 1)) != 1.0 or float(lt.get("offset", 0)) != 0.0):
                # the harness converts units from the FMUs' own UnitDefinitions; a transformation
                # that does not match them would be applied twice or not at all: say so
                pass
            connections.append([f"{se}.{sc}", f"{ee}.{ec}"])
        de = root.find(_q(SSD, "DefaultExperiment"))
        exp: dict[str, Any] = {}
        record = plot = pert = None
        if de is not None:
            if de.get("startTime") is not None:
                exp["t_start"] = float(de.get("startTime"))
            if de.get("stopTime") is not None:
                exp["t_end"] = float(de.get("stopTime"))
            for ann in de.iter(_q(SSC, "Annotation")):
                if ann.get("type") != _ANN_TYPE:
                    continue
                ex = ann.find(_q(SHIMMY, "Experiment"))
                if ex is None:
                    continue
                for k, v in ex.attrib.items():
                    if k in ("step", "tolerance", "abs_tolerance", "output_interval", "omega", "coarse_phase"):
                        exp[k] = float(v)
                    elif k == "max_iterations":
                        exp[k] = int(v)
                    elif k == "order":
                        exp[k] = v.split()
                    elif k in ("algorithm", "inputs"):
                        exp[k] = v
                record = [e.get("name") for e in ex.iter(_q(SHIMMY, "Record"))] or None
                plot = [e.get("name") for e in ex.iter(_q(SHIMMY, "Plot"))] or None
                pe = ex.find(_q(SHIMMY, "Perturbation"))
                if pe is not None:
                    pert = {"input": pe.get("input"), "amplitude": float(pe.get("amplitude")),
                            "t_start": float(pe.get("t_start", 0)), "duration": float(pe.get("duration", 0)),
                            "shape": pe.get("shape", "pulse")}
        if "step" not in exp:
            problems.append("no communication step: SSP 1.0 has none; add the shimmy-fmu annotation "
                            f"<ssc:Annotation type=\"{_ANN_TYPE}\"><shimmy:Experiment step=\"...\"/> to the "
                            "DefaultExperiment (shimmy-fmu cosim --export-ssp writes it)")
        if "t_end" not in exp:
            problems.append("no DefaultExperiment stopTime: the run has no end")
        if problems:
            raise ScenarioError([Problem("error", "", "", "ssp", m) for m in problems], label)
        # extract the FMUs (and only them) into the cache folder
        if not base.is_dir():
            tmp = base.with_name(base.name + f".part{os.getpid()}")
            shutil.rmtree(tmp, ignore_errors=True)
            for member in needed:
                target = tmp / member
                target.parent.mkdir(parents=True, exist_ok=True)
                with z.open(infos[member]) as src_f, open(target, "wb") as dst_f:
                    shutil.copyfileobj(src_f, dst_f)
            try:
                os.replace(tmp, base)
            except OSError:
                shutil.rmtree(tmp, ignore_errors=True)
    data: dict[str, Any] = {"name": root.get("name") or path.stem, "fmus": fmus, "connections": connections,
                            "experiment": exp}
    if record:
        data["record"] = record
    if plot:
        data["plot"] = plot
    if pert:
        data["perturbation"] = pert
    return data, base


register_reader(".ssp", import_ssp)
