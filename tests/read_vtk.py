#!/usr/bin/env python3
"""Check a .pvd series written by sph_diffusion::output against expectations.

Usage: read_vtk.py SERIES.pvd EXPECTED.json

The .pvd is parsed with ElementTree (the VTK wheel has no .pvd reader) and every
member is read with VTK's own vtkXMLUnstructuredGridReader, i.e. the reader ParaView
uses, so this proves the files open in ParaView, not merely that our writer and our
parser agree.

EXPECTED.json:
  {"snapshots": [{"time": 0.0, "file": "s0.vtu",
                  "points": [[x, y, z], ...],
                  "fields": {"T": {"components": 1, "type": "Float64",
                                   "values": [v0, v1, ...]}, ...}}, ...]}
where "values" is flat, point-major (point 0's components, then point 1's, ...), and
"type" is Float64 (the default) or Int64.

Checks: number of snapshots, their times and file names, that VTK reports no error,
number of points, one VTK_VERTEX cell per point, coordinates, and for every field its
presence, type, number of components and values (relative tolerance 1e-12 for Float64,
exact for Int64), and the snapshot's time as the `TimeValue` field data (exact).
Prints a one-line summary; exits 1 with a message on the first mismatch, 2 on a
usage or installation problem.
"""

import json
import math
import os
import sys
import xml.etree.ElementTree as ET

RTOL = 1e-12
VTK_VERTEX = 1
VTK_DOUBLE = 11
# vtkTypeInt64Array is VTK_LONG or VTK_LONG_LONG depending on the platform (or vtkIdType).
VTK_INT64 = {8, 12, 16}


class Mismatch(Exception):
    pass


def close(a, b):
    if a == b:  # also equal infinities
        return True
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= RTOL * max(abs(a), abs(b))


def compare_values(what, got, want):
    if len(got) != len(want):
        raise Mismatch(f"{what}: {len(got)} values, expected {len(want)}")
    for i, (g, w) in enumerate(zip(got, want)):
        if not close(float(g), float(w)):
            raise Mismatch(f"{what}[{i}] = {g!r}, expected {w!r}")


def read_pvd(path):
    root = ET.parse(path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise Mismatch(f"{path}: not a VTKFile of type Collection")
    entries = []
    for ds in root.iter("DataSet"):
        if ds.get("timestep") is None or ds.get("file") is None:
            raise Mismatch(f"{path}: DataSet without timestep or file: {ds.attrib}")
        entries.append((float(ds.get("timestep")), ds.get("file")))
    return entries


def read_vtu(path, vtk):
    if not os.path.isfile(path):
        raise Mismatch(f"{path}: member file does not exist")
    # VTK reports problems (e.g. "Error reading compression header") through its
    # output window and still returns a half-empty data set: capture and fail on them.
    log = vtk["vtkStringOutputWindow"]()
    vtk["vtkOutputWindow"].SetInstance(log)
    reader = vtk["vtkXMLUnstructuredGridReader"]()
    reader.SetFileName(path)
    reader.Update()
    messages = log.GetOutput()
    if reader.GetErrorCode() != 0 or "ERROR" in messages or "Error" in messages:
        raise Mismatch(f"{path}: VTK reader reported an error:\n{messages.strip()}")
    return reader.GetOutput()


def check_snapshot(index, grid, want, vtk_to_numpy):
    where = f"snapshot {index} ({want['file']})"
    points = want["points"]
    n = len(points)
    if grid.GetNumberOfPoints() != n:
        raise Mismatch(f"{where}: {grid.GetNumberOfPoints()} points, expected {n}")
    if grid.GetNumberOfCells() != n:
        raise Mismatch(f"{where}: {grid.GetNumberOfCells()} cells, expected {n}")
    for c in range(n):
        if grid.GetCellType(c) != VTK_VERTEX:
            raise Mismatch(f"{where}: cell {c} has type {grid.GetCellType(c)}, not VTK_VERTEX")
    if n > 0:
        coords = grid.GetPoints().GetData()
        if coords.GetDataType() != VTK_DOUBLE:
            raise Mismatch(f"{where}: coordinates are {coords.GetDataTypeAsString()}, not Float64")
        got = vtk_to_numpy(coords).reshape(-1).tolist()
        compare_values(f"{where} coordinates", got, [x for p in points for x in p])

    point_data = grid.GetPointData()
    for name, field in want["fields"].items():
        array = point_data.GetArray(name)
        if array is None:
            present = [point_data.GetArrayName(i) for i in range(point_data.GetNumberOfArrays())]
            raise Mismatch(f"{where}: no point-data array {name!r} (present: {present})")
        if array.GetNumberOfComponents() != field["components"]:
            raise Mismatch(
                f"{where}: {name!r} has {array.GetNumberOfComponents()} components, "
                f"expected {field['components']}"
            )
        kind = field.get("type", "Float64")
        integer = kind == "Int64"
        if integer and not (array.GetDataType() in VTK_INT64 and array.GetDataTypeSize() == 8):
            raise Mismatch(f"{where}: {name!r} is {array.GetDataTypeAsString()}, not Int64")
        if not integer and array.GetDataType() != VTK_DOUBLE:
            raise Mismatch(f"{where}: {name!r} is {array.GetDataTypeAsString()}, not Float64")
        if array.GetNumberOfTuples() != n:
            raise Mismatch(f"{where}: {name!r} has {array.GetNumberOfTuples()} tuples, expected {n}")
        got = vtk_to_numpy(array).reshape(-1).tolist() if n > 0 else []
        if integer:
            if [int(g) for g in got] != [int(w) for w in field["values"]]:
                raise Mismatch(f"{where}: {name!r} integers differ from those written")
        else:
            compare_values(f"{where} {name!r}", got, field["values"])
    time_value = grid.GetFieldData().GetArray("TimeValue")
    if time_value is None or time_value.GetNumberOfTuples() != 1:
        raise Mismatch(f"{where}: no one-value TimeValue field data")
    if time_value.GetValue(0) != float(want["time"]):
        raise Mismatch(f"{where}: TimeValue {time_value.GetValue(0)!r}, expected {want['time']!r}")
    extra = point_data.GetNumberOfArrays() - len(want["fields"])
    if extra != 0:
        raise Mismatch(f"{where}: {point_data.GetNumberOfArrays()} point-data arrays, "
                       f"expected {len(want['fields'])}")
    return n


def check(pvd_path, json_path, vtk, vtk_to_numpy):
    with open(json_path) as f:
        expected = json.load(f)["snapshots"]
    entries = read_pvd(pvd_path)
    if len(entries) != len(expected):
        raise Mismatch(f"{pvd_path}: {len(entries)} snapshots, expected {len(expected)}")
    base = os.path.dirname(os.path.abspath(pvd_path))
    total_points = 0
    for i, ((time, file), want) in enumerate(zip(entries, expected)):
        if file != want["file"]:
            raise Mismatch(f"snapshot {i}: file {file!r}, expected {want['file']!r}")
        if time != float(want["time"]):
            raise Mismatch(f"snapshot {i}: time {time!r}, expected {want['time']!r}")
        grid = read_vtu(os.path.join(base, file), vtk)
        total_points += check_snapshot(i, grid, want, vtk_to_numpy)
    return len(entries), total_points


def main(argv):
    if len(argv) != 3:
        print(f"usage: {argv[0]} SERIES.pvd EXPECTED.json", file=sys.stderr)
        return 2
    try:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkCommonCore import (
            vtkLogger,
            vtkOutputWindow,
            vtkStringOutputWindow,
            vtkVersion,
        )
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    except ImportError as e:
        print(f"read_vtk.py: cannot import VTK/numpy in {sys.executable} ({e}); "
              "install with: python3 -m venv .venv && .venv/bin/pip install vtk numpy",
              file=sys.stderr)
        return 2
    # Errors are collected from the output window and reported once, in the mismatch
    # message; VTK's logger would print each of them to stderr a second time.
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtk = {
        "vtkOutputWindow": vtkOutputWindow,
        "vtkStringOutputWindow": vtkStringOutputWindow,
        "vtkXMLUnstructuredGridReader": vtkXMLUnstructuredGridReader,
    }
    try:
        snapshots, points = check(argv[1], argv[2], vtk, vtk_to_numpy)
    except (Mismatch, ET.ParseError, OSError, KeyError, ValueError) as e:
        print(f"read_vtk.py: MISMATCH: {e}", file=sys.stderr)
        return 1
    print(f"read_vtk.py: OK: {snapshots} snapshots, {points} points in total read by "
          f"VTK {vtkVersion.GetVTKVersion()} from {argv[1]} match {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
