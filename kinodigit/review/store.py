"""The clicks of a trial under review, saved at every edit, with an undoable log.

``TRIAL/seeds.csv`` holds the clicks (seeds and corrections, see
``docs/trial-format.md``); ``TRIAL/edits.json`` holds the review page's log of
edits: per edit the camera, frame and landmark, the value before and after.
Every edit writes the log first, then ``seeds.csv``, each atomically (a
temporary file, fsynced, renamed), and only then answers; so a click the
page was told is saved is on disk, and a server killed between the two
writes leaves a log entry that :class:`ReviewStore` drops on loading, because
``seeds.csv`` still holds the value before it.

Edits are versioned by value: a page sends, with each edit, the click it
saw there (``before``; ``None`` for none), and an edit whose ``before`` is
not what the store holds now (another tab or program changed it) is refused
with :class:`StaleEdit`, nothing written; the page reloads and shows the
newer click. Undo names the edit it undoes (``n``), so one tab cannot undo
another's. Two tabs clicking different landmarks are both saved, one at a
time.

A click may be marked ``estimated`` (:meth:`ReviewStore.set_estimated`): the
person's estimate of a landmark they cannot see there. It is a position,
never a key frame of the tracker (:mod:`vision.estimated`).
"""

from __future__ import annotations

import json
import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path

from calib import atomic_write_text

from ..trial import SEED_STATUSES, Seed, TrialError, TrialSpec, read_seeds, write_seeds

__all__ = ["Click", "Edit", "ReviewStore", "StaleEdit", "EDITS_FILE", "EDITS_FORMAT_VERSION", "UNSEEN", "click_from"]

EDITS_FILE = "edits.json"
EDITS_FORMAT_VERSION = 1
_STATUS = SEED_STATUSES  # a click's status names, as seeds.csv writes them
_NAMES = {v: k for k, v in _STATUS.items()}


class StaleEdit(RuntimeError):
    """An edit made on a view of a click that has changed since (another tab, or another program)."""


#: ``before=UNSEEN``: the caller does not say what it saw (the edit applies whatever is there now).
UNSEEN = object()


@dataclass(frozen=True)
class Click:
    """A click's position ``(x_px, y_px)`` (distorted image px) and its status.

    ``status`` is ``"seeded"`` or ``"corrected"`` (a key frame of the
    tracker), or ``"estimated"`` (a person's estimate of a landmark hidden
    there: a position, never a key frame).
    """

    x_px: float
    y_px: float
    status: str

    def as_dict(self) -> dict:
        return {"x_px": self.x_px, "y_px": self.y_px, "status": self.status}


@dataclass(frozen=True)
class Edit:
    """One edit of the review: the click of ``camera`` (index), ``frame``, ``landmark`` (index) before and after.

    ``kind`` is ``"click"`` (set or moved), ``"delete"`` or ``"status"``
    (marked estimated, or no longer); ``before`` /
    ``after`` are ``None`` where there was or is no click. ``n`` numbers the
    edits of the trial from 1, never reused.
    """

    n: int
    kind: str
    camera: int
    frame: int
    landmark: int
    before: Click | None
    after: Click | None


def _click_dict(c: Click | None):
    return None if c is None else c.as_dict()


def click_from(d, where: str) -> Click | None:
    """The :class:`Click` an ``edits.json`` entry holds (None for an empty one); a TrialError names ``where``."""
    if d is None:
        return None
    if not isinstance(d, dict) or set(d) != {"x_px", "y_px", "status"}:
        raise TrialError(f"{where}: expected null or {{x_px, y_px, status}}, got {d!r}")
    if d["status"] not in _STATUS:
        raise TrialError(f"{where}: status: expected one of {', '.join(_STATUS)}, got {d['status']!r}")
    x, y = d["x_px"], d["y_px"]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in (x, y)):
        raise TrialError(f"{where}: x_px, y_px: expected finite numbers, got {x!r}, {y!r}")
    return Click(float(x), float(y), d["status"])


class ReviewStore:
    """The clicks of one trial and the review's edit log, kept in step with the files at every edit.

    Thread-safe: edits are applied one at a time, each saved before it
    returns. ``seeds.csv`` changed by another program is read again before
    the next edit (so that edit does not overwrite it).

    Parameters
    ----------
    folder : path
        The trial folder (``seeds.csv`` may be absent: no clicks yet).
    spec : TrialSpec
        The trial (cameras and landmarks, in order).
    n_frames : int
        Frames per camera.
    image_sizes : sequence of (width, height), px
        Per camera, in trial order (clicks must be inside the image).
    """

    def __init__(self, folder, spec: TrialSpec, *, n_frames: int, image_sizes):
        self.folder, self.spec = Path(folder), spec
        if isinstance(n_frames, bool) or not isinstance(n_frames, int) or n_frames < 1:
            raise ValueError(f"n_frames: expected an integer >= 1, got {n_frames!r}")
        sizes = [tuple(int(v) for v in s) for s in image_sizes]
        if len(sizes) != len(spec.cameras):
            raise ValueError(f"image_sizes: expected {len(spec.cameras)} (one per camera), got {len(sizes)}")
        self.n_frames, self.image_sizes = n_frames, sizes
        self._lock = threading.RLock()
        self._seeds_stat = None
        self._clicks: dict[tuple[int, int, int], Click] = {}
        self._edits: list[Edit] = []
        self._next_n = 1
        with self._lock:
            self._load()

    # -- files ----------------------------------------------------------------------------------
    @property
    def seeds_path(self) -> Path:
        return self.folder / "seeds.csv"

    @property
    def edits_path(self) -> Path:
        return self.folder / EDITS_FILE

    def _stat(self):
        try:
            st = os.stat(self.seeds_path)
        except FileNotFoundError:
            return None
        return st.st_mtime_ns, st.st_size, st.st_ino

    def _read_clicks(self) -> None:
        self._clicks = {}
        if self.seeds_path.exists():
            try:
                seeds = read_seeds(self.folder, self.spec)
            except TrialError as exc:
                if "no seeds" not in str(exc):
                    raise
                seeds = ()
            for s in seeds:
                self._clicks[(s.camera, s.frame, s.landmark)] = Click(s.x_px, s.y_px, _NAMES.get(s.status, "seeded"))
        self._seeds_stat = self._stat()

    def _load(self) -> None:
        self._read_clicks()
        if not self.edits_path.exists():
            return
        where = str(self.edits_path)
        try:
            doc = json.loads(self.edits_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise TrialError(f"{where}: not a readable JSON file ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format_version") != EDITS_FORMAT_VERSION:
            got = doc.get("format_version") if isinstance(doc, dict) else type(doc).__name__
            raise TrialError(f"{where}: format_version: expected {EDITS_FORMAT_VERSION}, got {got!r}")
        cams = {n: i for i, n in enumerate(self.spec.camera_names)}
        lms = {n: i for i, n in enumerate(self.spec.landmarks)}
        edits = []
        for i, e in enumerate(doc.get("edits", [])):
            w = f"{where}: edits[{i}]"
            try:
                edits.append(Edit(int(e["n"]), str(e["kind"]), cams[e["camera"]], int(e["frame"]), lms[e["landmark"]],
                                  click_from(e["before"], w + ".before"), click_from(e["after"], w + ".after")))
            except (KeyError, TypeError, ValueError) as exc:
                raise TrialError(f"{w}: expected n, kind, a camera and landmark of trial.toml, frame, before, "
                                 f"after ({exc!r})") from None
        self._next_n = max([int(doc.get("next_n", 1))] + [e.n + 1 for e in edits])
        if edits and self._clicks.get(self._key(edits[-1])) != edits[-1].after:
            # the last edit's log entry was written but seeds.csv not (or it was changed since): not saved
            edits.pop()
        self._edits = edits

    def _save(self) -> None:
        doc = {"format_version": EDITS_FORMAT_VERSION, "units": "px", "pixel_origin": "center of top-left pixel",
               "next_n": self._next_n,
               "edits": [{"n": e.n, "kind": e.kind, "camera": self.spec.camera_names[e.camera], "frame": e.frame,
                          "landmark": self.spec.landmarks[e.landmark], "before": _click_dict(e.before),
                          "after": _click_dict(e.after)} for e in self._edits]}
        atomic_write_text(self.edits_path, json.dumps(doc, indent=1) + "\n")
        seeds = [Seed(c, f, k, v.x_px, v.y_px, status=_STATUS[v.status]) for (c, f, k), v in self._clicks.items()]
        write_seeds(self.folder, seeds, self.spec)
        self._seeds_stat = self._stat()

    @staticmethod
    def _key(e: Edit) -> tuple[int, int, int]:
        return e.camera, e.frame, e.landmark

    def _fresh(self) -> None:
        if self._stat() != self._seeds_stat:  # seeds.csv changed by someone else: its clicks win
            self._read_clicks()

    # -- reading --------------------------------------------------------------------------------
    def clicks(self) -> dict[tuple[int, int, int], Click]:
        """``(camera, frame, landmark) -> Click``, a copy."""
        with self._lock:
            self._fresh()
            return dict(self._clicks)

    def edits(self) -> tuple[Edit, ...]:
        """The edits that can be undone, oldest first."""
        with self._lock:
            return tuple(self._edits)

    # -- edits ----------------------------------------------------------------------------------
    def _check(self, camera, frame, landmark) -> tuple[int, int, int]:
        for name, v, n in (("camera", camera, len(self.spec.cameras)), ("frame", frame, self.n_frames),
                           ("landmark", landmark, len(self.spec.landmarks))):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
                raise ValueError(f"{name}: expected an index 0..{n - 1}, got {v!r}")
        return camera, frame, landmark

    def _apply(self, kind: str, key, after: Click | None) -> Edit:
        before = self._clicks.get(key)
        edit = Edit(self._next_n, kind, *key, before, after)
        self._next_n += 1
        if after is None:
            self._clicks.pop(key, None)
        else:
            self._clicks[key] = after
        self._edits.append(edit)
        try:
            self._save()
        except BaseException:
            self._edits.pop()
            if before is None:
                self._clicks.pop(key, None)
            else:
                self._clicks[key] = before
            raise
        return edit

    def _check_before(self, key, before) -> None:
        if before is UNSEEN or self._clicks.get(key) == before:
            return
        c, f, k = key
        now = self._clicks.get(key)
        shown = "no click" if now is None else f"({now.x_px:.2f}, {now.y_px:.2f}) px, {now.status}"
        raise StaleEdit(f"the click of {self.spec.landmarks[k]!r} at frame {f} in camera {self.spec.camera_names[c]!r} "
                        f"was changed in another tab or program (now {shown}); not saved: look again and click "
                        "if it is still wrong")

    def click(self, *, camera: int, frame: int, landmark: int, x_px: float, y_px: float, before=UNSEEN) -> Edit:
        """Set (or move) the click of a landmark at a frame; saved before returning.

        Its status: that of the click it moves (an estimate stays one); else
        ``"seeded"`` for the landmark's first key frame in this camera,
        ``"corrected"`` after that (estimated clicks are not key frames and
        are not counted).
        ``before`` (a :class:`Click` or ``None``): the click the caller saw
        there; :class:`StaleEdit` if the store holds another.
        """
        key = self._check(camera, frame, landmark)
        w, h = self.image_sizes[camera]
        for name, v, hi in (("x_px", x_px, w - 0.5), ("y_px", y_px, h - 0.5)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not -0.5 <= v <= hi:
                raise ValueError(f"{name}: expected a number in -0.5..{hi:g} (inside the {w}x{h} px image of "
                                 f"camera {self.spec.camera_names[camera]!r}), got {v!r}")
        with self._lock:
            self._fresh()
            self._check_before(key, before)
            old = self._clicks.get(key)
            status = old.status if old is not None else self._key_status(key)
            return self._apply("click", key, Click(float(x_px), float(y_px), status))

    def _key_status(self, key) -> str:
        """``"seeded"`` for the landmark's only key frame in the camera (a click at ``key``), else ``"corrected"``."""
        camera, frame, landmark = key
        others = any(c == camera and k == landmark and f != frame and v.status != "estimated"
                     for (c, f, k), v in self._clicks.items())
        return "corrected" if others else "seeded"

    def set_estimated(self, *, camera: int, frame: int, landmark: int, estimated: bool, before=UNSEEN) -> Edit:
        """Mark the click of a landmark at a frame as a person's estimate (or no longer); saved before returning.

        Parameters
        ----------
        camera, frame, landmark : int
            Indices into the trial.
        estimated : bool
            True: the click becomes ``"estimated"`` (the landmark is hidden
            there; never a key frame of the tracker). False: it becomes a key
            frame again, ``"seeded"`` if it is the landmark's only
            non-estimated click in this camera, else ``"corrected"`` (the
            rule of :meth:`click`).
        before : Click or None, optional
            The click the caller saw there; :class:`StaleEdit` if the store
            holds another.

        Returns
        -------
        Edit
            Of kind ``"status"``; :meth:`undo` restores the status before.

        Raises
        ------
        KeyError
            No click there.
        ValueError
            Bad indices, ``estimated`` not a bool, or the click already has
            that status (nothing is written).
        """
        key = self._check(camera, frame, landmark)
        if not isinstance(estimated, bool):
            raise ValueError(f"estimated: expected true or false, got {estimated!r}")
        with self._lock:
            self._fresh()
            self._check_before(key, before)
            old = self._clicks.get(key)
            if old is None:
                raise KeyError(f"no click of landmark {self.spec.landmarks[landmark]!r} at frame {frame} in camera "
                               f"{self.spec.camera_names[camera]!r} to mark as estimated: click it first")
            if (old.status == "estimated") == estimated:
                now = "already estimated" if estimated else f"not estimated (it is {old.status})"
                raise ValueError(f"estimated: the click of {self.spec.landmarks[landmark]!r} at frame {frame} in "
                                 f"camera {self.spec.camera_names[camera]!r} is {now}")
            status = "estimated" if estimated else self._key_status(key)
            return self._apply("status", key, Click(old.x_px, old.y_px, status))

    def delete(self, *, camera: int, frame: int, landmark: int, before=UNSEEN) -> Edit:
        """Remove the click of a landmark at a frame; ``KeyError`` if there is none, :class:`StaleEdit` as ``click``."""
        key = self._check(camera, frame, landmark)
        with self._lock:
            self._fresh()
            self._check_before(key, before)
            if key not in self._clicks:
                raise KeyError(f"no click of landmark {self.spec.landmarks[landmark]!r} at frame {frame} in camera "
                               f"{self.spec.camera_names[camera]!r}")
            return self._apply("delete", key, None)

    def undo(self, *, n: int | None = None) -> Edit | None:
        """Undo the last edit (restore its ``before``); returns it, or ``None`` when there is nothing to undo.

        ``n``: the number of the edit the caller means to undo; :class:`StaleEdit`
        if the last edit is another (another tab's). Raises ``RuntimeError``
        when the click no longer holds what the edit left (``seeds.csv`` was
        changed by another program since).
        """
        if n is not None and (isinstance(n, bool) or not isinstance(n, int)):
            raise ValueError(f"n: expected an edit number, got {n!r}")
        with self._lock:
            self._fresh()
            if not self._edits:
                return None
            last = self._edits[-1]
            if n is not None and last.n != n:
                raise StaleEdit(f"the last edit is edit {last.n}, made in another tab, not edit {n}: undo there, "
                                "or look again")
            key = self._key(last)
            if self._clicks.get(key) != last.after:
                raise RuntimeError(f"cannot undo edit {last.n}: the click of landmark "
                                   f"{self.spec.landmarks[last.landmark]!r} at frame {last.frame} in camera "
                                   f"{self.spec.camera_names[last.camera]!r} was changed outside the review page")
            self._edits.pop()
            if last.before is None:
                self._clicks.pop(key, None)
            else:
                self._clicks[key] = last.before
            try:
                self._save()
            except BaseException:
                self._edits.append(last)
                if last.after is None:
                    self._clicks.pop(key, None)
                else:
                    self._clicks[key] = last.after
                raise
            return last
