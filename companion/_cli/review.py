"""`companion review FILE.rrd`: open the Rerun viewer on a recording, with the companion blueprint.

Runs ``rerun --bind 127.0.0.1 FILE.rrd BLUEPRINT.rbl`` (the blueprint frames the map top-down on this flight; it
goes to a temporary directory, removed when the viewer exits, unless ``--blueprint-out`` is given).
``--web`` serves the web viewer on 127.0.0.1 instead of opening the native one; ``--dry-run`` prints the command.

Rerun's viewer also starts a gRPC server for logging SDKs, which by default listens on every interface (0.0.0.0):
``--bind`` keeps it on 127.0.0.1 unless asked otherwise. On a machine with no display (no ``DISPLAY``,
``WAYLAND_DISPLAY`` or ``WAYLAND_SOCKET``) the native viewer cannot start (rerun fails with a winit error): this
says so and suggests ``--web`` instead.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Sequence

HELP = "open a recorded flight (.rrd) in the Rerun viewer with the companion layout"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", metavar="FILE.rrd")
    parser.add_argument("--dry-run", action="store_true", help="print the viewer command and exit")
    parser.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 instead")
    parser.add_argument("--web-viewer-port", type=int, default=9090, metavar="PORT", help="port of the web viewer")
    parser.add_argument(
        "--bind",
        default="127.0.0.1",
        metavar="ADDR",
        help="address the viewer's servers listen on (0.0.0.0: every interface)",
    )
    parser.add_argument(
        "--blueprint-out",
        metavar="FILE.rbl",
        help="keep the blueprint here (default: a temporary file, removed afterwards)",
    )


def rerun_executable() -> str:
    """The ``rerun`` next to this interpreter (the venv's), else the one on PATH."""
    candidate = os.path.join(sysconfig.get_path("scripts"), "rerun")
    if os.path.exists(candidate):
        return candidate
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the `rerun` viewer is not installed (pip install rerun-sdk)")
    return found


def viewer_command(
    recording: str, blueprint: str, *, web: bool = False, web_viewer_port: int = 9090, bind: str = "127.0.0.1"
) -> list[str]:
    cmd = [rerun_executable(), "--bind", bind]
    if web:
        cmd += ["--serve-web", "--web-viewer-port", str(web_viewer_port)]
    return [*cmd, recording, blueprint]


def has_display(env: dict[str, str] | None = None) -> bool:
    """Whether a native window can open here (on Linux: an X11 or Wayland display is set)."""
    env = dict(os.environ) if env is None else env
    if not sys.platform.startswith("linux"):
        return True
    return any(env.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def run(args: argparse.Namespace) -> int:
    from companion.recording._blueprint import save_blueprint
    from companion.recording._reader import read_recording
    from companion.recording._summary import arrays_from_recording

    rec = read_recording(args.recording)  # a bad FILE raises ConfigError -> exit 2
    if not args.web and not args.dry_run and not has_display():
        print(
            "companion review: no display here (DISPLAY/WAYLAND_DISPLAY unset), so the native viewer cannot open; "
            f"use `companion review {shlex.quote(args.recording)} --web` and open http://127.0.0.1:"
            f"{args.web_viewer_port} in a browser (over ssh: ssh -L {args.web_viewer_port}:127.0.0.1:"
            f"{args.web_viewer_port} ...)",
            file=sys.stderr,
        )
        return 2
    arrays = arrays_from_recording(rec)
    down_m = float(arrays.vehicle_pos_ned_m[:, 2].mean()) if len(arrays.vehicle_pos_ned_m) else 0.0
    with tempfile.TemporaryDirectory(prefix="companion-review-") as tmp:
        # a dry run prints a command for later: its blueprint must outlive this process
        keep = args.blueprint_out or (
            os.path.join(tempfile.mkdtemp(prefix="companion-review-"), "companion.rbl") if args.dry_run else None
        )
        out = keep or os.path.join(tmp, "companion.rbl")
        save_blueprint(
            out,
            app_id=rec.application_id,
            bounds_ned_m=_bounds(arrays, _drawn_extras(rec)),
            down_m=down_m,
            limits=_limits(rec),
            grid_m=_scale_m(rec),
        )
        try:
            cmd = viewer_command(
                args.recording, out, web=args.web, web_viewer_port=args.web_viewer_port, bind=args.bind
            )
        except FileNotFoundError as exc:
            print(f"companion review: {exc}", file=sys.stderr)
            return 1
        if args.dry_run:
            print(shlex.join(cmd))
            return 0
        return subprocess.call(cmd)


def _drawn_extras(rec: object) -> list[object]:
    """North/east points of what else the map draws: the initial circle's box and the scale bar."""
    import numpy as np

    out: list[object] = []
    if "world/circles/initial" in rec:  # type: ignore[operator]
        c = rec["world/circles/initial"]  # type: ignore[index]
        n, e, r = (c.last(k) for k in ("centre_north_m", "centre_east_m", "radius_m"))
        if None not in (n, e, r):
            out.append(np.array([[n - r, e - r], [n + r, e + r]], dtype=float))
    if "world/scale" in rec:  # type: ignore[operator]
        strip = rec["world/scale"].last("LineStrips3D:strips")  # type: ignore[index]
        if strip:
            out.append(np.asarray(strip, dtype=float).reshape(-1, 3)[:, :2])
    return out


def _limits(rec: object) -> dict[str, object] | None:
    """The vehicle's limits as the recording stores them (``limits``), or None."""
    if "limits" not in rec:  # type: ignore[operator]
        return None
    e = rec["limits"]  # type: ignore[index]
    names = ("v_min_mps", "v_max_mps", "r_min_m", "accel_body_x_mps2", "accel_body_y_mps2")
    return {k: v for k in names if (v := e.last(k)) is not None}


def _scale_m(rec: object) -> float | None:
    """The length of the map's scale bar (``world/scale``), so the grid has the same spacing; or None."""
    if "world/scale" not in rec:  # type: ignore[operator]
        return None
    length = rec["world/scale"].last("length_m")  # type: ignore[index]
    return float(length) if length is not None else None


def _bounds(a: object, extra: Sequence[object] = ()) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """North/east bounds of the vehicle, the plans, the target circle and ``extra`` (n, 2) north/east points."""
    import numpy as np

    pts = [a.vehicle_pos_ned_m[:, :2]]  # type: ignore[attr-defined]
    for p in a.plans:  # type: ignore[attr-defined]
        pts.append(np.stack([p.north_m, p.east_m], axis=-1))
    c, r = a.target_centre_ne_m, a.target_radius_m  # type: ignore[attr-defined]
    if c is not None and r is not None:
        pts.append(np.array([[c[0] - r, c[1] - r], [c[0] + r, c[1] + r]]))
    pts += list(extra)
    allp = np.concatenate([p for p in pts if len(p)]) if any(len(p) for p in pts) else None
    if allp is None:
        return None
    return ((float(allp[:, 0].min()), float(allp[:, 0].max())), (float(allp[:, 1].min()), float(allp[:, 1].max())))
