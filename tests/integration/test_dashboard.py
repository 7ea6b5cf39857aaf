#!/usr/bin/env python3
"""epsil dashboard in a real browser beside a running stack.

`epsil dashboard` (net profile, its own domain) serves the page; headless Chromium loads it and
the page posts what it drew to /api/drawn every second. `epsil up --profile net` then runs the
stack; the test checks that the drawn bins advance during the run, that every sample the page
says it drew equals the recording's value of that cycle (dashboard_check), that the run's
links (recording, analysis plots) reach the page after the run, and takes a screenshot of a
fresh load (the whole run from the dashboard's ring) as an artefact.
Exit 77 (skip) when chromium is not installed."""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

ap = argparse.ArgumentParser()
ap.add_argument("--epsil", required=True)
ap.add_argument("--checker", required=True)
ap.add_argument("--domain", type=int, required=True)
ap.add_argument("--port", type=int, required=True)
ap.add_argument("--png", required=True)
ap.add_argument("--duration", type=float, default=8)
a = ap.parse_args()

chromium = shutil.which("chromium") or shutil.which("chromium-browser")
if not chromium:
    print("skip: chromium is not installed")
    sys.exit(77)

work = tempfile.mkdtemp(prefix="epsil-it-dash-")
run_dir = os.path.join(work, "run")
os.makedirs(run_dir)
base = f"http://127.0.0.1:{a.port}"
procs = []
fails = 0


def check(what, ok):
    global fails
    print(("ok  : " if ok else "FAIL: ") + what, flush=True)
    if not ok:
        fails += 1
    return ok


def get(path):
    try:
        with urllib.request.urlopen(base + path, timeout=5) as r:
            return r.read()
    except OSError:
        return None


def get_json(path):
    b = get(path)
    try:
        return json.loads(b) if b else None
    except ValueError:
        return None


def browser(*extra):
    prof = tempfile.mkdtemp(prefix="chr-", dir=work)
    return [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
            "--no-first-run", "--user-data-dir=" + prof, "--window-size=1400,1480", "--hide-scrollbars",
            *extra]


def cleanup():
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


try:
    dash_log = open(os.path.join(work, "dashboard.log"), "w")
    dash = subprocess.Popen([a.epsil, "dashboard", "--profile", "net", "--domain", str(a.domain), "--port",
                             str(a.port), "--run-dir", run_dir, "--for", "55"], stdout=dash_log, stderr=subprocess.STDOUT)
    procs.append(dash)
    t0 = time.monotonic()
    while get("/") is None and time.monotonic() - t0 < 10 and dash.poll() is None:
        time.sleep(0.1)
    live = subprocess.Popen(browser("--remote-debugging-port=0", base + "/"), stdout=subprocess.DEVNULL,
                            stderr=open(os.path.join(work, "chromium-live.log"), "w"))
    procs.append(live)
    check("the dashboard serves its page", get("/") is not None)
    page = get("/") or b""
    check("  which loads dygraphs from the system's JavaScript dir",
          b"/javascript/dygraphs/dygraph.min.js" in page and get("/javascript/dygraphs/dygraph.min.js") is not None)
    check("  and nothing outside it", get("/javascript/../../etc/passwd") is None and get("/run/../x") is None)

    # the page must be live before the run: Chromium starts slowly on a loaded machine
    session = None
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30:
        d = get_json("/api/drawn")
        if d and d.get("session") and d.get("frames", 0) > 0:
            session = d["session"]
            break
        time.sleep(0.25)
    if not check(f"the page in headless Chromium gets frames and reports what it drew "
                 f"({time.monotonic() - t0:.1f} s after the checks above)", session is not None):
        raise SystemExit(1)
    up = subprocess.Popen([a.epsil, "up", "--profile", "net", "--duration", str(a.duration), "--domain",
                           str(a.domain), "--run-dir", run_dir], stdout=open(os.path.join(work, "up.log"), "w"),
                          stderr=subprocess.STDOUT)
    procs.append(up)
    seen = []  # (bins drawn, newest drawn bin's seq) while the run goes
    while up.poll() is None:
        d = get_json("/api/drawn")
        if d and d.get("session") == session and d.get("last_bin"):
            if not seen or d["last_bin"]["seq"] != seen[-1][1]:
                seen.append((d["bins"], d["last_bin"]["seq"]))
        time.sleep(0.5)
    check(f"epsil up ran (exit {up.returncode})", up.returncode == 0)
    seqs = [s for _, s in seen]
    check(f"the drawn charts advanced during the run ({len(seen)} distinct newest bins, seq "
          f"{seqs[0] if seqs else '-'} .. {seqs[-1] if seqs else '-'})",
          len(seen) >= 2 and seqs == sorted(seqs) and seqs[-1] > seqs[0])

    # after the run: the recording and the plots linked, and the page shows them
    t0 = time.monotonic()
    links = []
    drawn = None
    while time.monotonic() - t0 < 20:
        f = get_json("/api/frame?after=999999999")
        links = f["run"]["links"] if f else []
        drawn = get_json("/api/drawn")
        if links and drawn and drawn.get("links", 0) > 0:
            break
        time.sleep(0.5)
    names = [l["name"] for l in links]
    check(f"after the run the frame links the recording and the plots ({len(names)} files)",
          "recording.h5" in names and "plots/forces.png" in names)
    check("  and the page has them", bool(drawn) and drawn.get("links", 0) == len(links) and drawn.get("run") == "ended")
    rec = get("/run/recording.h5")
    check("  the recording is served as the file", rec is not None and rec[:8] == b"\x89HDF\r\n\x1a\n")
    plot = get("/run/plots/forces.png")
    check("  and a plot as a PNG", plot is not None and plot[:8] == b"\x89PNG\r\n\x1a\n")

    # every sample the page drew is the recording's value of its cycle
    drawn_path = os.path.join(work, "drawn.json")
    with open(drawn_path, "w") as fh:
        json.dump(drawn or {}, fh)
    n = len((drawn or {}).get("samples", {}).get("rack_pos_m", []))
    r = subprocess.run([a.checker, os.path.join(run_dir, "recording.h5"), drawn_path], capture_output=True, text=True)
    sys.stdout.write(r.stdout)
    check(f"the drawn rack position and wheel angle samples ({n} + ...) are the recording's rows of their seq",
          r.returncode == 0)
    live.send_signal(signal.SIGTERM)
    live.wait(timeout=10)

    # a fresh load after the run: the ring's bins, the links; the screenshot is kept
    if os.path.exists(a.png):
        os.unlink(a.png)
    shot = subprocess.run(browser("--timeout=7000", "--screenshot=" + a.png, base + "/"),
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=45)
    size = os.path.getsize(a.png) if os.path.exists(a.png) else 0
    check(f"screenshot {a.png} ({size} bytes)", size > 20000)
finally:
    cleanup()
    if fails == 0:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"(logs kept in {work})")
print(f"{'FAIL' if fails else 'ok'}: dashboard test, {fails} failure(s)")
sys.exit(1 if fails else 0)
