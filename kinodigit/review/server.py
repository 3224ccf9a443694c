"""The review page's local web server: a thin Flask shell over the review functions.

``kinodigit review TRIAL`` calls :func:`serve_review`. The server binds to
127.0.0.1 only, and every request must carry the random token of its URL
(``?token=...`` or the ``X-Kinodigit-Token`` header), as Jupyter does; any
other request gets 403. Nothing is served by path except the page's own
three static files: frames, tracks and clicks are addressed by camera,
frame and landmark indices. Every edit is saved by :class:`ReviewStore`
before the answer is sent.

Edits are JSON ``POST`` s: ``/api/click``, ``/api/delete``, ``/api/estimated``
(mark a click as a person's estimate, or no longer) and ``/api/undo``; each
answers the edit, or ``{"error": message}`` with 400 (bad input), 404 (no
click there) or 409 (another tab changed that click first).
"""

from __future__ import annotations

import hmac
import logging
import os
import secrets
import threading
from importlib import resources
from pathlib import Path
from urllib.parse import quote

import cv2
import numpy as np

from calib import Status, epipolar_curve, read_calibration, status_names

from ..trial import TrialError, frames_path, read_trial
from .flags import flagged_samples, read_3d_flags
from .retrack import read_or_empty_tracks, retrack_click, retrack_origin
from .store import UNSEEN, ReviewStore, StaleEdit, click_from

__all__ = ["create_app", "serve_review", "ReviewServer"]

logger = logging.getLogger("kinodigit.review")

#: Largest request body accepted, bytes (an edit is a few dozen).
MAX_REQUEST_BYTES = 16 * 1024
_STATIC = ("index.html", "review.js", "review.css")
_CONFIDENT = {int(Status.SEEDED), int(Status.CORRECTED), int(Status.TRACKED)}


class _Trial:
    """What the server keeps open for one trial: its spec, frame sources, cameras, store and jobs."""

    def __init__(self, folder: Path):
        from vision import open_frames

        self.folder = folder
        self.spec = read_trial(folder)
        self.frames = [open_frames(frames_path(folder, src), camera=src.name) for src in self.spec.cameras]
        self.frame_locks = [threading.Lock() for _ in self.frames]
        counts = {len(f) for f in self.frames}
        if len(counts) != 1:
            raise ValueError(f"{folder / 'trial.toml'}: cameras have different numbers of frames "
                             f"({', '.join(f'{s.name}: {len(f)}' for s, f in zip(self.spec.cameras, self.frames))})")
        self.n_frames = counts.pop()
        self.cameras = None
        calib_path = folder / "calibration.toml"
        if calib_path.exists():
            by_name = {c.name: c for c in read_calibration(calib_path)}
            if all(n in by_name for n in self.spec.camera_names):
                self.cameras = tuple(by_name[n] for n in self.spec.camera_names)
        self.store = ReviewStore(folder, self.spec, n_frames=self.n_frames,
                                 image_sizes=[tuple(f.image_size) for f in self.frames])
        self.tracks_lock = threading.Lock()
        self._tracks = None  # (file stat, arrays) of the last read
        self.jobs: dict[str, dict] = {}
        self.jobs_lock = threading.Lock()

    @property
    def tracks_path(self) -> Path:
        return self.folder / "out" / "tracks2d.csv"

    def tracks(self):
        """``(xy, score, sigma, status)`` of ``out/tracks2d.csv``, read again only when the file changed."""
        with self.tracks_lock:
            try:
                st = os.stat(self.tracks_path)
                key = (st.st_mtime_ns, st.st_size, st.st_ino)
            except FileNotFoundError:
                key = None
            if self._tracks is None or self._tracks[0] != key:
                self._tracks = (key, read_or_empty_tracks(self.tracks_path, self.spec, self.n_frames))
            return self._tracks[1]

    def frame_png(self, camera: int, frame: int) -> bytes:
        with self.frame_locks[camera]:
            img = np.asarray(self.frames[camera][frame], dtype=np.float32)
        grey8 = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".png", grey8, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:  # pragma: no cover - OpenCV cannot fail on a uint8 grey image
            raise RuntimeError("PNG encoding failed")
        return buf.tobytes()


def _index(value, n: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
        raise ValueError(f"{name}: expected an index 0..{n - 1}, got {value!r}")
    return value


def create_app(folder, *, token: str):
    """The Flask app of a trial's review page (see the module docstring); ``token`` guards every request."""
    from flask import Flask, Response, abort, jsonify, request

    folder = Path(folder).resolve()
    if not isinstance(token, str) or len(token) < 16:
        raise ValueError("token: expected a random string of at least 16 characters")
    trial = _Trial(folder)
    app = Flask("kinodigit.review", static_folder=None)
    app.config["MAX_CONTENT_LENGTH"] = MAX_REQUEST_BYTES
    app.extensions["kinodigit_trial"] = trial

    @app.before_request
    def _guard():
        given = request.args.get("token") or request.headers.get("X-Kinodigit-Token") or ""
        if not hmac.compare_digest(given.encode(), token.encode()):
            abort(403)
        if ".." in request.path or "\\" in request.path:
            abort(403)

    def body() -> dict:
        data = request.get_json(silent=True)
        if not isinstance(data, dict):
            abort(400, "expected a JSON object")
        return data

    def bad(exc: Exception, code: int = 400):
        return jsonify({"error": str(exc)}), code

    @app.get("/")
    def index():
        page = _static_text("index.html").replace("__TOKEN__", quote(token, safe=""))
        return Response(page, mimetype="text/html", headers={"Cache-Control": "no-store"})

    @app.get("/static/<name>")
    def static_file(name: str):
        if name not in _STATIC:
            abort(404)
        mime = {"js": "text/javascript", "css": "text/css", "html": "text/html"}[name.rsplit(".", 1)[1]]
        return Response(_static_text(name), mimetype=mime)

    @app.get("/api/trial")
    def info():
        return jsonify({"name": trial.spec.name, "fps": trial.spec.fps, "n_frames": trial.n_frames,
                        "landmarks": list(trial.spec.landmarks),
                        "cameras": [{"name": s.name, "width": int(f.image_size[0]), "height": int(f.image_size[1])}
                                    for s, f in zip(trial.spec.cameras, trial.frames)],
                        "calibrated": trial.cameras is not None})

    @app.get("/api/frame/<int:camera>/<int:frame>")
    def frame_image(camera: int, frame: int):
        try:
            _index(camera, len(trial.frames), "camera")
            _index(frame, trial.n_frames, "frame")
        except ValueError as exc:
            return bad(exc, 404)
        return Response(trial.frame_png(camera, frame), mimetype="image/png",
                        headers={"Cache-Control": "private, max-age=3600"})

    @app.get("/api/tracks/<int:camera>")
    def tracks(camera: int):
        try:
            _index(camera, len(trial.frames), "camera")
        except ValueError as exc:
            return bad(exc, 404)
        xy, _, sigma, status = trial.tracks()
        pts = np.round(xy[camera], 4)
        return jsonify({"xy_px": [[None if not np.isfinite(p[0]) else [float(p[0]), float(p[1])] for p in row]
                                  for row in pts],
                        "status": status_names(status[camera]).tolist(),
                        "sigma_px": [[None if not np.isfinite(v) else round(float(v), 4) for v in row]
                                     for row in sigma[camera]]})

    @app.get("/api/clicks")
    def clicks():
        edits = trial.store.edits()
        return jsonify({"clicks": [{"camera": c, "frame": f, "landmark": k, **v.as_dict()}
                                   for (c, f, k), v in sorted(trial.store.clicks().items())],
                        "edits": len(edits), "last_edit": edits[-1].n if edits else None})

    def edit_answer(edit, **more):
        return jsonify({"edit": {"n": edit.n, "kind": edit.kind, "camera": edit.camera, "frame": edit.frame,
                                 "landmark": edit.landmark,
                                 "before": None if edit.before is None else edit.before.as_dict(),
                                 "after": None if edit.after is None else edit.after.as_dict()},
                        "edits": len(trial.store.edits()), **more})

    def seen(d):
        """The click the page saw where it edits (``before``: null or {x_px, y_px, status}), if it says."""
        if "before" not in d:
            return UNSEEN
        try:
            return click_from(d["before"], "before")
        except TrialError as exc:
            raise ValueError(str(exc)) from None

    def store_edit(method, *fields):
        """The answer of ``method`` of the store on the request's camera, frame, landmark, ``fields`` and ``before``.

        400 for bad input, 404 when there is no click to edit, 409 when
        another tab changed that click first (:class:`StaleEdit`).
        """
        d = body()
        try:
            edit = method(camera=d.get("camera"), frame=d.get("frame"), landmark=d.get("landmark"), before=seen(d),
                          **{name: d.get(name) for name in fields})
        except ValueError as exc:
            return bad(exc)
        except StaleEdit as exc:
            return bad(exc, 409)
        except KeyError as exc:
            return bad(exc.args[0], 404)
        return edit_answer(edit)

    @app.post("/api/click")
    def click():
        return store_edit(trial.store.click, "x_px", "y_px")

    @app.post("/api/delete")
    def delete():
        return store_edit(trial.store.delete)

    @app.post("/api/estimated")
    def estimated():
        return store_edit(trial.store.set_estimated, "estimated")

    @app.post("/api/undo")
    def undo():
        try:
            edit = trial.store.undo(n=body().get("n"))
        except ValueError as exc:
            return bad(exc)
        except RuntimeError as exc:  # StaleEdit included
            return bad(exc, 409)
        if edit is None:
            return jsonify({"edit": None, "edits": 0, "previous": None})
        left = trial.store.edits()
        return edit_answer(edit, previous=left[-1].n if left else None)

    @app.post("/api/retrack")
    def retrack():
        d = body()
        try:
            c = _index(d.get("camera"), len(trial.frames), "camera")
            k = _index(d.get("landmark"), len(trial.spec.landmarks), "landmark")
            f = _index(d.get("frame"), trial.n_frames, "frame")
        except ValueError as exc:
            return bad(exc)
        snapshot = trial.store.clicks()
        try:
            retrack_origin(trial.spec, snapshot, camera=c, landmark=k, frame=f)
        except KeyError as exc:
            return bad(exc.args[0], 404)
        except ValueError as exc:  # an estimate
            return bad(exc)
        job_id = secrets.token_hex(8)
        job = {"id": job_id, "state": "running", "done": 0, "total": trial.n_frames, "changed": [], "error": "",
               "camera": c, "landmark": k, "frame": f}
        with trial.jobs_lock:
            trial.jobs[job_id] = job

        def progress(done, total):
            job["done"], job["total"] = int(done), int(total)

        def run():
            try:
                # a private frame source: the page's frame requests go on while this one decodes
                from vision import open_frames

                src = trial.spec.cameras[c]
                frames = open_frames(frames_path(trial.folder, src), camera=src.name)
                try:
                    job["changed"] = retrack_click(trial.folder, trial.spec, frames, snapshot, camera=c, landmark=k,
                                                   frame=f, settings=trial.spec.settings.tracking.template,
                                                   progress=progress, write_lock=trial.tracks_lock)
                finally:
                    frames.close()
                job["state"] = "done"
            except Exception as exc:  # reported to the page; the saved clicks are untouched
                logger.exception("re-track of camera %d, landmark %d from frame %d failed", c, k, f)
                job["error"], job["state"] = f"{type(exc).__name__}: {exc}", "failed"

        threading.Thread(target=run, name=f"retrack-{job_id}", daemon=True).start()
        return jsonify({"job": job_id}), 202

    @app.get("/api/job/<job_id>")
    def job_state(job_id: str):
        job = trial.jobs.get(job_id)
        if job is None:
            abort(404)
        return jsonify(dict(job))

    @app.get("/api/flagged")
    def flagged():
        _, _, sigma, status = trial.tracks()
        gap, segments = read_3d_flags(trial.folder, trial.spec.landmarks, trial.n_frames)
        return jsonify({"flagged": flagged_samples(status, sigma, ray_gap_m=gap, segment_frames=segments)})

    @app.get("/api/epipolar/<int:camera>/<int:frame>/<int:landmark>")
    def epipolar(camera: int, frame: int, landmark: int):
        try:
            _index(camera, len(trial.frames), "camera")
            _index(frame, trial.n_frames, "frame")
            _index(landmark, len(trial.spec.landmarks), "landmark")
        except ValueError as exc:
            return bad(exc, 404)
        if trial.cameras is None:
            return jsonify({"curves": []})
        xy, _, _, status = trial.tracks()
        clicked = trial.store.clicks()
        curves = []
        for c in range(len(trial.frames)):
            if c == camera:
                continue
            click = clicked.get((c, frame, landmark))
            if click is not None:
                p = (click.x_px, click.y_px)
            elif int(status[c, frame, landmark]) in _CONFIDENT:
                p = tuple(xy[c, frame, landmark])
            else:
                continue
            pts = epipolar_curve(np.asarray(p), trial.cameras[c], trial.cameras[camera], margin_px=50.0)
            curves.append({"camera": c, "points": np.round(pts, 2).tolist()})
        return jsonify({"curves": curves})

    return app


def _static_text(name: str) -> str:
    return resources.files("kinodigit.review").joinpath("static", name).read_text(encoding="utf-8")


class ReviewServer:
    """A review server bound to 127.0.0.1, run in a background thread (for tests and :func:`serve_review`)."""

    def __init__(self, folder, *, port: int = 0, token: str | None = None):
        from werkzeug.serving import make_server

        self.token = token or secrets.token_urlsafe(24)
        self._lock = _TrialLock(Path(folder))  # one server per trial: its clicks have one writer
        try:
            self.app = create_app(folder, token=self.token)
            self._server = make_server("127.0.0.1", port, self.app, threaded=True)
        except BaseException:
            self._lock.release()
            raise
        self.port = self._server.server_port
        self._lock.describe(f"pid {os.getpid()}, port {self.port}")
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/?token={self.token}"

    def start(self) -> ReviewServer:
        self._thread = threading.Thread(target=self._server.serve_forever, name="kinodigit-review", daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        self._server.serve_forever()

    def stop(self) -> None:
        if self._thread is not None:  # shutdown() waits for a serve_forever() loop: only when one runs
            self._server.shutdown()
        self._server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=10)
        self._lock.release()


class _TrialLock:
    """An exclusive lock on ``TRIAL/.review.lock`` (``flock``: the system releases it when the process dies)."""

    NAME = ".review.lock"

    def __init__(self, folder: Path):
        import fcntl

        path = folder / self.NAME
        try:
            self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:
            raise TrialError(f"{folder}: no such trial folder") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 200, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(self._fd)
            raise TrialError(f"{folder}: another kinodigit review has this trial open ({holder}); use its page, "
                             "or stop it first") from None

    def describe(self, text: str) -> None:
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, text.encode("utf-8"), 0)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None


def serve_review(folder, *, port: int = 0, open_browser: bool = True, announce=None) -> None:
    """Serve a trial's review page until interrupted (Ctrl-C); ``announce(url)`` is told the URL first."""
    server = ReviewServer(folder, port=port)
    if announce is not None:
        announce(server.url)
    if open_browser:
        import webbrowser

        try:
            webbrowser.open(server.url)
        except webbrowser.Error:
            logger.info("no browser to open; open %s by hand", server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server._server.server_close()
        server._lock.release()
