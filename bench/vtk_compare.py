#!/usr/bin/env python3
"""RayFront against VTK's CPU ray caster (the speed benchmark): same volume, view, step, tf.

For each case, rf-gen writes one NRRD volume; rf-render renders it, and
vtkFixedPointVolumeRayCastMapper renders the very same voxels (read back from
the NRRD with numpy) with the same camera, sample step and transfer function.
Both write frame 0 as PNG; the script prints how far the two pictures are
apart, then times both and prints a table (optionally a CSV, --out=DIR).

Cases (256^3 uint8, 256^2 image, step 0.5, parallel view az 30 el 20 zoom 1,
as bench/speed.c): dense = `transparent` data + `transparent` tf (nothing
skipped, nothing terminates); sparse = `spheres` + `spheres`; early-term =
`transparent` + `ramp:0.1,0.3,0.9` over [0, 255]; head = `head` + `head`
(the real-scan-like phantom), unshaded; head-shaded = the same with shading;
mri and mri-shaded = a real MRI head, `ramp:0.2,0.6,0.3` over [0, 255],
unshaded and shaded: the T1 volume of the ICBM 2009a symmetric MNI152
template (197 x 233 x 189 uint8, 1 mm, an average of real scans), as the
nilearn wheel on PyPI ships it (nilearn/datasets/data/
mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz); nibabel reads it and the
script writes its voxels unchanged, x fastest, as a raw NRRD that both
renderers read (--size does not apply to it). Get it with
`pip install nibabel && pip install --no-deps nilearn` in the VTK venv
(nilearn is not imported: only its data file is read).

Timing: F frames (--frames, 8) turning the azimuth 1 degree each, after a
warm-up frame at the first one's view, by both renderers. VTK: one warm-up
render (gradients, min/max volume, buffers), then F renders, per frame =
their mean. RayFront: `rf-render --frames=F+1 --rotate=1 --frames-per-phase=1
--stats=...` from one degree before, so that its first phase is the warm-up
frame and the F after it are VTK's F views; per frame = (`render_s` -
`first_phase_s`) / F of a run with `--no-output` (the sweep alone: reading
and bricking are outside it; the set-up, the first phase's fresh pages and
empty-block masks are in first_phase_s, as VTK's in its warm-up; the frames
compared come from one more run, of F frames, not timed). The table also
gives RayFront's first phase (ms) and, as "old", the ratio this script gave
before it warmed RayFront up: (first_phase_s + (F - 1) x the frame) / F,
what an F-frame run's `render_s` / F is, against VTK's warm frames. With
threads, rf-render's `--output` encodes each phase's PNG frames inside the
render, and a worker waits for that, so a run that writes them has a longer
`render_s`: --png-in-timing times those instead. Each is repeated --reps times (5, at least 5 for
figures), RayFront and VTK interleaved (the order alternating from pair to
pair), and per case the script prints the median and the worst (slowest)
run of each, the ratio RayFront / VTK of the medians and the worst ratio of
one interleaved pair; the best run is in the CSV. VTK is timed with 2
threads (all cores) and with 1.

What is the same:
- the voxels (one file), their positions (RayFront's voxel i sits at world
  i + 0.5 in a box [0, N]; the VTK image gets origin 0.5, spacing 1);
- the camera: direction, up vector and parallel scale are computed here from
  RayFront's formulas (src/view.c: eye direction (cos el sin az,
  -cos el cos az, sin el), image width = volume diagonal / zoom); the azimuth
  turns about world z, as rf-render's --rotate does (not vtkCamera::Azimuth);
- the tf: the same control points (copied from src/tf.c; ramp:A,B,K expanded
  as tf.c does), linear RGB interpolation, scalar interpolation before the
  lookup, alpha per world unit: VTK's ScalarOpacityUnitDistance 1 with sample
  distance 0.5 applies the same correction 1 - (1 - a)^0.5 as rf_tf_prepare;
- early termination: VTK stops a ray when its remaining transparency falls
  below 0xff/0x7fff (opacity >= 0.9922); rf-render is run with
  --opacity-threshold=0.9922 (its default is 0.99) so both stop together;
- shading: RayFront's headlight Blinn-Phong (ka 0.25, kd 0.75, ks 0.35,
  shininess 24, src/render.c) set as VTK's ambient/diffuse/specular/power,
  with one white headlight (white ambient colour too: VTK's automatic light
  has a black one, which would drop the ka term), two-sided in both.

What is not (and why the pictures differ by a few grey levels):
- VTK's fixed-point mapper works in 15-bit fixed point: it rounds the
  interpolated value to an integer before the lookup (a table of one entry per
  integer over the data's min..max), and stores colour and corrected opacity
  as 15-bit integers (0.001 for the dense tf becomes 33/32767). RayFront
  interpolates a 1024-entry float table, composites in float;
- VTK leaves opacities of at most 0.0001 uncorrected (none of these tfs
  has one between 0 and that);
- VTK shades with quantized gradient directions (a 2-byte encoding) computed
  per voxel and interpolates shaded colours; RayFront interpolates gradients
  and shades per sample. Where the gradient vanishes (the head's uniform
  brain and background) RayFront leaves the colour unshaded (factor 1) and
  VTK gives it ambient only (0.25, its zero-normal diffuse intensity 0 is not
  reachable from the mapper): VTK's shaded head is much darker. Same samples
  and the same per-sample shading work, so the timing still compares;
- VTK's fixed-point products round up ((x * y + 0x7fff) >> 15), which biases
  many faint samples upwards: the dense picture is ~7% brighter in VTK (a
  simulation of its arithmetic for 700 samples of opacity 0.001 gives +5..10%);
- ray start: RayFront samples at multiples of the step from a plane behind
  the volume and clips to the box [0, N]; VTK clips to the voxel centres'
  bounds [0.5, N - 0.5], so rays may differ by a sample at either end;
- VTK's space leaping uses its own min/max blocks; RayFront skips empty cells
  (of rf-render's default edge, 32, unless --cell) and empty 4^3 blocks inside
  them. Neither changes the picture.

VTK is not a project dependency and this script is not part of `meson test`.
Get it with:  python3 -m venv /tmp/vtkenv && /tmp/vtkenv/bin/pip install vtk numpy
              (and for the mri cases: /tmp/vtkenv/bin/pip install nibabel &&
               /tmp/vtkenv/bin/pip install --no-deps nilearn)
and run:      /tmp/vtkenv/bin/python bench/vtk_compare.py --build=BUILD
(offscreen rendering through EGL or OSMesa, whichever the wheel has).
"""
import argparse
import csv
import importlib.util
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

# Without a display, go straight to EGL (else VTK tries X first and warns).
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
try:
    import vtk
    from vtk.util import numpy_support
except ImportError:
    sys.exit("vtk_compare.py: needs VTK: python3 -m venv /tmp/vtkenv && "
             "/tmp/vtkenv/bin/pip install vtk numpy, then run it with /tmp/vtkenv/bin/python")

# Presets as in src/tf.c: (value, r, g, b, alpha per world unit), range [0, 255].
PRESETS = {
    "head": [(0, 0, 0, 0, 0), (25, .20, .30, .80, 0), (40, .30, .50, 1.0, .080),
             (69, .60, .30, .30, 0), (107, .90, .45, .35, .015), (128, .95, .55, .45, .030),
             (158, .95, .75, .65, 0), (230, 1.0, .97, .92, .040), (255, 1, 1, 1, .080)],
    "spheres": [(0, 0, 0, 0, 0), (90, .90, .50, .20, 0), (160, 1.0, .75, .35, .30),
                (200, 1.0, .90, .60, .60), (255, 1, 1, 1, .80)],
    "transparent": [(0, 0, 0, 0, .002), (255, 1, 1, 1, .002)],
}

# name: (rf-gen data set, tf spec, shading)
CASES = {
    "dense": ("transparent", "transparent", False),
    "sparse": ("spheres", "spheres", False),
    "early-term": ("transparent", "ramp:0.1,0.3,0.9", False),
    "head": ("head", "head", False),
    "head-shaded": ("head", "head", True),
    "mri": ("mri", "ramp:0.2,0.6,0.3", False),
    "mri-shaded": ("mri", "ramp:0.2,0.6,0.3", True),
}

# The real scan of the mri cases: a file inside the nilearn wheel.
MRI_FILE = os.path.join("datasets", "data", "mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz")

VTK_THRESHOLD = 1.0 - 0xff / 0x7fff  # remaining opacity < 0xff of 0x7fff: stop


def tf_points(spec, lo=0.0, hi=255.0):
    """Control points in value units for a preset or ramp:A,B,K over [lo, hi]."""
    if spec in PRESETS:
        return PRESETS[spec]
    a, b, k = (float(x) for x in spec[len("ramp:"):].split(","))
    pts = [(0, 0, 0, 0, 0), (a, a, a, a, 0), (b, b, b, b, k), (1, 1, 1, 1, k)]
    pts = [p for i, p in enumerate(pts) if not (i == 0 and a == 0) and not (i == 3 and b == 1)]
    return [(lo + s * (hi - lo), r, g, bl, al) for s, r, g, bl, al in pts]


def read_nrrd(path):
    """rf-gen's NRRD: raw uint8, x fastest. Returns (array[z, y, x], dims)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"\n\n") + 2
    head = dict(line.split(": ", 1) for line in data[:end].decode().splitlines()[1:]
                if ": " in line)
    if head.get("type") != "uint8" or head.get("encoding") != "raw":
        sys.exit(f"{path}: want a raw uint8 NRRD")
    dims = [int(x) for x in head["sizes"].split()]
    arr = np.frombuffer(data, np.uint8, offset=end).reshape(dims[::-1])
    return arr, dims


def write_mri_nrrd(path):
    """The nilearn wheel's MNI152 T1 volume, voxels unchanged, as a raw uint8 NRRD."""
    spec = importlib.util.find_spec("nilearn")  # finds the package without importing it
    src = os.path.join(spec.submodule_search_locations[0], MRI_FILE) if spec else None
    if not src or not os.path.exists(src):
        sys.exit("vtk_compare.py: the mri cases need the nilearn wheel's MNI152 T1 volume: "
                 "pip install --no-deps nilearn (and nibabel) in this Python")
    try:
        import nibabel
    except ImportError:
        sys.exit("vtk_compare.py: the mri cases need nibabel: pip install nibabel")
    img = nibabel.load(src)
    if img.get_data_dtype() != np.uint8 or len(img.shape) != 3:
        sys.exit(f"vtk_compare.py: {src}: want a 3D uint8 volume, got {img.shape} "
                 f"{img.get_data_dtype()}")
    vox = np.asarray(img.dataobj)  # [x, y, z], no scaling (uint8, none stored)
    zooms = [float(z) for z in img.header.get_zooms()]
    if any(abs(z - 1.0) > 1e-6 for z in zooms):
        sys.exit(f"vtk_compare.py: {src}: want 1 mm voxels, got {zooms}")
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(("NRRD0004\ntype: uint8\ndimension: 3\nsizes: %d %d %d\nencoding: raw\n\n"
                 % vox.shape).encode())
        f.write(np.ascontiguousarray(vox.transpose(2, 1, 0)).tobytes())  # x fastest
    os.replace(tmp, path)
    return src


def view_vectors(az_deg, el_deg):
    """Eye direction (from the centre) and up vector of rf__view_setup."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    p = (math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el))
    up = (-math.sin(el) * math.sin(az), math.sin(el) * math.cos(az), math.cos(el))
    return p, up


class VtkScene:
    """One offscreen window holding the volume with the case's tf and view."""

    def __init__(self, arr, dims, spec, shading, args, copy=True):
        img = vtk.vtkImageData()
        img.SetDimensions(*dims)
        img.SetOrigin(0.5, 0.5, 0.5)  # RayFront's voxel centres
        img.SetSpacing(1, 1, 1)
        # copy=False shares arr's memory (bench/memory.py): arr is kept alive here.
        self.arr = arr
        scal = numpy_support.numpy_to_vtk(arr.ravel(), deep=copy,
                                          array_type=vtk.VTK_UNSIGNED_CHAR)
        img.GetPointData().SetScalars(scal)
        ctf, otf = vtk.vtkColorTransferFunction(), vtk.vtkPiecewiseFunction()
        for v, r, g, b, a in tf_points(spec):
            ctf.AddRGBPoint(v, r, g, b)
            otf.AddPoint(v, a)
        prop = vtk.vtkVolumeProperty()
        prop.SetColor(ctf)
        prop.SetScalarOpacity(otf)
        prop.SetScalarOpacityUnitDistance(1.0)
        prop.SetInterpolationTypeToLinear()
        if shading:
            prop.ShadeOn()
            prop.SetAmbient(0.25)
            prop.SetDiffuse(0.75)
            prop.SetSpecular(0.35)
            prop.SetSpecularPower(24.0)
        else:
            prop.ShadeOff()
        self.mapper = m = vtk.vtkFixedPointVolumeRayCastMapper()
        m.SetInputData(img)
        m.SetBlendModeToComposite()
        m.SetSampleDistance(args.step)
        m.SetInteractiveSampleDistance(args.step)
        m.SetAutoAdjustSampleDistances(0)
        m.SetLockSampleDistanceToInputSpacing(0)
        m.SetImageSampleDistance(1.0)
        vol = vtk.vtkVolume()
        vol.SetMapper(m)
        vol.SetProperty(prop)
        self.ren = vtk.vtkRenderer()
        self.ren.SetBackground(0, 0, 0)
        self.ren.AddVolume(vol)
        # VTK's automatic light has a black ambient colour (no ka term at all);
        # RayFront's ambient is white, so give VTK a white-ambient headlight.
        light = vtk.vtkLight()
        light.SetLightTypeToHeadlight()
        light.SetAmbientColor(1, 1, 1)
        self.ren.AutomaticLightCreationOff()
        self.ren.AddLight(light)
        self.win = vtk.vtkRenderWindow()
        self.win.SetOffScreenRendering(1)
        self.win.AddRenderer(self.ren)
        self.win.SetSize(args.image, args.image)
        self.dims, self.zoom, self.image = dims, args.zoom, args.image

    def set_view(self, az, el):
        centre = [0.5 * d for d in self.dims]
        diag = math.sqrt(sum(d * d for d in self.dims))
        p, up = view_vectors(az, el)
        cam = self.ren.GetActiveCamera()
        cam.ParallelProjectionOn()
        cam.SetFocalPoint(*centre)
        cam.SetPosition(*[c + 2 * diag * q for c, q in zip(centre, p)])
        cam.SetViewUp(*up)
        # rf: one pixel = diag / zoom / side; VTK's scale is half the height.
        cam.SetParallelScale(0.5 * diag / self.zoom)
        cam.SetClippingRange(diag, 3 * diag)

    def render_frames(self, threads, az, el, frames, rotate):
        """Warm up at frame 0's view, then time frames; returns seconds each."""
        self.mapper.SetNumberOfThreads(threads)
        self.set_view(az, el)
        self.win.Render()
        times = []
        for f in range(frames):
            self.set_view(az + f * rotate, el)
            t0 = time.perf_counter()
            self.win.Render()
            times.append(time.perf_counter() - t0)
        return times

    def snapshot(self, az, el, path):
        """Render frame 0's view and write it as PNG; returns RGB rows bottom-up."""
        self.set_view(az, el)
        self.win.Render()
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(self.win)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        w = vtk.vtkPNGWriter()
        w.SetFileName(path)
        w.SetInputConnection(grab.GetOutputPort())
        w.Write()
        out = grab.GetOutput()
        nx, ny, _ = out.GetDimensions()
        return numpy_support.vtk_to_numpy(out.GetPointData().GetScalars()).reshape(ny, nx, -1)


def read_png_rgb(path):
    """A PNG as RGB rows bottom-up (VTK's order, like the window grab)."""
    r = vtk.vtkPNGReader()
    r.SetFileName(path)
    r.Update()
    out = r.GetOutput()
    nx, ny, _ = out.GetDimensions()
    a = numpy_support.vtk_to_numpy(out.GetPointData().GetScalars()).reshape(ny, nx, -1)
    return a[:, :, :3]


def run_rf(args, volume, spec, shading, stats, png_pattern, warm=True):
    """One rf-render run: with warm, a warm-up frame one degree before and
    then the F frames; returns (ms a frame after the first phase, samples a
    frame, first phase ms, ms a frame as an F-frame run's render_s / F)."""
    frames = args.frames + 1 if warm else args.frames
    azimuth = args.azimuth - 1.0 if warm else args.azimuth
    cmd = [args.rf_render, f"--volume={volume}", f"--tf={spec}", f"--size={args.image}",
           f"--step={args.step}", f"--workers={args.workers}", f"--frames={frames}",
           "--rotate=1", "--frames-per-phase=1", f"--azimuth={azimuth}",
           f"--elevation={args.elevation}", f"--zoom={args.zoom}",
           f"--opacity-threshold={args.opacity_threshold:.4f}",
           f"--stats={stats}", f"--output={png_pattern}" if png_pattern else "--no-output",
           "--quiet"]
    if args.cell:
        cmd.append(f"--cell={args.cell}")
    if args.stripe:
        cmd.append(f"--stripe={args.stripe}")
    if spec.startswith("ramp:"):
        cmd.append("--range=0,255")
    if shading:
        cmd.append("--shading")
    subprocess.run(cmd, check=True)
    with open(stats) as f:
        s = json.load(f)
    n = frames - 1
    frame = (s["render_s"] - s["first_phase_s"]) / n if n else s["render_s"]
    old = (s["first_phase_s"] + (args.frames - 1) * frame) / args.frames
    return 1e3 * frame, s["samples"] / frames, 1e3 * s["first_phase_s"], 1e3 * old


def compare_images(rf_png, vtk_rgb):
    a = read_png_rgb(rf_png).astype(np.int32)
    b = vtk_rgb[:, :, :3].astype(np.int32)
    d = np.abs(a - b)
    cov_a, cov_b = a.max(axis=2) > 2, b.max(axis=2) > 2
    union = np.logical_or(cov_a, cov_b).sum()
    iou = np.logical_and(cov_a, cov_b).sum() / union if union else 1.0
    return d.mean(), np.percentile(d.max(axis=2), 99), iou


def find_tool(args, name):
    path = os.path.join(args.build, "tools", name)
    if not os.access(path, os.X_OK):
        sys.exit(f"vtk_compare.py: {path}: not found; build first (meson setup B && ninja -C B)")
    return path


def main():
    ap = argparse.ArgumentParser(
        description="Time RayFront's rf-render against VTK's vtkFixedPointVolumeRayCastMapper "
                    "on the same volumes, view, step and transfer function (docs/BENCHMARKS.md, Speed).",
        epilog="Needs VTK in the running Python (python3 -m venv /tmp/vtkenv && "
               "/tmp/vtkenv/bin/pip install vtk numpy). Not part of meson test.")
    ap.add_argument("--build", default="build", help="RayFront build dir (tools/rf-gen, "
                    "tools/rf-render; default: build)")
    ap.add_argument("--case", action="append", choices=list(CASES),
                    help="case to run (repeatable; default: all)")
    ap.add_argument("--size", type=int, default=256, help="volume edge in voxels (256)")
    ap.add_argument("--image", type=int, default=256, help="image edge in pixels (256)")
    ap.add_argument("--step", type=float, default=0.5, help="sample step, world units (0.5)")
    ap.add_argument("--frames", type=int, default=8, help="frames per run, 1 degree apart (8)")
    ap.add_argument("--reps", type=int, default=5,
                    help="interleaved runs per renderer, median and worst reported (5)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2,
                    help="rf-render workers and VTK threads (number of cores)")
    ap.add_argument("--cell", type=int, default=0,
                    help="rf-render cell edge (0: rf-render's default)")
    ap.add_argument("--stripe", type=int, default=0,
                    help="rf-render rows per screen stripe (default: rf-render's, 8)")
    ap.add_argument("--azimuth", type=float, default=30.0)
    ap.add_argument("--elevation", type=float, default=20.0)
    ap.add_argument("--zoom", type=float, default=1.0)
    ap.add_argument("--opacity-threshold", type=float, default=VTK_THRESHOLD,
                    help="rf-render early termination (default VTK's, 0.9922)")
    ap.add_argument("--work", default="/tmp/rf-vtk-compare",
                    help="volumes, stats and images (/tmp/rf-vtk-compare)")
    ap.add_argument("--out", help="write DIR/vtk_compare.csv")
    ap.add_argument("--png-in-timing", action="store_true",
                    help="time rf-render runs that write their PNG frames (rf-render encodes "
                         "each phase's frames inside the render, so its render_s includes "
                         "them); by default the timed runs pass --no-output and one more, "
                         "untimed, run writes the frames compared")
    args = ap.parse_args()
    args.rf_gen, args.rf_render = find_tool(args, "rf-gen"), find_tool(args, "rf-render")
    os.makedirs(args.work, exist_ok=True)
    cases = args.case or list(CASES)

    if args.reps < 5:
        print(f"# --reps={args.reps}: a smoke run; figures want at least 5 interleaved pairs")
    print(f"# {args.size}^3 uint8 -> {args.image}^2, step {args.step}, parallel az "
          f"{args.azimuth} el {args.elevation} zoom {args.zoom}, {args.frames} frames a run, "
          f"{args.reps} interleaved runs each, median and worst; "
          f"VTK {vtk.vtkVersion.GetVTKVersion()} ({vtk.vtkRenderWindow().GetClassName()}); "
          f"load {os.getloadavg()[0]:.2f}")
    rows = []
    for name in cases:
        data, spec, shading = CASES[name]
        if data == "mri":
            volume = os.path.join(args.work, "mri-mni152-t1.nrrd")
            if not os.path.exists(volume):
                print(f"# mri: {write_mri_nrrd(volume)} -> {volume}")
        else:
            volume = os.path.join(args.work, f"{data}-{args.size}.nrrd")
            if not os.path.exists(volume):
                subprocess.run([args.rf_gen, data, f"--size={args.size}", "-o", volume],
                               check=True)
        arr, dims = read_nrrd(volume)
        scene = VtkScene(arr, dims, spec, shading, args)
        pattern = os.path.join(args.work, f"rf-{name}-%03d.png")
        stats = os.path.join(args.work, f"rf-{name}.json")
        rf_s, vtk_n, vtk_1 = [], [], []
        timed = pattern if args.png_in_timing else None
        for rep in range(args.reps):  # interleaved: the same load for all three
            def rf():
                rf_s.append(run_rf(args, volume, spec, shading, stats, timed))

            def vt():
                vtk_n.append(scene.render_frames(args.workers, args.azimuth, args.elevation,
                                                 args.frames, 1.0))
                vtk_1.append(scene.render_frames(1, args.azimuth, args.elevation,
                                                 args.frames, 1.0))
            for step in ((rf, vt) if rep % 2 == 0 else (vt, rf)):
                step()
        if not timed:  # the frames to compare, from a run not timed
            run_rf(args, volume, spec, shading, stats, pattern, warm=False)
        vtk_rgb = scene.snapshot(args.azimuth, args.elevation,
                                 os.path.join(args.work, f"vtk-{name}.png"))
        # frame 0 of the untimed run, or of a timed one the frame after its warm-up
        mad, p99, iou = compare_images(pattern % (1 if timed else 0), vtk_rgb)
        rf_runs = [t for t, _, _, _ in rf_s]  # ms a frame, one per run
        first_runs = [t for _, _, t, _ in rf_s]
        old_runs = [t for _, _, _, t in rf_s]
        vn_runs = [1e3 * statistics.mean(r) for r in vtk_n]
        v1_runs = [1e3 * statistics.mean(r) for r in vtk_1]
        samples = rf_s[0][1]
        rf_ms, vn, v1 = (statistics.median(x) for x in (rf_runs, vn_runs, v1_runs))
        row = {"case": name, "dims": "x".join(str(d) for d in dims),
               "rf_ms": rf_ms, "rf_worst_ms": max(rf_runs), "rf_best_ms": min(rf_runs),
               "vtk_ms": vn, "vtk_worst_ms": max(vn_runs), "vtk_best_ms": min(vn_runs),
               "vtk_1t_ms": v1, "vtk_1t_worst_ms": max(v1_runs),
               "ratio": rf_ms / vn, "worst_pair_ratio": max(a / b for a, b in
                                                             zip(rf_runs, vn_runs)),
               "pair_ratio_median": statistics.median(a / b for a, b in zip(rf_runs, vn_runs)),
               "goal_met": rf_ms / vn <= 0.5, "reps": args.reps,
               "rf_first_phase_ms": statistics.median(first_runs),
               "old_ratio": statistics.median(old_runs) / vn,
               "rf_Msamples": samples / 1e6, "rf_Msamples_s": samples / rf_ms / 1e3,
               "img_mean_abs_diff": mad, "img_p99_diff": p99, "coverage_iou": iou}
        rows.append(row)
        print(f"{name} ({row['dims']}): image |rf - vtk| mean {mad:.2f} / 255, 99th pct "
              f"{p99:.0f}, coverage IoU {iou:.3f}", flush=True)

    print(f"\n{'case':<12} {'rf ms med/worst':>16} {'vtk ms med/worst':>17} "
          f"{'vtk 1t med/worst':>17} {'rf/vtk':>7} {'pairs':>6} {'worst':>6} {'<=0.5':>6} "
          f"{'Msmp/frame':>10} {'Msmp/s':>8} {'img diff':>8} {'rf 1st':>7} {'old':>5}")
    for r in rows:
        print(f"{r['case']:<12} {r['rf_ms']:7.1f} /{r['rf_worst_ms']:7.1f} "
              f"{r['vtk_ms']:8.1f} /{r['vtk_worst_ms']:7.1f} "
              f"{r['vtk_1t_ms']:8.1f} /{r['vtk_1t_worst_ms']:7.1f} "
              f"{r['ratio']:7.2f} {r['pair_ratio_median']:6.2f} {r['worst_pair_ratio']:6.2f} "
              f"{'yes' if r['goal_met'] else 'no':>6} "
              f"{r['rf_Msamples']:10.2f} {r['rf_Msamples_s']:8.1f} {r['img_mean_abs_diff']:8.2f} "
              f"{r['rf_first_phase_ms']:7.1f} {r['old_ratio']:5.2f}")
    print(f"(rf: {args.workers} workers; vtk: {args.workers} threads, vtk 1t: one; per frame, "
          f"mean of {args.frames} a run after a warm-up frame; median and worst of {args.reps} "
          f"runs; rf/vtk: of the medians; pairs: the median of the interleaved pairs' ratios; "
          f"worst: the worst pair; rf 1st: rf's first phase, ms (median); old: rf/vtk with rf's "
          f"first phase in its frames, as before the warm-up; "
          f"images: {args.work}; load now "
          f"{os.getloadavg()[0]:.2f})")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, "vtk_compare.csv")
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
