"""The drives' object dictionaries as CANopen EDS files (`can_bus/eds/<kind>.eds`), written
with the canopen library, so that CANopen tools (and canopen's own SDO client) know every
object the emulated drives serve.

One file per drive kind (crawler, sea, roll), taken from the kind's first drive: its
node-specific defaults (the COB-IDs of 0x1014, 0x1400, 0x1800) are that node's. Data types
are the dictionary's, which the SDO server (can_bus.sdo) puts on the wire: the CiA 301/402
types of the integer objects (0x6040 Controlword UNSIGNED16, 0x6060 Modes of operation
INTEGER8, every record's sub-index 0 UNSIGNED8, ...), the SI quantities as REAL32. Object
names are the dictionary's; records take the DBC's object names (dbc.SDO_OBJECTS).
`python -m can_bus eds` regenerates the files; a test checks the committed ones are what
the drives serve.

The host reads them back as a CANopen master does (read_eds: canopen's ObjectDictionary,
parsed from the file): it encodes its SDO writes by the types the EDS declares.
"""
from __future__ import annotations

import functools
from collections import defaultdict
from pathlib import Path

from canopen import objectdictionary as cod

from can_bus import dbc
from can_bus.drives import DriveKind, drives
from can_bus.od import DATA_TYPES, Entry

EDS_DIR = Path(__file__).resolve().parent / "eds"


def drive_od(kind: DriveKind) -> cod.ObjectDictionary:
    """canopen's object dictionary of a drive of this kind, from the emulated drive's."""
    from can_bus.cia402 import DriveNode

    drive = next(d for d in drives() if d.kind is kind)
    node = DriveNode(drive, dbc.build_database())
    by_index: dict[int, list] = defaultdict(list)
    for e in node.od:
        by_index[e.index].append(e)
    od = cod.ObjectDictionary()
    od.device_information.product_name = f"COCrIP emulated {kind.value} drive (CiA 402)"
    od.device_information.vendor_name = "COCrIP-cosim"
    for index, entries in sorted(by_index.items()):
        if len(entries) == 1 and entries[0].sub == 0:
            od.add_object(_variable(entries[0], entries[0].name, index, 0))
            continue
        record = cod.ODRecord(dbc.SDO_OBJECTS.get(index, entries[0].name), index)
        for e in entries:
            record.add_member(_variable(e, e.name, index, e.sub))
        od.add_object(record)
    return od


def _variable(e: Entry, name: str, index: int, sub: int) -> cod.ODVariable:
    v = cod.ODVariable(name, index, sub)
    v.data_type = getattr(cod, e.data_type)       # canopen names its type constants as CiA 301 does
    v.access_type = e.access
    # canopen annotates default/min/max as int, though REAL32 objects hold floats (as its EDS import gives)
    v.default = int(e.value) if e.integer else float(e.value)  # type: ignore[assignment]
    v.unit = e.unit
    if e.minimum is not None:
        v.min = int(e.minimum) if e.integer else float(e.minimum)  # type: ignore[assignment]
    if e.maximum is not None:
        v.max = int(e.maximum) if e.integer else float(e.maximum)  # type: ignore[assignment]
    return v


def eds_text(kind: DriveKind) -> str:
    """The EDS of a drive kind, without the export's time stamps (so that it is stable)."""
    import io

    buf = io.StringIO()
    cod.export_od(drive_od(kind), buf, doc_type="eds")
    keep = [ln for ln in buf.getvalue().splitlines()
            if not ln.startswith(("CreationTime", "CreationDate", "ModificationTime", "ModificationDate"))]
    return "\n".join(keep) + "\n"


def write_eds(out_dir: Path = EDS_DIR) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in DriveKind:
        p = out_dir / f"{kind.value}.eds"
        p.write_text(eds_text(kind))
        paths.append(p)
    return paths


def eds_up_to_date(out_dir: Path = EDS_DIR) -> bool:
    return all((out_dir / f"{k.value}.eds").exists() and (out_dir / f"{k.value}.eds").read_text() == eds_text(k)
               for k in DriveKind)


# canopen's data type constants by their CiA 301 names (the names DATA_TYPES uses)
_TYPE_NAMES = {getattr(cod, name): name for name in DATA_TYPES}


@functools.cache
def read_eds(kind: DriveKind, eds_dir: Path = EDS_DIR) -> cod.ObjectDictionary:
    """canopen's ObjectDictionary of a drive kind, parsed from its EDS file."""
    return cod.import_od(str(eds_dir / f"{kind.value}.eds"))


def eds_data_type(kind: DriveKind, index: int, sub: int) -> str:
    """The CiA 301 data type name (DATA_TYPES) of an object, as the kind's EDS declares it."""
    obj = read_eds(kind)[index]
    var = obj if isinstance(obj, cod.ODVariable) else obj[sub]
    return _TYPE_NAMES[var.data_type]
