"""The review server: token, paths, loopback only, the API over the store, re-track, a killed server."""

import json
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, distance_to_curve
from kinodigit import load_truth, read_seeds, read_tracks2d, read_trial, write_tracks2d
from kinodigit.review import ReviewServer, create_app

TOKEN = "t" * 32


@pytest.fixture
def client(tracked_trial):
    app = create_app(tracked_trial, token=TOKEN)
    return app.test_client(), tracked_trial


def _h():
    return {"X-Kinodigit-Token": TOKEN}


def _retrack(c, **sample):
    """Start a re-track through the API and wait (up to 30 s) until it is done; its final job state."""
    job = c.post("/api/retrack", json=sample, headers=_h()).json["job"]
    for _ in range(600):
        s = c.get(f"/api/job/{job}", headers=_h()).json
        if s["state"] != "running":
            break
        time.sleep(0.05)
    assert s["state"] == "done", s
    return s


@pytest.mark.parametrize("path", ["/", "/static/review.js", "/api/trial", "/api/frame/0/0", "/api/tracks/0",
                                  "/api/clicks", "/api/flagged", "/api/epipolar/0/0/0"])
def test_requests_without_the_token_are_refused(client, path):
    c, _ = client
    assert c.get(path).status_code == 403
    assert c.get(path + ("&" if "?" in path else "?") + "token=wrong" + "x" * 27).status_code == 403
    assert c.get(path, headers=_h()).status_code == 200
    assert c.get(path + "?token=" + TOKEN).status_code == 200


@pytest.mark.parametrize("path", ["/static/../trial.toml", "/static/..%2Ftrial.toml", "/static/%2e%2e/seeds.csv",
                                  "/static/trial.toml", "/api/frame/0/../../trial.toml", "/../../etc/passwd",
                                  "/static/..\\seeds.csv"])
def test_paths_outside_the_page_are_refused(client, path):
    c, _ = client
    r = c.get(path, headers=_h())
    assert r.status_code in (403, 404)
    assert b"format_version" not in r.data and b"camera,frame" not in r.data


def test_clicks_are_saved_before_the_answer_and_undo_restores(client):
    c, folder = client
    spec = read_trial(folder)
    r = c.post("/api/click", json={"camera": 1, "frame": 4, "landmark": 2, "x_px": 100.125, "y_px": 80.5},
               headers=_h())
    assert r.status_code == 200, r.json
    row = [s for s in read_seeds(folder, spec) if (s.camera, s.frame, s.landmark) == (1, 4, 2)]
    assert [(s.x_px, s.y_px) for s in row] == [(100.125, 80.5)]
    assert r.json["edit"]["after"]["status"] == "corrected"  # landmark 2 already has its click in camera 1
    assert c.post("/api/undo", json={}, headers=_h()).json["edit"]["n"] == r.json["edit"]["n"]
    assert not [s for s in read_seeds(folder, spec) if (s.camera, s.frame, s.landmark) == (1, 4, 2)]


@pytest.mark.parametrize("route, body, code, match", [
    ("/api/click", {"camera": 5, "frame": 0, "landmark": 0, "x_px": 1.0, "y_px": 1.0}, 400, "camera: expected an index"),
    ("/api/click", {"camera": 0, "frame": 0, "landmark": 0, "x_px": 1e6, "y_px": 1.0}, 400, "x_px: expected a number"),
    ("/api/click", {"camera": 0, "frame": 0, "landmark": 0, "y_px": 1.0}, 400, "x_px: expected a number"),
    ("/api/delete", {"camera": 0, "frame": 9, "landmark": 22}, 404, "no click of landmark"),
    ("/api/retrack", {"camera": 0, "frame": 9, "landmark": 22}, 404, "no click of landmark .* to re-track from"),
    ("/api/retrack", {"camera": 0, "frame": 999, "landmark": 0}, 400, "frame: expected an index"),
])
def test_bad_edits_get_a_message(client, route, body, code, match):
    c, _ = client
    r = c.post(route, json=body, headers=_h())
    assert r.status_code == code and re.search(match, r.json["error"]), r.json


def test_a_non_json_body_and_a_large_body_are_refused(client):
    c, folder = client
    before = (folder / "seeds.csv").read_bytes()
    assert c.post("/api/click", data="x=1", headers=_h()).status_code == 400
    assert c.post("/api/click", data=b"{" + b" " * 100_000 + b"}", headers={**_h(), "Content-Type":
                  "application/json"}).status_code == 413
    assert (folder / "seeds.csv").read_bytes() == before


def test_frames_tracks_and_epipolar_curves(client):
    c, folder = client
    info = c.get("/api/trial", headers=_h()).json
    assert info["calibrated"] and info["cameras"][0]["width"] == 512 and len(info["landmarks"]) == 23
    png = c.get("/api/frame/1/3", headers=_h()).data
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    tr = c.get("/api/tracks/0", headers=_h()).json
    assert len(tr["xy_px"]) == info["n_frames"] and len(tr["status"][0]) == 23
    truth = load_truth(folder)
    t, k = 5, int(np.flatnonzero(truth.visible[0, 5] & truth.visible[1, 5])[0])
    c.post("/api/click", json={"camera": 0, "frame": t, "landmark": k, "x_px": float(truth.points2d_px[0, t, k, 0]),
                               "y_px": float(truth.points2d_px[0, t, k, 1])}, headers=_h())
    curves = c.get(f"/api/epipolar/1/{t}/{k}", headers=_h()).json["curves"]
    assert [cv["camera"] for cv in curves] == [0]
    # the true view in B lies on the curve of A's exact point (true calibration; 0.01 px rounding in the JSON)
    assert distance_to_curve(truth.points2d_px[1, t, k], np.array(curves[0]["points"])) < 0.5


def test_retrack_changes_only_that_landmark_from_the_correction_on(client):
    c, folder = client
    spec = read_trial(folder)
    truth = load_truth(folder)
    T = truth.visible.shape[1]
    path = folder / "out" / "tracks2d.csv"
    xy, score, sigma, status = read_tracks2d(path, spec, T)
    conf = np.isin(status[0], (1, 3))  # seeded, tracked
    k = int(np.argmax(conf.sum(axis=0)))
    f = 12
    assert conf[6:, k].all()
    xy[0, f:, k] += (4.0, -3.0)  # a mistrack from frame f on
    write_tracks2d(path, spec, xy, score, sigma, status)
    before = path.read_text().splitlines()
    x, y = truth.points2d_px[0, f, k]
    c.post("/api/click", json={"camera": 0, "frame": f, "landmark": k, "x_px": float(x), "y_px": float(y)},
           headers=_h())
    s = _retrack(c, camera=0, frame=f, landmark=k)
    after = path.read_text().splitlines()
    changed = [i for i, (a, b) in enumerate(zip(before, after)) if a != b]
    rows = [after[i].split(",") for i in changed]
    assert {(r[0], r[2]) for r in rows} == {("A", spec.landmarks[k])}
    assert min(int(r[1]) for r in rows) == f and s["changed"][0] == f
    new_xy, _, _, new_st = read_tracks2d(path, spec, T)
    vis = truth.visible[0, f:, k] & np.isin(new_st[0, f:, k], (1, 2, 3))
    err = np.hypot(*(new_xy[0, f:, k] - truth.points2d_px[0, f:, k])[vis].T)
    assert vis.sum() >= 5 and np.max(err) < 0.5  # back on the marker (synthetic truth; tracker RMS ~0.05 px)


def _free_addresses():
    """This machine's non-loopback IPv4 addresses (empty if it has none)."""
    out = set()
    try:
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            out.add(info[4][0])
    except OSError:
        pass
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))  # no packet is sent: this only picks the outgoing interface
            out.add(s.getsockname()[0])
        except OSError:
            pass
    return sorted(a for a in out if not a.startswith("127."))


def test_the_server_listens_on_loopback_only(tracked_trial):
    server = ReviewServer(tracked_trial).start()
    try:
        with urllib.request.urlopen(server.url, timeout=10) as r:
            assert r.status == 200
        with pytest.raises(urllib.error.HTTPError, match="403"):
            urllib.request.urlopen(f"http://127.0.0.1:{server.port}/api/trial", timeout=10)
        for addr in _free_addresses():
            with socket.socket() as s:
                s.settimeout(2)
                assert s.connect_ex((addr, server.port)) != 0, f"reachable on {addr}"
        assert server._server.server_address[0] == "127.0.0.1"
    finally:
        server.stop()


def _post(base, token, route, body):
    req = urllib.request.Request(base + route, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json", "X-Kinodigit-Token": token})
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read())


def _start_cli_server(folder):
    proc = subprocess.Popen([sys.executable, "-m", "kinodigit.cli", "review", str(folder), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    m = re.search(r"(http://127\.0\.0\.1:\d+)/\?token=(\S+)", line)
    assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
    return proc, m.group(1), m.group(2)


def test_a_killed_server_never_loses_or_corrupts_a_saved_click(tracked_trial):
    """Clicks sent as fast as the server takes them; SIGKILL at a random moment, three times."""
    spec = read_trial(tracked_trial)
    rng = np.random.default_rng(11)
    acknowledged = {}
    for round_ in range(3):
        proc, base, token = _start_cli_server(tracked_trial)
        stop = threading.Event()

        in_flight = []

        def clicker(base=base, token=token, stop=stop, in_flight=in_flight, round_=round_):
            while not stop.is_set():
                key = (round_ % 2, int(rng.integers(0, 30)), int(rng.integers(0, 23)))
                xy = (float(rng.uniform(10, 500)), float(rng.uniform(10, 370)))
                in_flight[:] = [(key, xy)]
                try:
                    _post(base, token, "/api/click", {"camera": key[0], "frame": key[1], "landmark": key[2],
                                                      "x_px": xy[0], "y_px": xy[1]})
                except (OSError, urllib.error.URLError):
                    return  # the server is gone: this click was never acknowledged
                acknowledged[key] = xy
                in_flight.clear()

        th = threading.Thread(target=clicker)
        th.start()
        time.sleep(float(rng.uniform(0.5, 1.5)))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        stop.set()
        th.join(timeout=20)
        proc.stdout.close()
        proc.stderr.close()
        on_disk = {(s.camera, s.frame, s.landmark): (s.x_px, s.y_px) for s in read_seeds(tracked_trial, spec)}
        for key, xy in acknowledged.items():
            assert key in on_disk, f"round {round_}: acknowledged click {key} lost"
            # the acknowledged value, or the click in flight at the kill, which may have been saved
            assert on_disk[key] == xy or [(key, on_disk[key])] == in_flight, (round_, key, xy, on_disk[key])
        for key, xy in in_flight:
            if on_disk.get(key) == xy:
                acknowledged[key] = xy
    assert len(acknowledged) > 20
    proc, base, token = _start_cli_server(tracked_trial)  # a restarted server shows the same state
    try:
        with urllib.request.urlopen(f"{base}/api/clicks?token={token}", timeout=10) as r:
            shown = {(c["camera"], c["frame"], c["landmark"]): (c["x_px"], c["y_px"]) for c in json.loads(r.read())["clicks"]}
        for key, xy in acknowledged.items():
            assert_allclose(shown[key], xy, rtol=0, atol=0)  # exact: repr round-trip of the saved floats
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.parametrize("args, match", [
    (["review", "no-such-trial", "--no-browser"], "no-such-trial: no such trial folder"),
    (["review", ".", "--no-browser", "--port", "70000"], "--port: expected 0..65535, got 70000"),
])
def test_review_command_bad_input(args, match, capsys):
    from kinodigit.cli import main

    assert main(args) == 2
    assert re.search(match, capsys.readouterr().err)


def test_review_command_on_a_folder_without_trial_toml(tmp_path, capsys):
    from kinodigit.cli import main

    assert main(["review", str(tmp_path), "--no-browser"]) == 2
    assert "trial.toml" in capsys.readouterr().err


def test_seeding_a_fresh_trial_from_the_page(small_trial):
    """No seeds.csv and no tracks yet: the first clicks create seeds.csv, a re-track creates tracks2d.csv."""
    (small_trial / "seeds.csv").unlink()
    shutil.rmtree(small_trial / "out", ignore_errors=True)
    c = create_app(small_trial, token=TOKEN).test_client()
    assert c.get("/api/clicks", headers=_h()).json["clicks"] == []
    assert set(c.get("/api/tracks/0", headers=_h()).json["status"][0]) == {"missing"}
    truth = load_truth(small_trial)
    k = 0
    t = int(np.flatnonzero(truth.visible[0, :, k])[0])
    x, y = truth.points2d_px[0, t, k]
    r = c.post("/api/click", json={"camera": 0, "frame": t, "landmark": k, "x_px": float(x), "y_px": float(y)},
               headers=_h())
    assert r.json["edit"]["after"]["status"] == "seeded"
    s = _retrack(c, camera=0, frame=t, landmark=k)
    spec = read_trial(small_trial)
    xy, _, _, st = read_tracks2d(small_trial / "out" / "tracks2d.csv", spec, truth.visible.shape[1])
    ok = np.isin(st[0, :, k], (1, 3)) & truth.visible[0, :, k]
    assert ok.sum() >= 10 and s["done"] > 0
    assert np.max(np.hypot(*(xy[0, :, k] - truth.points2d_px[0, :, k])[ok].T)) < 0.5
    assert (st[1] == 0).all() and (st[0, :, 1:] == 0).all()  # nothing else was touched (all missing)


def test_two_tabs_never_lose_a_click(client):
    """Clicks of two tabs on different landmarks are all saved; one on a click the other changed is refused."""
    c, folder = client
    spec = read_trial(folder)
    seen = c.get("/api/clicks", headers=_h()).json  # both tabs load the same clicks
    assert seen["last_edit"] is None
    errors = []

    def tab(camera):
        for f in range(6):
            r = c.post("/api/click", json={"camera": camera, "frame": f, "landmark": 3, "x_px": 10.0 + f,
                                           "y_px": 20.0, "before": None}, headers=_h())
            if r.status_code != 200:
                errors.append(r.json)

    threads = [threading.Thread(target=tab, args=(cam,)) for cam in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    saved = {(s.camera, s.frame, s.landmark): s.x_px for s in read_seeds(folder, spec)}
    assert all(saved[(cam, f, 3)] == 10.0 + f for cam in (0, 1) for f in range(6))
    # tab 2 still thinks camera A, frame 2 has no click of landmark 3: its click there is refused
    r = c.post("/api/click", json={"camera": 0, "frame": 2, "landmark": 3, "x_px": 50.0, "y_px": 60.0,
                                   "before": None}, headers=_h())
    assert r.status_code == 409 and "changed in another tab" in r.json["error"]
    assert {(s.camera, s.frame, s.landmark): s.x_px for s in read_seeds(folder, spec)}[(0, 2, 3)] == 12.0
    r = c.post("/api/click", json={"camera": 0, "frame": 2, "landmark": 3, "x_px": 50.0, "y_px": 60.0,
                                   "before": {"x_px": 12.0, "y_px": 20.0, "status": "corrected"}}, headers=_h())
    assert r.status_code == 200 and r.json["edit"]["after"]["x_px"] == 50.0
    last = c.get("/api/clicks", headers=_h()).json["last_edit"]
    assert c.post("/api/undo", json={"n": last - 1}, headers=_h()).status_code == 409  # not the last edit
    r = c.post("/api/undo", json={"n": last}, headers=_h())
    assert r.status_code == 200 and r.json["edit"]["n"] == last and r.json["previous"] == last - 1
    bad = c.post("/api/click", json={"camera": 0, "frame": 2, "landmark": 3, "x_px": 5.0, "y_px": 6.0,
                                     "before": {"x_px": "a"}}, headers=_h())
    assert bad.status_code == 400 and "before: expected null or" in bad.json["error"]


def test_a_second_server_on_one_trial_is_refused_until_the_first_stops(tracked_trial):
    from kinodigit import TrialError

    first = ReviewServer(tracked_trial).start()
    try:
        with pytest.raises(TrialError, match=rf"another kinodigit review has this trial open \(pid \d+, port "
                                             rf"{first.port}\); use its page, or stop it first"):
            ReviewServer(tracked_trial)
    finally:
        first.stop()
    ReviewServer(tracked_trial).stop()  # the lock went with the first server


# -- estimated clicks ---------------------------------------------------------------------------------------
def test_marking_a_click_estimated_through_the_api_is_saved_and_undone(client):
    c, folder = client
    spec = read_trial(folder)
    r = c.post("/api/click", json={"camera": 1, "frame": 4, "landmark": 2, "x_px": 100.125, "y_px": 80.5},
               headers=_h())
    seen = r.json["edit"]["after"]
    r = c.post("/api/estimated", json={"camera": 1, "frame": 4, "landmark": 2, "estimated": True, "before": seen},
               headers=_h())
    assert r.status_code == 200, r.json
    assert r.json["edit"]["kind"] == "status" and r.json["edit"]["after"] == {**seen, "status": "estimated"}
    status = {(s.camera, s.frame, s.landmark): s.status for s in read_seeds(folder, spec)}
    assert status[(1, 4, 2)] == int(Status.ESTIMATED)
    shown = [x for x in c.get("/api/clicks", headers=_h()).json["clicks"] if (x["camera"], x["frame"]) == (1, 4)]
    assert [x["status"] for x in shown if x["landmark"] == 2] == ["estimated"]
    r = c.post("/api/estimated", json={"camera": 1, "frame": 4, "landmark": 2, "estimated": False,
                                       "before": {**seen, "status": "estimated"}}, headers=_h())
    assert r.json["edit"]["after"]["status"] == "corrected"  # landmark 2 has its seed in camera 1 already
    c.post("/api/undo", json={}, headers=_h())
    status = {(s.camera, s.frame, s.landmark): s.status for s in read_seeds(folder, spec)}
    assert status[(1, 4, 2)] == int(Status.ESTIMATED)


@pytest.mark.parametrize("body, code, match", [
    ({"camera": 5, "frame": 0, "landmark": 0, "estimated": True}, 400, "camera: expected an index"),
    ({"camera": 0, "frame": 0, "landmark": 0, "estimated": "true"}, 400, "estimated: expected true or false"),
    ({"camera": 0, "frame": 0, "landmark": 0}, 400, "estimated: expected true or false, got None"),
    ({"camera": 0, "frame": 9, "landmark": 22, "estimated": True}, 404, "no click of landmark .* to mark as estimated"),
    ({"camera": 0, "frame": 0, "landmark": 0, "estimated": True, "before": None}, 409, "changed in another tab"),
    ({"camera": 0, "frame": 0, "landmark": 0, "estimated": True, "before": {"x_px": 1}}, 400,
     "before: expected null or"),
])
def test_bad_estimated_edits_get_a_message(client, body, code, match):
    c, folder = client
    before = (folder / "seeds.csv").read_bytes()
    assert (0, 0, 0) in {(s.camera, s.frame, s.landmark) for s in read_seeds(folder, read_trial(folder))}
    r = c.post("/api/estimated", json=body, headers=_h())
    assert r.status_code == code and re.search(match, r.json["error"]), r.json
    assert (folder / "seeds.csv").read_bytes() == before


def test_a_retrack_from_an_estimated_click_is_refused(client):
    c, folder = client
    c.post("/api/click", json={"camera": 0, "frame": 9, "landmark": 3, "x_px": 100.0, "y_px": 80.0}, headers=_h())
    c.post("/api/estimated", json={"camera": 0, "frame": 9, "landmark": 3, "estimated": True}, headers=_h())
    tracks = (folder / "out" / "tracks2d.csv").read_bytes()
    r = c.post("/api/retrack", json={"camera": 0, "frame": 9, "landmark": 3}, headers=_h())
    assert r.status_code == 400 and "\n" not in r.json["error"]
    assert re.search(r"the click of landmark '\w+' at frame 9 in camera 'A' is an estimate \(the landmark is "
                     r"hidden there\), never a key frame: re-track from a click on a frame where it is visible",
                     r.json["error"]), r.json
    assert (folder / "out" / "tracks2d.csv").read_bytes() == tracks


def _mistracked(folder, f):
    """The trial's camera A tracks with a 5 px mistrack of its best-tracked landmark from frame ``f`` on."""
    spec = read_trial(folder)
    truth = load_truth(folder)
    path = folder / "out" / "tracks2d.csv"
    xy, score, sigma, status = read_tracks2d(path, spec, truth.visible.shape[1])
    k = int(np.argmax(np.isin(status[0], (1, 3)).sum(axis=0)))
    assert np.isin(status[0, 6:, k], (1, 3)).all()
    xy[0, f:, k] += (4.0, -3.0)
    write_tracks2d(path, spec, xy, score, sigma, status)
    return spec, truth, k


@pytest.mark.parametrize("offset_px, sigma_px", [(15.0, 3.0), (1.0, 2.0)])
def test_retrack_goes_through_estimates_and_writes_them_as_estimated(tracked_trial, offset_px, sigma_px):
    """An estimate is never a key frame: the re-track passes it (back on the marker after it), the estimate
    takes its frame with the settings' sigma, and a run farther than 3 combined sigmas from it is flagged."""
    from kinodigit.review import Click, retrack_click
    from kinodigit.trial import frames_path
    from vision import TrackerSettings, open_frames

    f, g = 12, 17
    spec, truth, k = _mistracked(tracked_trial, f)
    clicks = {(s.camera, s.frame, s.landmark): Click(s.x_px, s.y_px, "seeded") for s in read_seeds(tracked_trial, spec)}
    clicks[(0, f, k)] = Click(*map(float, truth.points2d_px[0, f, k]), "corrected")
    est = truth.points2d_px[0, g, k] + (offset_px, 0.0)
    clicks[(0, g, k)] = Click(*map(float, est), "estimated")
    frames = open_frames(frames_path(tracked_trial, spec.cameras[0]), camera="A")
    try:
        changed = retrack_click(tracked_trial, spec, frames, clicks, camera=0, landmark=k, frame=f,
                                settings=TrackerSettings(estimated_sigma_px=sigma_px))
    finally:
        frames.close()
    T = truth.visible.shape[1]
    xy, _, sigma, st = read_tracks2d(tracked_trial / "out" / "tracks2d.csv", spec, T)
    assert st[0, g, k] == int(Status.ESTIMATED) and sigma[0, g, k] == sigma_px
    assert_allclose(xy[0, g, k], est, rtol=0, atol=1e-9)  # the estimate as given (CSV repr round trip)
    after = [t for t in range(g + 1, T) if truth.visible[0, t, k] and st[0, t, k] != int(Status.LOST)][:5]
    assert len(after) >= 3 and g in changed and after[0] in changed
    # past the estimate the re-track is back on the marker: the estimate did not stop it as a key frame would
    assert np.max(np.hypot(*(xy[0, after, k] - truth.points2d_px[0, after, k]).T)) < 0.5
    cut = offset_px > 3 * np.hypot(sigma_px, 0.5)  # far beyond 3 combined sigmas, or well within
    want = int(Status.PREDICTED) if cut else int(Status.TRACKED)
    assert [int(s) for s in st[0, f + 1:g, k]] == [want] * (g - f - 1)
    assert all(int(s) == want for s in st[0, after, k])


def test_the_page_retracks_with_the_trials_own_estimate_sigma(tracked_trial):
    """``[settings.tracking.template] estimated_sigma_px`` of trial.toml is the sigma the re-track writes."""
    toml = tracked_trial / "trial.toml"
    assert "[settings" not in toml.read_text()
    toml.write_text(toml.read_text() + "\n[settings.tracking.template]\nestimated_sigma_px = 2.5\n")
    f, g = 12, 17
    spec, truth, k = _mistracked(tracked_trial, f)
    c = create_app(tracked_trial, token=TOKEN).test_client()
    for t, dx in ((f, 0.0), (g, 1.0)):
        x, y = truth.points2d_px[0, t, k]
        r = c.post("/api/click", json={"camera": 0, "frame": t, "landmark": k, "x_px": float(x) + dx,
                                       "y_px": float(y)}, headers=_h())
        assert r.status_code == 200, r.json
    r = c.post("/api/estimated", json={"camera": 0, "frame": g, "landmark": k, "estimated": True}, headers=_h())
    assert r.json["edit"]["after"]["status"] == "estimated"
    _retrack(c, camera=0, frame=f, landmark=k)
    _, _, sigma, st = read_tracks2d(tracked_trial / "out" / "tracks2d.csv", spec, truth.visible.shape[1])
    assert (st[0, g, k], sigma[0, g, k]) == (int(Status.ESTIMATED), 2.5)
    tr = c.get("/api/tracks/0", headers=_h()).json
    assert tr["status"][g][k] == "estimated" and tr["sigma_px"][g][k] == 2.5
