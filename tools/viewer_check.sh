#!/usr/bin/env bash
# Check that a flight recording renders in Rerun's web viewer, in headless Chromium, and save a screenshot.
#
#   tools/viewer_check.sh [FILE.rrd] [OUT.png]
#
# Without FILE.rrd a synthetic flight is recorded first (companion.recording._synthetic). OUT.png defaults to
# docs/img/viewer.png. Needs Debian's `chromium` (apt-get install -y chromium) and the project's venv.
# Everything binds 127.0.0.1 on free ports; both servers are stopped on exit. Not part of pytest.
#
# Steps: (1) `rerun --serve-web --bind 127.0.0.1 --web-viewer-port W --port G FILE BLUEPRINT.rbl` (the blueprint
# from `companion review`, framed top-down on this flight); (2) Chromium headless with SwiftShader WebGL
# (`--enable-unsafe-swiftshader --use-angle=swiftshader`) driven over the DevTools protocol on a pipe; (3) open
# the viewer URL, wait WAIT_S (default 30) seconds for the wasm viewer to load the recording, then capture
# screenshots 5 s apart until two agree and the map is on screen (it has finished loading); (4) fail unless the
# screenshot is a PNG with enough distinct colours and the map's dark background (not the loading or welcome
# screen: on a busy machine the viewer can show its static welcome page for a while before the file arrives).
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$here/.venv/bin/python}
rerun_bin=${RERUN:-$here/.venv/bin/rerun}
chromium_bin=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
wait_s=${WAIT_S:-30}
out=${2:-$here/docs/img/viewer.png}

if [ -z "$chromium_bin" ]; then
  echo "viewer_check: chromium not found (apt-get update && apt-get install -y chromium)" >&2
  exit 2
fi

work=$(mktemp -d /tmp/companion-viewer-check.XXXXXX)
export XDG_CONFIG_HOME=$work/config XDG_CACHE_HOME=$work/cache  # keep rerun's analytics state out of $HOME
"$rerun_bin" analytics disable >/dev/null 2>&1 || true
rerun_pid=
cleanup() {
  # rerun runs in its own session (setsid): end the whole group, the venv wrapper and the real binary
  if [ -n "$rerun_pid" ]; then kill -- "-$rerun_pid" 2>/dev/null || true; wait "$rerun_pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

rrd=${1:-}
if [ -z "$rrd" ]; then
  rrd=$work/synthetic.rrd
  "$py" - "$rrd" <<'PY'
import sys
from companion.recording import FlightRecorder
from companion.recording._synthetic import fly_synthetic
rec = FlightRecorder(sys.argv[1])
fly_synthetic(rec)
rec.close(timeout_s=30.0)
print(f"viewer_check: recorded a synthetic flight: {rec.status}")
PY
fi

free_port() { "$py" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
web_port=$(free_port)
grpc_port=$(free_port)
"$here/.venv/bin/companion" review "$rrd" --dry-run --blueprint-out "$work/companion.rbl" >/dev/null

setsid "$rerun_bin" --serve-web --bind 127.0.0.1 --web-viewer-port "$web_port" --port "$grpc_port" \
  "$rrd" "$work/companion.rbl" >"$work/rerun.log" 2>&1 &
rerun_pid=$!

url="http://127.0.0.1:$web_port/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A$grpc_port%2Fproxy"
mkdir -p "$(dirname "$out")"
"$py" - "$chromium_bin" "$url" "$out" "$wait_s" "$web_port" "$work/chromium-profile" <<'PY'
"""Drive headless Chromium over the DevTools protocol on a pipe (fd 3 in, fd 4 out; NUL-separated JSON)."""
import base64, json, os, subprocess, sys, time, urllib.request

chromium, url, out, wait_s, web_port, profile = sys.argv[1:4] + [float(sys.argv[4])] + sys.argv[5:7]

deadline = time.monotonic() + 30.0
while True:  # the web viewer's HTTP server is up
    try:
        urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=1.0).read(100)
        break
    except OSError:
        if time.monotonic() > deadline:
            sys.exit("viewer_check: rerun's web viewer did not come up (see rerun.log)")
        time.sleep(0.2)

import fcntl


def high(fd):  # move a pipe end above fds 3 and 4, which chromium expects the pipe on
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 100)
    os.close(fd)
    return moved


to_chrome_r, to_chrome_w = (high(fd) for fd in os.pipe())
from_chrome_r, from_chrome_w = (high(fd) for fd in os.pipe())
os.dup2(to_chrome_r, 3)
os.dup2(from_chrome_w, 4)
proc = subprocess.Popen(
    [chromium, "--headless=new", "--no-sandbox", "--disable-gpu-sandbox", "--enable-unsafe-swiftshader",
     "--use-angle=swiftshader", "--remote-debugging-pipe", "--window-size=1600,1000", "--hide-scrollbars",
     "--no-first-run", "--no-default-browser-check", f"--user-data-dir={profile}", "about:blank"],
    pass_fds=(3, 4), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
)
os.close(3); os.close(4); os.close(to_chrome_r); os.close(from_chrome_w)
buf = b""
next_id = 0


def call(method, session=None, **params):
    global buf, next_id
    next_id += 1
    msg = {"id": next_id, "method": method, "params": params}
    if session:
        msg["sessionId"] = session
    os.write(to_chrome_w, json.dumps(msg).encode() + b"\0")
    while True:
        while b"\0" not in buf:
            chunk = os.read(from_chrome_r, 1 << 20)
            if not chunk:
                sys.exit(f"viewer_check: chromium closed the DevTools pipe during {method}")
            buf += chunk
        raw, buf = buf.split(b"\0", 1)
        reply = json.loads(raw)
        if reply.get("id") == next_id:
            if "error" in reply:
                sys.exit(f"viewer_check: {method}: {reply['error']}")
            return reply["result"]


try:
    target = call("Target.createTarget", url="about:blank")["targetId"]
    session = call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
    call("Page.enable", session)
    call("Emulation.setDeviceMetricsOverride", session, width=1600, height=1000, deviceScaleFactor=1, mobile=False)
    call("Page.navigate", session, url=url)
    time.sleep(wait_s)
    # the viewer streams the file in; on a busy machine it may still be loading (or still on its welcome page):
    # wait until two screenshots 5 s apart agree and show the map (up to 5 more minutes)
    import io

    import matplotlib.image as mpimg

    def map_shown(png):  # the companion map's background is dark (24, 26, 30); rerun's own pages are light
        img = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
        return float((img.mean(axis=-1) < 0.2).mean()) > 0.10

    data = base64.b64decode(call("Page.captureScreenshot", session, format="png")["data"])
    for _ in range(60):
        time.sleep(5.0)
        again = base64.b64decode(call("Page.captureScreenshot", session, format="png")["data"])
        if again == data and map_shown(again):
            break
        data = again
    with open(out, "wb") as f:
        f.write(data)
    call("Browser.close")
finally:
    try:
        proc.wait(5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
print(f"viewer_check: screenshot {out} ({len(data)} bytes)")
PY

# A loading screen is nearly one colour; the rendered viewer (map, plots, text) has many.
"$py" - "$out" <<'PY'
import sys
import matplotlib.image as mpimg
import numpy as np
img = mpimg.imread(sys.argv[1])[..., :3]
colours = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
dark = float((img.mean(axis=-1) < 0.2).mean())
print(f"viewer_check: {img.shape[1]}x{img.shape[0]} px, {colours} distinct colours, {dark:.0%} dark (the map)")
if colours < 200:
    sys.exit("viewer_check: FAILED: the screenshot looks like an empty or loading page")
if dark < 0.10:
    sys.exit("viewer_check: FAILED: no map on screen (rerun's loading or welcome page?); raise WAIT_S")
print("viewer_check: OK")
PY
