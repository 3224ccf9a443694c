"""Errors of a run against the ground truth of a synthetic trial.

Pure functions on arrays; the figures the demo prints and the benchmarks
record are computed here, never typed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib import Status, vouched
from kinematics import body_com

__all__ = ["ErrorStats", "Truth", "error_stats", "evaluate_run", "format_table", "load_truth"]


@dataclass(frozen=True)
class Truth:
    """Ground truth of a synthetic trial (``TRIAL/truth/truth.npz``)."""

    time_s: np.ndarray  # (T,)
    positions_m: np.ndarray  # (T, K, 3)
    velocities_m_s: np.ndarray  # (T, K, 3)
    accelerations_m_s2: np.ndarray  # (T, K, 3)
    points2d_px: np.ndarray  # (C, T, K, 2)
    visible: np.ndarray  # (C, T, K) bool
    landmarks: tuple[str, ...]
    cameras: tuple[str, ...]
    fps: float


def load_truth(folder) -> Truth:
    """Read ``folder/truth/truth.npz``."""
    path = Path(folder) / "truth" / "truth.npz"
    with np.load(path, allow_pickle=False) as z:
        return Truth(
            time_s=z["time_s"],
            positions_m=z["positions_m"],
            velocities_m_s=z["velocities_m_s"],
            accelerations_m_s2=z["accelerations_m_s2"],
            points2d_px=z["points2d_px"],
            visible=z["visible"].astype(bool),
            landmarks=tuple(str(s) for s in z["landmarks"]),
            cameras=tuple(str(s) for s in z["cameras"]),
            fps=float(z["fps"]),
        )


@dataclass(frozen=True)
class ErrorStats:
    """Summary of error magnitudes (in the unit of the row)."""

    rms: float
    p95: float
    max: float
    n: int


def error_stats(errors) -> ErrorStats:
    """RMS, 95th percentile and maximum of the finite values of ``errors`` (magnitudes).

    Examples
    --------
    >>> error_stats([3.0, 4.0, np.nan]).rms
    3.5355339059327378
    """
    e = np.asarray(errors, dtype=float).ravel()
    e = e[np.isfinite(e)]
    if e.size == 0:
        return ErrorStats(np.nan, np.nan, np.nan, 0)
    return ErrorStats(float(np.sqrt(np.mean(e**2))), float(np.percentile(e, 95)), float(e.max()), int(e.size))


def _norm(a, b) -> np.ndarray:
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)


def evaluate_run(result, truth: Truth, *, trim_frames: int = 0) -> dict:
    """Errors of a :class:`~kinodigit.pipeline.RunResult` against ``truth``.

    Parameters
    ----------
    result : RunResult
    truth : Truth
    trim_frames : int
        Frames left out at each end for the derivative rows (filter and
        difference end effects are reported by the full rows).

    Returns
    -------
    dict
        ``rows``: name -> ErrorStats (2-D px of the samples the tracker
        vouches for (seeded, corrected, tracked) and of those it flagged
        (predicted); 3-D mm, CoM mm, velocity m/s, acceleration m/s²);
        ``lost_fraction``: the fraction of truly visible 2-D samples without
        a vouched-for position; ``unflagged_gross``: vouched-for visible
        samples more than 2 px off (every gross error should be flagged);
        ``com_frames``: the
        number of frames (of ``n_frames``) with every landmark the segment
        table needs, hence a centre of mass.
    """
    if tuple(result.spec.landmarks) != truth.landmarks:
        raise ValueError("truth: landmarks differ from the run's trial.toml")
    visible = truth.visible
    err2d = _norm(result.tracks_px, truth.points2d_px)
    ok = vouched(result.status2d) & np.isfinite(err2d)
    flagged = (result.status2d == Status.PREDICTED) & np.isfinite(err2d)
    lost_fraction = float(1.0 - (ok & visible).sum() / max(int(visible.sum()), 1))
    unflagged_gross = int((ok & visible & (err2d > 2.0)).sum())

    table = result.recon.body.table if result.recon.body is not None else None  # in the trial's names
    lm = truth.landmarks
    no_com = np.full(truth.positions_m.shape[:1] + (3,), np.nan)
    com_true = body_com(truth.positions_m, lm, table) if table is not None else no_com
    com_v_true = body_com(truth.velocities_m_s, lm, table) if table is not None else no_com
    com_a_true = body_com(truth.accelerations_m_s2, lm, table) if table is not None else no_com
    sl = slice(trim_frames, len(truth.time_s) - trim_frames)
    rows = {
        "2-D vouched-for (px)": error_stats(np.where(visible & ok, err2d, np.nan)),
        "2-D flagged (px)": error_stats(np.where(visible & flagged, err2d, np.nan)),
        "3-D unsmoothed (mm)": error_stats(1000 * _norm(result.recon.raw_m, truth.positions_m)),
        "3-D smoothed (mm)": error_stats(1000 * _norm(result.recon.points_m, truth.positions_m)),
        "3-D propagated sigma (mm)": error_stats(
            1000 * np.sqrt(np.trace(result.recon.raw_cov_m2, axis1=-2, axis2=-1))
            if getattr(result.recon, "raw_cov_m2", None) is not None else []
        ),
        "CoM (mm)": error_stats(1000 * _norm(result.recon.com_m, com_true)),
        "velocity (m/s)": error_stats(_norm(result.recon.velocity_m_s, truth.velocities_m_s)[sl]),
        "CoM velocity (m/s)": error_stats(_norm(result.recon.com_velocity_m_s, com_v_true)[sl]),
        "acceleration (m/s^2)": error_stats(_norm(result.recon.acceleration_m_s2, truth.accelerations_m_s2)[sl]),
        "CoM acceleration (m/s^2)": error_stats(_norm(result.recon.com_acceleration_m_s2, com_a_true)[sl]),
    }
    com_frames = int(np.isfinite(result.recon.com_m).all(axis=-1).sum())
    return {"rows": rows, "lost_fraction": lost_fraction, "unflagged_gross": unflagged_gross,
            "com_frames": com_frames, "n_frames": len(truth.time_s)}


def format_table(evaluation: dict, timings_s: dict) -> str:
    """A plain-text table of an :func:`evaluate_run` result and stage wall times."""
    lines = [f"{'error against ground truth':<28}{'RMS':>10}{'p95':>10}{'max':>10}{'n':>8}"]
    for name, st in evaluation["rows"].items():
        lines.append(f"{name:<28}{st.rms:>10.3f}{st.p95:>10.3f}{st.max:>10.3f}{st.n:>8d}")
    lines.append(f"{'lost 2-D samples (fraction)':<28}{evaluation['lost_fraction']:>10.4f}")
    if "unflagged_gross" in evaluation:
        lines.append(f"{'unflagged 2-D errors > 2 px':<28}{evaluation['unflagged_gross']:>10d}")
    lines.append(f"{'frames with a CoM':<28}{evaluation['com_frames']:>10d} of {evaluation['n_frames']}")
    lines.append("")
    lines.append(f"{'stage':<28}{'wall time (s)':>14}")
    for name, seconds in timings_s.items():
        lines.append(f"{name:<28}{seconds:>14.2f}")
    lines.append(f"{'total':<28}{sum(timings_s.values()):>14.2f}")
    return "\n".join(lines)
