"""``jvtrack stereo demo | register | track | serve``: the chapter-7 system on the command line.

Contracts (relied on by users and tests):

- ``stereo demo --out DIR [--frames N]`` writes ``metrics.json`` (at least ``frames,
  tracked_fraction, tip_rmse_mm, led_rmse_mm, pairs_per_second``), ``trajectory.csv``,
  ``tip_path.png``, ``errors.png``, ``stereo.mp4`` (both cameras side by side, every pair,
  detections drawn), ``table.json`` and ``pivot.json``, and the inputs it tracked:
  ``left.mp4``, ``right.mp4`` (FFV1, lossless) and ``stereo.json`` (the rig, as ``calibrate
  stereo`` writes it); it prints the ``stereo track`` command that tracks them again and
  writes DIR/tracked.csv, equal to trajectory.csv (``stereo_demo.track_command``).
- ``stereo register --calib stereo.json --left L.png --right R.png --out table.json``.
- ``stereo track --calib stereo.json [--table table.json] --left L --right R --out traj.csv
  [--serve HOST:PORT] [--token T] [--igtl [HOST:]PORT] [--smooth none|mean|kalman]
  [--tip-offset D | --pivot pivot.json] [--fps F]``: L, R are two videos, two image folders
  or two camera indices (``jvtrack.stereo.sources``: decoded or grabbed in background
  threads; a pair one camera dropped is left out, its frame number skipped); traj.csv
  columns ``jvtrack.server.schema.COLUMNS`` then ``t`` (seconds since the first pair),
  when smoothing ``smooth_x, smooth_y, smooth_z``, and ``capture_time`` (the cameras' grab,
  Unix time; empty for files).
- ``stereo serve --replay traj.csv [--host H] [--port P] [--token T] [--once] [--igtl
  [HOST:]PORT]``.
- ``--igtl [HOST:]PORT`` (bare: 127.0.0.1:18944; a bare port binds loopback) also serves each
  pose over OpenIGTLink (``jvtrack.server.igtl_server``): TRANSFORM ``ScalpelTipToTable``
  (``ScalpelTipToCamera`` when ``stereo track`` has no ``--table``), POINT ``ScalpelLeds``,
  STRING ``ScalpelStatus``.
"""
from __future__ import annotations

import sys

from jvtrack.cli import outputs, progress

DEMO_FILES = ("metrics.json", "trajectory.csv", "tip_path.png", "errors.png", "stereo.mp4",
              "table.json", "pivot.json", "left.mp4", "right.mp4", "stereo.json")


def register(subparsers) -> None:
    """Add ``stereo`` (demo, register, track, serve) to an argparse subparsers object."""
    p = subparsers.add_parser(
        "stereo", help="stereo LED scalpel tracking (chapter 7): demo, register, track, serve",
        description="Track a scalpel with three LEDs in two calibrated cameras, register the "
                    "rig to the operating table, stream the poses to the AR viewer.")
    sub = p.add_subparsers(dest="stereo_command", required=True)

    d = sub.add_parser("demo", help="simulate the rig, track, and report (mm)",
                       description="Render the simulated rig (registration images, a pivot "
                                   "recording and a tracing path with hidden LEDs), track it "
                                   "and write metrics, trajectory.csv, plots and stereo.mp4 "
                                   "(every pair, detections drawn). Also writes what it "
                                   "tracked: left.mp4 and right.mp4 (FFV1, lossless, so "
                                   "large: hundreds of MB at 240 pairs; OpenCV's lossy mp4v "
                                   "would move the LEDs' centers; ffmpeg and VLC play FFV1, "
                                   "browsers do not), stereo.json (the rig, as 'calibrate "
                                   "stereo' writes it), table.json and pivot.json, and prints "
                                   "the 'stereo track' command that reproduces trajectory.csv "
                                   "from them.")
    d.add_argument("--out", default="jvtrack-stereo-demo", help="output folder")
    d.add_argument("--frames", type=int, default=240, help="pairs of the tracing path (240)")
    d.add_argument("--seed", type=int, default=0, help="noise seed")
    d.set_defaults(func=run_demo)

    r = sub.add_parser("register", help="register a calibrated rig to the table's fiducials",
                       description="Find the four ArUco fiducials in one image per camera and "
                                   "solve the cameras' poses in the table frame (LM).")
    r.add_argument("--calib", required=True, help="stereo calibration JSON")
    r.add_argument("--left", required=True, help="left image")
    r.add_argument("--right", required=True, help="right image")
    r.add_argument("--out", required=True, help="table.json to write")
    r.set_defaults(func=run_register)

    t = sub.add_parser("track", help="track LED pairs from videos, folders or cameras",
                       description="Track the three LEDs and the tip; write traj.csv and "
                                   "optionally stream each pose over a WebSocket.")
    t.add_argument("--calib", required=True, help="stereo calibration JSON")
    t.add_argument("--table", help="table.json from 'stereo register' (output in the table "
                                   "frame; otherwise the left camera's)")
    t.add_argument("--left", required=True, help="left video, image folder or camera index")
    t.add_argument("--right", required=True, help="right video, image folder or camera index")
    t.add_argument("--out", required=True, help="traj.csv to write")
    t.add_argument("--serve", metavar="HOST:PORT", help="stream poses at ws://HOST:PORT/ws")
    t.add_argument("--token", help="token clients must present (required off loopback)")
    _igtl_option(t)
    t.add_argument("--smooth", choices=("none", "mean", "kalman"), default="none",
                   help="smoothed tip in smooth_* columns and in the stream (default none)")
    tip = t.add_mutually_exclusive_group()
    tip.add_argument("--tip-offset", type=float, default=0.0,
                     help="D of (7.7): LED center to tip along T/|T|, calibration units")
    tip.add_argument("--pivot", help="pivot.json (tip in the holder frame) instead of D")
    t.add_argument("--fps", type=float, help="recorded input rate: t = frame / fps (default: "
                                             "wall-clock time)")
    t.set_defaults(func=run_track)

    s = sub.add_parser("serve", help="stream a recorded traj.csv to the viewer, looping",
                       description="The pre-recorded trace for training: serve the viewer and "
                                   "replay traj.csv at its recorded rate.")
    s.add_argument("--replay", required=True, help="traj.csv to replay")
    s.add_argument("--host", default="127.0.0.1", help="address to bind (127.0.0.1)")
    s.add_argument("--port", type=int, default=8765, help="port (8765)")
    s.add_argument("--token", help="token clients must present (required off loopback)")
    s.add_argument("--once", action="store_true", help="one pass instead of looping")
    _igtl_option(s)
    s.set_defaults(func=run_serve)


def _igtl_option(parser):
    parser.add_argument("--igtl", metavar="[HOST:]PORT", nargs="?", const="18944",
                        help="also serve each pose over OpenIGTLink (3D Slicer's OpenIGTLinkIF, "
                             "PLUS): TRANSFORM ScalpelTipTo<Table|Camera>, POINT "
                             "ScalpelLeds, STRING ScalpelStatus; bare --igtl: 127.0.0.1:18944; "
                             "a bare port binds loopback (OpenIGTLink has no authentication)")


def _bar(desc):
    return lambda it: progress.bar(it, total=len(it) if hasattr(it, "__len__") else None,
                                   desc=desc, unit="pair")


def run_demo(args) -> int:
    from jvtrack.cli import stereo_demo

    if args.frames < 20:
        raise ValueError(f"--frames must be at least 20, got {args.frames}")
    out = outputs.check_folder(args.out, names=DEMO_FILES)
    m = stereo_demo.run_demo(out, frames=args.frames, seed=args.seed,
                      log=lambda s: print(s, file=sys.stderr), progress=_bar("rendering"))
    print(f"{m['frames']} pairs: tracked {m['tracked_fraction']:.3f} outside hidden-LED pairs, "
          f"tip RMS {m['tip_rmse_mm']:.3f} mm, LED RMS {m['led_rmse_mm']:.3f} mm, "
          f"{m['pairs_per_second']:.0f} pairs/s; hidden-LED pairs {m['hidden_led_frames']}: "
          f"{m['hidden_failed']} failed, {m['hidden_recovered']} recovered, "
          f"{m['wrong_tip_ok_frames']} wrong tips reported ok")
    print(f"wrote {', '.join(DEMO_FILES)} in {out}")
    print(f"to track the same inputs from the files: {stereo_demo.track_command(out)}")
    return 0


def _load_image(path, side):
    from pathlib import Path

    import cv2

    if not Path(path).is_file():
        raise FileNotFoundError(f"{side} image not found: {path}")
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{side} image cannot be read: {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def run_register(args) -> int:
    from jvtrack.stereo import rig, table

    out = outputs.check_file(args.out, option="--out", suffixes=(".json",))
    stereo_rig = rig.load_rig(args.calib)
    left, right = _load_image(args.left, "left"), _load_image(args.right, "right")
    if left.shape != right.shape:
        raise ValueError(f"left image is {left.shape[1]}x{left.shape[0]} but right is "
                         f"{right.shape[1]}x{right.shape[0]}")
    reg = table.register(stereo_rig, left, right)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.save(out, reg)
    print(f"registered: reprojection RMS left {reg.left.rms:.3f} px, right {reg.right.rms:.3f} "
          f"px; against the calibration: {reg.stereo_rotation_deg:.3f} deg, "
          f"{reg.stereo_translation:.3f} units")
    print(f"wrote {out}")
    return 0


def _host_port(text):
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--serve expects HOST:PORT, got {text!r}")
    return host, int(port)


def _igtl_address(text):
    """(host, port) of an --igtl value ``[HOST:]PORT`` (loopback without a host)."""
    host, sep, port = text.rpartition(":")
    if not port.isdigit() or (sep and not host) or int(port) > 65535:
        raise ValueError(f"--igtl expects [HOST:]PORT, got {text!r}")
    return (host.strip("[]") if sep else "127.0.0.1"), int(port)


def _open_igtl(text, reference):
    """The IGTLServer of an --igtl value, or None; says where it listens on stderr."""
    if text is None:
        return None
    try:
        from jvtrack.server.igtl_server import IGTLServer
    except ModuleNotFoundError as e:
        raise ValueError(f"--igtl needs {e.name}: pip install 'jvtrack[igtl]'") from None
    from jvtrack.server.pose_server import is_loopback

    host, port = _igtl_address(text)
    server = IGTLServer(host, port, reference=reference)
    note = "" if is_loopback(host) else " (not loopback: OpenIGTLink has no authentication)"
    print(f"OpenIGTLink at {server.address}{note}: ScalpelTipTo{reference}, ScalpelLeds, "
          "ScalpelStatus", file=sys.stderr)
    return server


def _check_token(host, token, option):
    """The server's rule in the command line's words: off loopback clients must present
    ``--token``, and a given token is not empty (``option`` named ``host``)."""
    from jvtrack.server.pose_server import is_loopback

    if token is not None and not token:
        raise ValueError("--token must not be empty")
    if token is None and not is_loopback(host):
        raise ValueError(f"{option} {host}: not a loopback address, so clients must present a "
                         "token: add --token T (e.g. python -c 'import secrets; "
                         "print(secrets.token_urlsafe(16))')")


def run_track(args) -> int:
    from jvtrack.server import schema
    from jvtrack.stereo import pipeline, pivot, rig, sources, table, track

    out = outputs.check_file(args.out, option="--out", suffixes=(".csv",))
    if args.serve:
        host, port = _host_port(args.serve)
        _check_token(host, args.token, "--serve")
    stereo_rig = rig.load_rig(args.calib)
    m = None if args.table is None else table.load_transform(args.table, stereo_rig)
    tip_holder = None if args.pivot is None else pivot.load(args.pivot)
    geom = pipeline.make_geometry(stereo_rig, T_table_left=m, tip_offset=args.tip_offset,
                                  tip_holder=tip_holder)
    if args.igtl is not None:
        _igtl_address(args.igtl)
    source = sources.StereoSource(args.left, args.right, image_size=stereo_rig.image_size)
    server = igtl = None
    try:
        if args.serve:
            from jvtrack.server import PoseServer

            server = PoseServer(host=host, port=port, token=args.token)
            print(f"streaming at {server.url}", file=sys.stderr)
        igtl = _open_igtl(args.igtl, "Table" if m is not None else "Camera")
        sinks = [s for s in (server, igtl) if s is not None]
        bar = progress.bar(iter(source), total=source.length, desc="tracking", unit="pair",
                           first_compiles=True)

        def publish(pair):
            message = schema.pair_message(pair)
            for sink in sinks:
                sink.publish(message)

        pairs = track.run(bar, geom, smooth=args.smooth, fps=args.fps,
                          on_pair=publish if sinks else None)
    finally:
        source.close()
        for sink in (server, igtl):
            if sink is not None:
                sink.close()
    if not pairs:
        raise ValueError("no stereo pairs were read")
    out.parent.mkdir(parents=True, exist_ok=True)
    schema.write_trajectory(out, (schema.pair_row(pair) for pair in pairs))
    ok = sum(pair.ok for pair in pairs)
    print(f"tracked {ok} of {len(pairs)} pairs; wrote {out}")
    if source.dropped_pairs:
        print(f"dropped {source.dropped_pairs} camera pairs (a failed grab or retrieve: left "
              f"{source.dropped['left']}, right {source.dropped['right']})")
    if source.ended:
        print(f"the input stopped early: {source.ended}", file=sys.stderr)
    return 0


def run_serve(args) -> int:
    from jvtrack.server import serve_replay

    _check_token(args.host, args.token, "--host")
    igtl = _open_igtl(args.igtl, "Table")
    try:
        serve_replay(args.replay, host=args.host, port=args.port, token=args.token,
                     loop=not args.once, igtl=igtl)
    finally:
        if igtl is not None:
            igtl.close()
    return 0
