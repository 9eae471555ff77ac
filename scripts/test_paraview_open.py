"""Checks scripts/paraview_open.py against a stub paraview.simple; ParaView is not needed.

    python3 scripts/test_paraview_open.py RUN_DIR

RUN_DIR is an sphdiff output directory, best a small one, e.g. from
`sphdiff run fixtures/scenes/gaussian_pulse_2d.toml --out /tmp/pulse`. Without it, a
two-snapshot fake run is written to a temporary directory and used instead.

The stub modules `paraview` and `paraview.simple` are put into sys.modules (ahead of any
real ParaView on sys.path) and record every call. The stub reader takes its time steps from
the run's .pvd and its point-array names from the first snapshot, so the script is checked
against the arrays the run really wrote; representation, view, colour map and scene accept
only the property names ParaView 5.11 has, so a misspelt property fails here too.

The test runs the script's main() with --screenshot and checks that the PVD reader got the
run's .pvd, the representation is Point Gaussian with h as its scale array (used as is,
not through a transfer function), the colouring is the point array T with its range taken
over all time steps and then kept, the camera looks down z for a flat run, and the
screenshot is saved at the last time step; then --field with another array, and an unknown
field (exit status 2, no screenshot). Exit status 0 when every check passes, 1 otherwise.
"""

import importlib.util
import json
import os
import re
import sys
import tempfile
import types
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "paraview_open.py")

# The 5.11 representation types of an unstructured grid.
REPRESENTATIONS = [
    "3D Glyphs", "Feature Edges", "Outline", "Point Gaussian", "Points", "Surface",
    "Surface LIC", "Surface With Edges", "Volume", "Wireframe",
]
SHADER_PRESETS = [
    "Gaussian Blur", "Sphere", "Black-edged circle", "Plain circle", "Triangle",
    "Square Outline", "Custom",
]
RESCALE_MODES = [
    "Never", "Grow and update on 'Apply'", "Grow and update every timestep",
    "Update on 'Apply'", "Clamp and update every timestep",
]


class Log:
    """Every stub call, in order, as (what, detail) pairs."""

    def __init__(self):
        self.calls = []

    def add(self, what, *detail):
        self.calls.append((what,) + detail)

    def named(self, what):
        return [c for c in self.calls if c[0] == what]

    def index(self, what):
        for i, c in enumerate(self.calls):
            if c[0] == what:
                return i
        return -1


LOG = Log()


class Strict:
    """A proxy that accepts only the properties listed in PROPS (ParaView 5.11 names)."""

    PROPS = ()
    KIND = "proxy"

    def __init__(self, **values):
        object.__setattr__(self, "_values", {})
        for k, v in values.items():
            setattr(self, k, v)

    def __setattr__(self, name, value):
        if name not in self.PROPS:
            raise AttributeError("%s has no property %r" % (self.KIND, name))
        self._values[name] = value
        LOG.add("set", self.KIND, name, value)

    def __getattr__(self, name):
        values = object.__getattribute__(self, "_values")
        if name in values:
            return values[name]
        if name in type(self).PROPS:
            return None
        raise AttributeError("%s has no attribute %r" % (self.KIND, name))


class ArrayInfo:
    def __init__(self, name):
        self.name = name

    def GetRange(self, component=0):
        return (0.0, 1.0)


class PointData:
    def __init__(self, names):
        self._names = list(names)

    def keys(self):
        return list(self._names)

    def __getitem__(self, name):
        if name not in self._names:
            raise KeyError(name)
        return ArrayInfo(name)


class DataInformation:
    def __init__(self, bounds):
        self._bounds = bounds

    def GetBounds(self):
        return tuple(self._bounds)


def pvd_entries(path):
    """(time, absolute file) of every DataSet in a .pvd."""
    root = ET.parse(path).getroot()
    base = os.path.dirname(path)
    return [
        (float(d.get("timestep", "0")), os.path.join(base, d.get("file")))
        for d in root.iter("DataSet")
    ]


def point_array_names(vtu):
    """The Name of every DataArray inside <PointData> of a .vtu (XML header parse)."""
    with open(vtu, "rb") as f:
        text = f.read().decode("latin-1")
    m = re.search(r"<PointData[^>]*>(.*?)</PointData>", text, re.S)
    if not m:
        return []
    return re.findall(r'<DataArray[^>]*\bName="([^"]+)"', m.group(1))


class PVDReader(Strict):
    PROPS = ("FileName", "PointArrays", "CellArrays")
    KIND = "PVDReader"

    def __init__(self, registrationName=None, FileName=None, **values):
        super().__init__(**values)
        LOG.add("PVDReader", FileName, registrationName)
        self.FileName = FileName
        entries = pvd_entries(FileName)
        missing = [f for _, f in entries if not os.path.isfile(f)]
        if missing:
            raise FileNotFoundError("the .pvd names missing files: %s" % missing)
        object.__setattr__(self, "_times", [t for t, _ in entries])
        names = point_array_names(entries[0][1]) if entries else []
        object.__setattr__(self, "PointData", PointData(names))
        dim = 2
        try:
            with open(os.path.join(os.path.dirname(FileName), "summary.json")) as f:
                dim = int(json.load(f).get("dim", 2))
        except (OSError, ValueError):
            pass
        bounds = [0.0, 1.0, 0.0, 1.0 if dim >= 2 else 0.0, 0.0, 1.0 if dim == 3 else 0.0]
        object.__setattr__(self, "_bounds", bounds)
        object.__setattr__(self, "dim", dim)

    @property
    def TimestepValues(self):
        # ParaView gives a one-element vector property as a bare number.
        t = self._times
        return t[0] if len(t) == 1 else list(t)

    def UpdatePipeline(self, time=None):
        LOG.add("UpdatePipeline", time)

    def GetDataInformation(self):
        return DataInformation(self._bounds)


class RenderView(Strict):
    PROPS = (
        "InteractionMode", "CameraPosition", "CameraFocalPoint", "CameraViewUp",
        "CameraParallelProjection", "CameraParallelScale", "ViewSize",
        "OrientationAxesVisibility", "ViewTime",
    )
    KIND = "RenderView"

    def __setattr__(self, name, value):
        if name == "InteractionMode" and value not in ("3D", "2D", "Selection"):
            raise ValueError("InteractionMode %r" % (value,))
        super().__setattr__(name, value)


class Representation(Strict):
    PROPS = (
        "Representation", "ShaderPreset", "GaussianRadius", "ScaleByArray",
        "SetScaleArray", "UseScaleFunction", "ScaleTransferFunction", "OpacityByArray",
        "OpacityArray", "ColorArrayName", "LookupTable", "Opacity", "PointSize",
    )
    KIND = "UnstructuredGridRepresentation"

    def __init__(self, source, view):
        super().__init__()
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "view", view)

    def __setattr__(self, name, value):
        if name == "ShaderPreset" and value not in SHADER_PRESETS:
            raise ValueError("ShaderPreset %r" % (value,))
        if name in ("SetScaleArray", "OpacityArray"):
            value = list(value)
            if len(value) != 2 or value[0] != "POINTS":
                raise ValueError("%s must be ['POINTS', NAME], got %r" % (name, value))
            if value[1] not in self.source.PointData.keys():
                raise ValueError("%s: no point array %r" % (name, value[1]))
        super().__setattr__(name, value)

    def SetRepresentationType(self, name):
        if name not in REPRESENTATIONS:
            raise ValueError("no representation %r" % (name,))
        LOG.add("SetRepresentationType", name)
        self.Representation = name

    def SetScalarBarVisibility(self, view, visible):
        LOG.add("SetScalarBarVisibility", view, visible)

    def RescaleTransferFunctionToDataRangeOverTime(self):
        LOG.add("RescaleOverTime")

    def RescaleTransferFunctionToDataRange(self, extend=False, force=True):
        LOG.add("RescaleToDataRange", extend, force)


class TransferFunction(Strict):
    PROPS = ("AutomaticRescaleRangeMode", "ApplyPreset", "RGBPoints", "Points")
    KIND = "TransferFunction"

    def __init__(self, name):
        super().__init__()
        object.__setattr__(self, "name", name)

    def __setattr__(self, name, value):
        if name == "AutomaticRescaleRangeMode" and value not in RESCALE_MODES:
            raise ValueError("AutomaticRescaleRangeMode %r" % (value,))
        super().__setattr__(name, value)

    def RescaleTransferFunction(self, lo, hi):
        LOG.add("RescaleTransferFunction", self.name, lo, hi)


class AnimationScene(Strict):
    PROPS = ("AnimationTime", "PlayMode")
    KIND = "AnimationScene"

    def UpdateAnimationUsingDataTimeSteps(self):
        LOG.add("UpdateAnimationUsingDataTimeSteps")

    def GoToLast(self):
        LOG.add("GoToLast")


def make_simple():
    """A fresh stub paraview.simple module (and its state)."""
    simple = types.ModuleType("paraview.simple")
    state = {"view": None, "scene": AnimationScene(), "luts": {}, "pwfs": {}}

    def GetActiveViewOrCreate(kind):
        LOG.add("GetActiveViewOrCreate", kind)
        if kind != "RenderView":
            raise ValueError(kind)
        if state["view"] is None:
            state["view"] = RenderView()
        return state["view"]

    def Show(proxy=None, view=None, **params):
        LOG.add("Show", proxy, view)
        rep = Representation(proxy, view)
        state["rep"] = rep
        return rep

    def ColorBy(rep=None, value=None, separate=False):
        LOG.add("ColorBy", rep, tuple(value) if value is not None else None)
        if value is not None:
            assoc, name = value[0], value[1]
            if assoc != "POINTS" or name not in rep.source.PointData.keys():
                raise ValueError("ColorBy(%r)" % (value,))

    def GetColorTransferFunction(name, *a, **k):
        return state["luts"].setdefault(name, TransferFunction(name))

    def GetOpacityTransferFunction(name, *a, **k):
        return state["pwfs"].setdefault(name, TransferFunction(name))

    def ResetCamera(view=None):
        LOG.add("ResetCamera", view)

    def GetAnimationScene():
        return state["scene"]

    def SaveScreenshot(filename, viewOrLayout=None, **params):
        LOG.add("SaveScreenshot", filename, viewOrLayout, params, state["scene"].AnimationTime)
        return True

    def Render(view=None):
        LOG.add("Render", view)

    def Interact(view=None):
        LOG.add("Interact", view)

    for f in (GetActiveViewOrCreate, Show, ColorBy, GetColorTransferFunction,
              GetOpacityTransferFunction, ResetCamera, GetAnimationScene, SaveScreenshot,
              Render, Interact):
        setattr(simple, f.__name__, f)
    simple.PVDReader = PVDReader
    simple._state = state
    return simple


def install_stub():
    """Puts fresh stub `paraview` and `paraview.simple` modules into sys.modules."""
    for name in [m for m in sys.modules if m == "paraview" or m.startswith("paraview.")]:
        del sys.modules[name]
    pkg = types.ModuleType("paraview")
    pkg.__path__ = []
    pkg.fromGUI = False
    simple = make_simple()
    pkg.simple = simple
    sys.modules["paraview"] = pkg
    sys.modules["paraview.simple"] = simple
    LOG.calls.clear()
    return simple


def load_script():
    spec = importlib.util.spec_from_file_location("paraview_open", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fake_run(directory):
    """A two-snapshot 2D run with ASCII .vtu files holding the arrays sphdiff writes."""
    names = ["T", "rho", "h", "m", "omega", "id"]
    entries = []
    for i, t in enumerate([0.0, 0.5]):
        arrays = "".join(
            '<DataArray type="Float64" Name="%s" format="ascii">1 1 1</DataArray>' % n
            for n in names
        )
        vtu = (
            '<?xml version="1.0"?><VTKFile type="UnstructuredGrid" version="1.0">'
            '<UnstructuredGrid><Piece NumberOfPoints="3" NumberOfCells="0">'
            '<PointData Scalars="T">%s</PointData><Points><DataArray type="Float64" '
            'NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray></Points>'
            "</Piece></UnstructuredGrid></VTKFile>" % arrays
        )
        name = "fake_%05d.vtu" % i
        with open(os.path.join(directory, name), "w") as f:
            f.write(vtu)
        entries.append('<DataSet timestep="%r" group="" part="0" file="%s"/>' % (t, name))
    with open(os.path.join(directory, "fake.pvd"), "w") as f:
        f.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                "<Collection>\n%s\n</Collection>\n</VTKFile>\n" % "\n".join(entries))
    with open(os.path.join(directory, "summary.json"), "w") as f:
        json.dump({"name": "fake", "dim": 2}, f)


class Checks:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def __call__(self, ok, what):
        if ok:
            self.passed += 1
            print("ok    " + what)
        else:
            self.failed += 1
            print("FAIL  " + what)
        return ok


def last_set(kind, name):
    values = [c[3] for c in LOG.named("set") if c[1] == kind and c[2] == name]
    return values[-1] if values else None


def run_main(module, argv):
    try:
        return module.main(argv)
    except SystemExit as e:
        return e.code
    except Exception as e:  # a stub refusing a property name or value ends up here
        print("      main raised %s: %s" % (type(e).__name__, e))
        return "exception"


def main(argv):
    if len(argv) > 1:
        print("usage: python3 scripts/test_paraview_open.py [RUN_DIR]")
        return 2
    tmp = tempfile.TemporaryDirectory()
    if argv:
        run_dir = os.path.abspath(argv[0])
    else:
        run_dir = os.path.join(tmp.name, "run")
        os.mkdir(run_dir)
        fake_run(run_dir)
        print("no RUN_DIR given: using a fake run in %s" % run_dir)
    check = Checks()
    for name in [m for m in sys.modules if m == "paraview" or m.startswith("paraview.")]:
        del sys.modules[name]
    script = load_script()
    check("paraview" not in sys.modules, "importing the script imports no ParaView")

    # find_pvd, without ParaView.
    pvd = script.find_pvd(run_dir)
    check(pvd.endswith(".pvd") and os.path.isfile(pvd), "find_pvd(RUN_DIR) = %s" % pvd)
    check(script.find_pvd(pvd) == pvd, "find_pvd(the .pvd) is the same file")
    try:
        script.find_pvd(tmp.name)
        check(False, "find_pvd of a directory without a .pvd raises")
    except FileNotFoundError:
        check(True, "find_pvd of a directory without a .pvd raises FileNotFoundError")

    times = [t for t, _ in pvd_entries(pvd)]
    shot = os.path.join(tmp.name, "shot.png")

    # 1. The default run: T, screenshot.
    simple = install_stub()
    status = run_main(script, [run_dir, "--screenshot", shot])
    check(status == 0, "main(RUN_DIR --screenshot) returns 0 (got %r)" % (status,))
    readers = LOG.named("PVDReader")
    check(len(readers) == 1 and readers[0][1] == pvd,
          "PVDReader opened the run's .pvd (%s)" % (readers[0][1] if readers else None))
    check(last_set("UnstructuredGridRepresentation", "Representation") == "Point Gaussian",
          "representation is Point Gaussian")
    check(last_set("UnstructuredGridRepresentation", "SetScaleArray") == ["POINTS", "h"],
          "Gaussian scale array is the point array h")
    check(last_set("UnstructuredGridRepresentation", "ScaleByArray") == 1,
          "ScaleByArray is on")
    check(last_set("UnstructuredGridRepresentation", "UseScaleFunction") == 0,
          "h is used as is (UseScaleFunction off)")
    radius = last_set("UnstructuredGridRepresentation", "GaussianRadius")
    check(isinstance(radius, float) and radius > 0, "GaussianRadius > 0 (%r)" % (radius,))
    colors = LOG.named("ColorBy")
    check(len(colors) == 1 and colors[0][2] == ("POINTS", "T"), "coloured by point array T")
    if len(times) > 1:
        check(bool(LOG.named("RescaleOverTime")), "colour map rescaled over all time steps")
        check(LOG.index("RescaleOverTime") > LOG.index("ColorBy"),
              "the rescale comes after ColorBy")
    else:
        check(bool(LOG.named("RescaleToDataRange")), "colour map rescaled (one time step)")
    check(last_set("TransferFunction", "AutomaticRescaleRangeMode") == "Never",
          "the colour range is kept when the time changes")
    reader_dim = simple._state["rep"].source.dim
    if reader_dim < 3:
        pos = last_set("RenderView", "CameraPosition")
        focal = last_set("RenderView", "CameraFocalPoint")
        up = last_set("RenderView", "CameraViewUp")
        down_z = (pos is not None and focal is not None and
                  abs(pos[0] - focal[0]) < 1e-12 and abs(pos[1] - focal[1]) < 1e-12 and
                  pos[2] > focal[2])
        check(down_z and up == [0.0, 1.0, 0.0], "%dD run: the camera looks down z, y up" %
              reader_dim)
        check(last_set("RenderView", "InteractionMode") == "2D", "2D interaction mode")
    else:
        check(last_set("RenderView", "InteractionMode") == "3D", "3D run: 3D interaction")
    resets = [i for i, c in enumerate(LOG.calls) if c[0] == "ResetCamera"]
    sets = [i for i, c in enumerate(LOG.calls)
            if c[0] == "set" and c[1] == "RenderView" and c[2].startswith("Camera")]
    check(bool(resets) and (not sets or resets[-1] > max(sets)),
          "ResetCamera after the camera direction is set")
    shots = LOG.named("SaveScreenshot")
    check(len(shots) == 1 and shots[0][1] == shot, "SaveScreenshot called once with %s" % shot)
    if shots and times:
        check(shots[0][4] == times[-1],
              "screenshot at the last time step (t = %r, expected %r)" % (shots[0][4], times[-1]))
    check(not LOG.named("Interact"), "no interactive window with --screenshot")

    # 2. --field with another array the run wrote.
    other = next((n for n in ("rho", "m", "h") if n in
                  point_array_names(pvd_entries(pvd)[0][1])), None)
    if other:
        install_stub()
        status = run_main(script, [pvd, "--field", other, "--screenshot", shot])
        colors = LOG.named("ColorBy")
        check(status == 0 and len(colors) == 1 and colors[0][2] == ("POINTS", other),
              "--field %s colours by %s" % (other, other))

    # 3. An unknown field: exit status 2, nothing shown or saved.
    install_stub()
    status = run_main(script, [run_dir, "--field", "no_such_array", "--screenshot", shot])
    check(status == 2 and not LOG.named("SaveScreenshot") and not LOG.named("Show"),
          "--field no_such_array: exit status 2, no screenshot (got %r)" % (status,))

    print("%d passed, %d failed" % (check.passed, check.failed))
    tmp.cleanup()
    return 0 if check.failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
