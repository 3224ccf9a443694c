"""The ``kinodigit`` command: a thin shell over the pipeline's functions.

Exit codes: 0 success; 2 bad input or an output that cannot be written (a
one-line message on stderr names the file and what was expected, and nothing
is written); 3 finished, but some input was skipped (a damaged or missing
frame, a click outside the image: each listed on stderr and in the summary,
the results cover the rest); 1 an unexpected failure.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

__all__ = ["RUN_OPTIONS", "TRACKING_OPTIONS", "add_tracking_arguments", "build_parser", "cli_settings",
           "count_argument", "main"]


class _Progress:
    """tqdm bars keyed by stage name; the pipeline calls ``(stage, done, total)``."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bars = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(stage)
        if bar is None:
            bar = self.bars[stage] = tqdm(total=total, desc=f"{stage:<16}", unit="frame", leave=False,
                                          file=sys.stderr)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


#: The demo films with three cameras 120 degrees apart unless told otherwise: with two, a turning
#: athlete hides some landmark the centre of mass needs from one camera in nearly every frame.
DEMO_CAMERAS = {"n_cameras": 3, "angle_deg": 120.0}


def _synth_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("synthetic trial")
    g.add_argument("--cameras", type=int, default=None, help="number of cameras (>= 2; default 2)")
    g.add_argument("--angle-deg", type=float, default=None, help="angle between neighbouring optical axes (default 90)")
    g.add_argument("--distance-m", type=float, default=None, help="camera distance from the circle centre")
    g.add_argument("--height-m", type=float, default=None, help="camera height above the ground")
    g.add_argument("--roll-deg", type=float, default=None, help="camera roll about the optical axis")
    g.add_argument("--focal-px", type=float, default=None, help="focal length in pixels")
    g.add_argument("--image-size", type=int, nargs=2, metavar=("W", "H"), default=None, help="image size in px")
    g.add_argument("--k1", type=float, default=None, help="radial distortion coefficient k1")
    g.add_argument("--k2", type=float, default=None, help="radial distortion coefficient k2")
    g.add_argument("--p1", type=float, default=None, help="tangential distortion coefficient p1")
    g.add_argument("--p2", type=float, default=None, help="tangential distortion coefficient p2")
    g.add_argument("--fps", type=float, default=None, help="frames per second")
    g.add_argument("--duration-s", type=float, default=None, help="length of the trial in seconds")
    g.add_argument("--noise", type=float, default=None, help="image noise sigma in grey levels (of 255)")
    g.add_argument("--blur-px", type=float, default=None, help="Gaussian blur sigma in px")
    g.add_argument("--drift", type=float, default=None, help="brightness drift over the trial (fraction)")
    g.add_argument("--bit-depth", type=int, choices=(8, 16), default=None, help="PNG bit depth")
    g.add_argument("--seed", type=int, default=None, help="random seed (texture, noise)")
    g = p.add_argument_group("look of the footage (docs/synth-looks.md; each option after --look's fields)")
    g.add_argument("--look", default=None, metavar="NAME",
                   help="a named look: ring (default), disc, retro, dark, mixed, markerless, blur, jpeg, video, grain, "
                        "lowcontrast, crowd, night, uneven, small, occlusion (vision.synth.LOOKS)")
    g.add_argument("--marker-kind", default=None, help="ring (default), disc, retro or dark")
    g.add_argument("--marker-radius-m", type=float, default=None, help="marker radius in m (default 0.04)")
    g.add_argument("--vary-markers", action="store_const", const=True, default=None,
                   help="a kind, size and contrast per landmark (from the seed)")
    g.add_argument("--markerless", action="store_const", const=True, default=None,
                   help="no markers: truth at the joint centres, visibility of each landmark's own surface")
    g.add_argument("--clothing", default=None, help="plain (default), kit or light (textured clothing)")
    g.add_argument("--background", default=None, help="today (default), crowd or dark")
    g.add_argument("--lighting", type=float, default=None, help="uneven illumination: gain 1 +- lighting/2 over the image")
    g.add_argument("--flicker", type=float, default=None, help="per-frame relative sigma of the gain")
    g.add_argument("--exposure-s", type=float, default=None, help="shutter time in s: motion blur (default 0)")
    g.add_argument("--jpeg-quality", type=int, default=None, help="JPEG round trip of every frame at this quality (0: none)")
    g.add_argument("--codec", default=None, help="write a video per camera: MJPG, FFV1 or mp4v (default: PNG frames)")
    g.add_argument("--grain", type=float, default=None, help="film grain: relative sigma (default 0)")
    g.add_argument("--contrast", type=float, default=None, help="scale of the image about mid-grey (default 1)")
    g.add_argument("--limb-girth", type=float, default=None, help="factor on every segment's radius (default 1)")


def _synth_settings(args):
    from .synthtrial import synth_settings_from_options

    options = {
        "n_cameras": args.cameras, "angle_deg": args.angle_deg, "distance_m": args.distance_m,
        "height_m": args.height_m, "roll_deg": args.roll_deg, "focal_px": args.focal_px,
        "image_size": tuple(args.image_size) if args.image_size else None,
        "k1": args.k1, "k2": args.k2, "p1": args.p1, "p2": args.p2,
        "fps": args.fps, "duration_s": args.duration_s, "noise_sigma": args.noise, "blur_sigma_px": args.blur_px,
        "brightness_drift": args.drift, "bit_depth": args.bit_depth, "seed": args.seed,
        "marker_kind": args.marker_kind, "marker_radius_m": args.marker_radius_m,
        "marker_kinds_vary": args.vary_markers, "markers": False if args.markerless else None,
        "clothing": args.clothing, "background": args.background, "lighting": args.lighting,
        "flicker": args.flicker, "exposure_s": args.exposure_s, "jpeg_quality": args.jpeg_quality,
        "codec": args.codec, "grain": args.grain, "contrast": args.contrast, "limb_girth": args.limb_girth,
    }
    options = {k: v for k, v in options.items() if v is not None}
    if args.command == "demo" and args.cameras is None and args.angle_deg is None:
        options.update(DEMO_CAMERAS)
    return synth_settings_from_options(options, look=args.look)


def _click_sigma(text: str):
    """An argparse type: a click error in px (>= 0), or ``"operator"``."""
    if text == "operator":
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a sigma in px or 'operator', got {text!r}") from None
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"expected a sigma >= 0 px, got {v}")
    return v


def count_argument(low: int):
    """An argparse type: an integer >= ``low``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {v}")
        return v
    return parse


#: Each processing option of ``run`` and ``demo`` and the key of the settings tree it sets (``kinodigit.settings``).
RUN_OPTIONS = {
    "cutoff_hz": "smoothing.cutoff_hz",
    "max_gap_s": "reconstruction.max_gap_s",
    "sex": "body.sex",
    "smoother": "smoothing.method",
    "smooth_space": "smoothing.space",
    "segment_model": "body.model",
    "triangulation": "reconstruction.triangulation",
    "release_landmark": "body.release_landmark",
}
#: The tracking options of ``run``, ``track`` and ``demo`` and their keys.
TRACKING_OPTIONS = {"rounds": "tracking.rounds", "tracker": "tracking.method"}


def _run_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("processing (each sets a key of the settings tree: see kinodigit settings)")
    g.add_argument("--cutoff-hz", type=float, default=None, help="Butterworth low-pass cut-off (default 10 Hz)")
    g.add_argument("--max-gap-s", type=float, default=None,
                   help="longest gap filled by cubic interpolation, s (default 0.1)")
    g.add_argument("--sex", choices=("male", "female"), default=None,
                   help="segment parameters for the centre of mass (default: trial.toml's [body] sex, else male)")
    g.add_argument("--smoother", choices=("quintic", "butterworth", "auto", "gram", "spline"), default=None,
                   help="quintic: GCV quintic spline (default); butterworth at --cutoff-hz; auto: Butterworth cut-off "
                        "by residual analysis; gram: Savitzky-Golay; spline: GCV cubic spline")
    g.add_argument("--smooth-space", choices=("3d", "2d"), default=None, help="smooth 3-D trajectories (default) or 2-D tracks")
    g.add_argument("--segment-model", choices=("deleva", "dempster", "none"), default=None,
                   help="body-segment table; none: no anatomy (default: trial.toml's [body] model, else deleva)")
    g.add_argument("--triangulation", choices=("robust", "linear"), default=None,
                   help="robust: ML refinement and sigma-scaled outlier-view rejection (default); linear: DLT only")
    g.add_argument("--release-landmark", default=None, help="landmark whose release parameters go into summary.json")
    add_tracking_arguments(p)


def add_tracking_arguments(p: argparse.ArgumentParser) -> None:
    """The tracking options shared by ``run``, ``track`` and ``demo``, and ``--set``."""
    g = p.add_argument_group("tracking")
    g.add_argument("--rounds", type=count_argument(0), default=None,
                   help="cross-camera re-acquisition rounds after tracking (0: cameras independent; default 3)")
    g.add_argument("--tracker", choices=("auto", "template", "joint"), default=None,
                   help="template: each camera alone, then cross-camera rounds; joint: every landmark in 3-D in all "
                        "cameras at once; auto (default): joint with three or more cameras, else template")
    g.add_argument("--workers", type=count_argument(1), default=None,
                   help="processes tracking cameras at once (default: one per camera, up to the CPUs)")
    g.add_argument("--no-resume", action="store_true",
                   help="track again even where results saved in out/.tracking/ are still valid")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", dest="assignments",
                   help="set one key of the settings tree (e.g. tracking.template.min_score=0.8; repeat as needed; "
                        "kinodigit settings lists them); after trial.toml's [settings] and the options above")


def cli_settings(args, base=None):
    """The settings tree of a command: ``base`` (the trial's, or the defaults), then its options, then ``--set``.

    Raises
    ------
    ValueError
        A bad option value or ``--set`` assignment (the message names it).
    """
    from .settings import RunSettings, apply_overrides

    base = RunSettings() if base is None else base
    options = {**RUN_OPTIONS, **TRACKING_OPTIONS}
    given = [f"{key}={_toml_value(getattr(args, name))}" for name, key in options.items()
             if getattr(args, name, None) is not None]
    settings = apply_overrides(base, given, where="option")
    return apply_overrides(settings, getattr(args, "assignments", []) or [])


def _toml_value(v) -> str:
    import tomli_w

    return tomli_w.dumps({"v": v}).split("=", 1)[1].strip()


#: Subcommands kept in modules of their own (``kinodigit.<name>``), one line each. Each module has
#: ``COMMAND`` (the subcommand's name), ``add_parser(subparsers)`` (adds its sub-parser) and
#: ``run(args, progress) -> int`` (the exit code; raises one of ``INPUT_ERRORS`` on bad input).
_COMMAND_MODULES: tuple[str, ...] = (
    "cmd_track",
    "cmd_sync",
    "cmd_settings",
    "calibrate",
    "cmd_calibrate_lens",
    "export",
    "cmd_review",
    "cmd_bench",
    "cmd_report",
)


def _command_modules() -> dict:
    import importlib

    return {name: importlib.import_module(f".{name}", __package__) for name in _COMMAND_MODULES}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kinodigit",
        description="Semi-automatic 3-D digitizer for athletes filmed by two or more synchronised cameras.",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    parser.add_argument("-v", "--verbose", action="store_true", help="log what each stage does")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("synth", help="render a synthetic trial with exact ground truth")
    p.add_argument("out", type=Path, help="trial folder to create (empty or absent)")
    p.add_argument("--replace", action="store_true", help="replace OUT if it is an earlier synthetic trial")
    p.add_argument("--names", type=Path, default=None, metavar="FILE",
                   help='the trial\'s own landmark names: a TOML file of lines model_name = "trial name" '
                        "(as under [body.landmarks]); trial.toml gets the mapping back")
    _synth_arguments(p)

    p = sub.add_parser("run", help="track, triangulate, smooth and compute kinematics of a trial")
    p.add_argument("trial", type=Path, help="trial folder (see docs/trial-format.md)")
    _run_arguments(p)

    p = sub.add_parser(
        "demo", help="render a synthetic trial, seed it, run it and print its errors",
        description="Render a synthetic trial (three cameras 120 degrees apart unless --cameras or --angle-deg "
                    "is given), seed it with simulated clicks, run it and print its errors against the truth.",
    )
    p.add_argument("out", type=Path, nargs="?", default=Path("kinodigit-demo"),
                   help="trial folder to create (default ./kinodigit-demo; an earlier demo there is replaced)")
    p.add_argument("--click-sigma-px", type=_click_sigma, default=None, metavar="PX",
                   help="simulated click error per axis in px (default 0.5, markerless 1), or 'operator': the "
                        "paper's 2 mm operator error on the digitizer (kinodigit.bench.operator_sigma_px)")
    p.add_argument("--review-rounds", type=int, default=2,
                   help="rounds in which the simulated operator re-clicks landmarks lost while in view (default 2)")
    _synth_arguments(p)
    _run_arguments(p)
    for module in _command_modules().values():
        module.add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from .pipeline import INPUT_ERRORS

    try:
        synth = _synth_settings(args) if args.command in ("synth", "demo") else None
        settings = cli_settings(args) if args.command == "demo" else None
    except (ValueError, TypeError) as exc:
        parser.error(str(exc))  # exits 2 with the usage line
    progress = _Progress(enabled=not args.quiet and sys.stderr.isatty())
    modules = {getattr(m, "COMMAND", None): m for m in _command_modules().values()}
    try:
        if args.command in modules:
            code = modules[args.command].run(args, progress)
            progress.close()
            return code
        if args.command == "synth":
            from .synthtrial import make_synthetic_trial, read_landmark_names

            names = read_landmark_names(args.names) if args.names is not None else None
            folder = make_synthetic_trial(args.out, settings=synth, replace=args.replace, progress=progress,
                                          names=names)
            print(f"synthetic trial written to {folder}")
        elif args.command == "run":
            from .pipeline import run_trial, write_outputs
            from .trial import TrialError, read_trial

            spec = read_trial(args.trial) if Path(args.trial).is_dir() else None
            try:
                settings = cli_settings(args, spec.settings if spec is not None else None)
            except ValueError as exc:
                raise TrialError(str(exc)) from None
            result = run_trial(args.trial, settings=settings, progress=progress, workers=args.workers,
                               resume=not args.no_resume)
            paths = write_outputs(args.trial, result)
            progress.close()
            for path in paths:
                print(f"wrote {path}")
            from .cmd_track import report_agreement, report_body, report_skipped

            report_body(result.recon.body, args.trial)
            report_agreement(result.tracks, result.spec.camera_names, args.trial)
            return report_skipped(result.skipped)
        elif args.command == "demo":
            from .demo import run_demo

            sigma = args.click_sigma_px
            if sigma == "operator":
                from .bench import operator_sigma_px

                sigma = operator_sigma_px(synth.image_size[0])
            demo = run_demo(args.out, synth_settings=synth, run_settings=settings, click_sigma_px=sigma,
                            review_rounds=args.review_rounds, progress=progress)
            progress.close()
            print(f"demo trial: {demo.folder}")
            print(demo.table)
    except INPUT_ERRORS as exc:
        progress.close()
        print(f"kinodigit: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a read-only folder, a full disk: name the file and what to do
        progress.close()
        print(f"kinodigit: error: {_os_error_text(exc)}", file=sys.stderr)
        return 2
    return 0


def _os_error_text(exc: OSError) -> str:
    """One line for an OSError: the file, the reason, and what to do."""
    import errno

    where = exc.filename if exc.filename is not None else "a file"
    reason = exc.strerror or str(exc)
    hint = {errno.ENOSPC: "free some space or write the trial elsewhere",
            errno.EDQUOT: "free some space or write the trial elsewhere",
            errno.EACCES: "make the folder writable (or copy the trial to a folder you can write)",
            errno.EPERM: "make the folder writable (or copy the trial to a folder you can write)",
            errno.EROFS: "copy the trial to a writable disk"}.get(exc.errno, "check the path and the disk")
    return f"{where}: {reason} ({hint})"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
