"""Open an sphdiff run in ParaView: particles as Point Gaussian splats sized by h, coloured by T.

Usage (ParaView 5.10-5.12):

    pvpython scripts/paraview_open.py RUN_DIR [--field T] [--screenshot out.png]

RUN_DIR is a run's output directory (the one holding NAME.pvd, the .vtu snapshots and
summary.json) or the .pvd file itself. The script

- opens the .pvd with the PVD reader (every snapshot, with its simulation time);
- shows the particles with the "Point Gaussian" representation, each splat's radius
  0.6 h (`--radius` sets the factor; h is the point array of smoothing lengths);
- colours by the point array `T` (or `--field NAME`: rho, m, h, omega, id, du_dt, T_exact,
  error, grad_T, K; vectors and tensors by magnitude) and fixes the colour map to the
  field's range over *all* time steps, so colours mean the same thing in every frame;
- resets the camera: a flat run (2D or 1D, every z = 0) is looked at down the z axis
  with 2D interaction, a 3D run obliquely with z up.

Then, with `--screenshot FILE.png`, it saves an image of the last time step and exits.
Without it, run inside the ParaView GUI (View > Python Shell > Run Script, after setting
the arguments, see below) it leaves the set-up pipeline in the GUI; run by pvpython, it
opens an interactive render window (close it to end). pvbatch works with --screenshot;
on a machine without a display, run either under `xvfb-run -a`.

In the GUI, Run Script passes no arguments: either set them in the Python Shell first,

    >>> import sys; sys.argv = ["paraview_open.py", "/path/to/out/ring"]

or start the GUI with the run in the environment:

    SPHDIFF_RUN=out/ring paraview --script=scripts/paraview_open.py

Only `main()` imports ParaView, so `find_pvd` and the argument parsing work in plain
Python 3 (and scripts/test_paraview_open.py runs `main` against a stub paraview.simple).
"""

import argparse
import glob
import json
import os
import sys

#: The colouring field when none is given: the temperature.
DEFAULT_FIELD = "T"
#: The point array that sizes the splats: the smoothing length.
SCALE_ARRAY = "h"
#: Splat radius in units of h. The lattice spacing is h / hfact (hfact 1.2 by default), so
#: 0.6 h covers a square lattice without gaps while neighbours overlap only a little.
DEFAULT_RADIUS = 0.6
#: Environment variable read when no RUN_DIR is given (the GUI's Run Script has no arguments).
RUN_ENV = "SPHDIFF_RUN"


def find_pvd(path):
    """The absolute path of a run's .pvd file.

    `path` is the .pvd itself or a run directory. A directory must hold exactly one
    .pvd, or several of which one is named after summary.json's `name`.

    Raises FileNotFoundError when there is no such file or directory or no .pvd in it,
    and ValueError for a file that is not a .pvd or a directory with several candidates.
    """
    path = os.path.abspath(os.path.expanduser(str(path)))
    if os.path.isfile(path):
        if not path.lower().endswith(".pvd"):
            raise ValueError(
                "%s is not a .pvd file; give the run directory or its .pvd "
                "(a single .vtu opens directly with File > Open)" % path
            )
        return path
    if not os.path.isdir(path):
        raise FileNotFoundError("no such run directory or .pvd file: %s" % path)
    found = sorted(glob.glob(os.path.join(path, "*.pvd")))
    if not found:
        raise FileNotFoundError(
            "no .pvd file in %s (is it an sphdiff output directory?)" % path
        )
    if len(found) == 1:
        return found[0]
    name = _summary_name(path)
    if name is not None:
        preferred = os.path.join(path, name + ".pvd")
        if preferred in found:
            return preferred
    raise ValueError(
        "several .pvd files in %s: %s; give one of them"
        % (path, ", ".join(os.path.basename(f) for f in found))
    )


def _summary_name(directory):
    """The run's `name` from summary.json, or None."""
    try:
        with open(os.path.join(directory, "summary.json")) as f:
            name = json.load(f).get("name")
    except (OSError, ValueError, AttributeError):
        return None
    return name if isinstance(name, str) else None


def parse_args(argv=None):
    """The command line (`argv` without the program name; default sys.argv[1:])."""
    p = argparse.ArgumentParser(
        prog="paraview_open.py",
        description="Open an sphdiff run (.pvd) in ParaView as Point Gaussian particles "
        "sized by h and coloured by a field over all time steps.",
    )
    p.add_argument(
        "run",
        nargs="?",
        default=os.environ.get(RUN_ENV),
        metavar="RUN_DIR",
        help="the run's output directory or its .pvd file (default: $%s)" % RUN_ENV,
    )
    p.add_argument(
        "--field",
        default=DEFAULT_FIELD,
        metavar="NAME",
        help="point array to colour by (default: %(default)s)",
    )
    p.add_argument(
        "--screenshot",
        metavar="FILE.png",
        help="save an image of the last time step to FILE and exit",
    )
    p.add_argument(
        "--radius",
        type=float,
        default=DEFAULT_RADIUS,
        help="splat radius in units of h (default: %(default)s)",
    )
    p.add_argument(
        "--size",
        type=int,
        nargs=2,
        default=[1400, 1000],
        metavar=("W", "H"),
        help="screenshot size in pixels (default: 1400 1000)",
    )
    args = p.parse_args(argv)
    if not args.run:
        p.error("give RUN_DIR (or set %s)" % RUN_ENV)
    if not args.radius > 0:
        p.error("--radius must be positive")
    return args


def _as_list(value):
    """A property value as a list (ParaView returns a 1-element vector as a scalar)."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)):
        return list(value)
    try:
        return list(value)
    except TypeError:
        return [value]


def is_flat(bounds, rel=1e-9):
    """Whether data with `bounds` (xmin, xmax, ymin, ymax, zmin, zmax) lies in a z plane."""
    extent = max(bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4])
    return bounds[5] - bounds[4] <= rel * max(extent, 1.0)


def rescale_over_time(pvs, reader, display, field, times):
    """Fits the colour map of `field` to its range over every time step and keeps it there."""
    lut = pvs.GetColorTransferFunction(field)
    try:
        if len(times) > 1:
            display.RescaleTransferFunctionToDataRangeOverTime()
        else:
            display.RescaleTransferFunctionToDataRange(False, True)
    except AttributeError:
        # Should a ParaView drop the representation's rescale methods: the same by hand.
        lo, hi = float("inf"), float("-inf")
        for t in times or [0.0]:
            reader.UpdatePipeline(t)
            a, b = reader.PointData[field].GetRange(-1)
            lo, hi = min(lo, a), max(hi, b)
        lut.RescaleTransferFunction(lo, hi)
        pvs.GetOpacityTransferFunction(field).RescaleTransferFunction(lo, hi)
    # Keep that range when the time changes (the default grows it on every Apply).
    lut.AutomaticRescaleRangeMode = "Never"


def paraview_program():
    """The ParaView executable running this script, lower case without extension:
    "paraview" (the GUI), "pvpython", "pvbatch"; "" outside ParaView or if unknown."""
    pv = sys.modules.get("paraview")
    if pv is None:
        return ""
    # paraview.fromGUI is meant to say so, but ParaView 5.11's GUI leaves it False.
    if getattr(pv, "fromGUI", False):
        return "paraview"
    try:
        from paraview import servermanager

        path = servermanager.vtkProcessModule.GetProcessModule().GetProgramPath()
    except Exception:
        return ""
    return os.path.splitext(os.path.basename(path or ""))[0].lower()


def main(argv=None):
    """Builds the pipeline; returns the process exit status (0 on success)."""
    args = parse_args(argv)
    try:
        pvd = find_pvd(args.run)
    except (OSError, ValueError) as e:
        sys.stderr.write("paraview_open.py: %s\n" % e)
        return 2

    from paraview import simple as pvs

    program = paraview_program()
    in_gui = program == "paraview"
    if program == "pvbatch" and not args.screenshot:
        sys.stderr.write("paraview_open.py: pvbatch has no window; give --screenshot FILE\n")
        return 2

    reader = pvs.PVDReader(registrationName=os.path.basename(pvd), FileName=pvd)
    times = [float(t) for t in _as_list(reader.TimestepValues)]
    reader.UpdatePipeline(times[0] if times else 0.0)
    arrays = list(reader.PointData.keys())
    if args.field not in arrays:
        sys.stderr.write(
            "paraview_open.py: %s has no point array %r; it has: %s\n"
            % (pvd, args.field, ", ".join(arrays))
        )
        return 2

    view = pvs.GetActiveViewOrCreate("RenderView")
    display = pvs.Show(reader, view)
    flat = is_flat(_as_list(reader.GetDataInformation().GetBounds()))

    display.SetRepresentationType("Point Gaussian")
    # Flat discs read best in a plane, shaded spheres in a volume.
    display.ShaderPreset = "Plain circle" if flat else "Sphere"
    if SCALE_ARRAY in arrays:
        # radius = GaussianRadius * h, the array used as is: with the scale transfer
        # function on (ParaView's default) h would be remapped onto [0, 1] instead.
        display.ScaleByArray = 1
        display.SetScaleArray = ["POINTS", SCALE_ARRAY]
        display.UseScaleFunction = 0
        display.GaussianRadius = args.radius
    else:
        sys.stderr.write(
            "paraview_open.py: no point array %r; splats get ParaView's fixed radius\n"
            % SCALE_ARRAY
        )

    pvs.ColorBy(display, ("POINTS", args.field))
    display.SetScalarBarVisibility(view, True)
    rescale_over_time(pvs, reader, display, args.field, times)

    if flat:
        view.InteractionMode = "2D"
        view.CameraFocalPoint = [0.0, 0.0, 0.0]
        view.CameraPosition = [0.0, 0.0, 1.0]
        view.CameraViewUp = [0.0, 1.0, 0.0]
    else:
        # An oblique view from (+x, -y, +z), z up, so the three faces of the box show.
        view.InteractionMode = "3D"
        view.CameraFocalPoint = [0.0, 0.0, 0.0]
        view.CameraPosition = [1.0, -1.5, 1.0]
        view.CameraViewUp = [0.0, 0.0, 1.0]
    pvs.ResetCamera(view)

    scene = pvs.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    if args.screenshot:
        if times:
            scene.AnimationTime = times[-1]
        pvs.SaveScreenshot(
            os.path.abspath(args.screenshot), view, ImageResolution=list(args.size)
        )
        print("wrote %s (t = %s)" % (args.screenshot, times[-1] if times else "-"))
    elif in_gui:
        pvs.Render(view)
    else:
        pvs.Interact(view)
    return 0


if __name__ == "__main__":
    _status = main()
    # Only a failure exits explicitly: pvpython 5.11 crashes in its teardown (exit status 1
    # or 139) when SystemExit is raised after a view was rendered, and in the GUI's Python
    # shell SystemExit would only print a traceback (the error is on stderr already).
    if _status and paraview_program() != "paraview":
        sys.exit(_status)
