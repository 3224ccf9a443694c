"""vision.multiview: everything that tracks across cameras.

One camera's tracker (:mod:`vision.track`) follows a landmark from its
clicks and stops where it is in doubt; what it cannot know, the other
cameras and the body can. This subpackage holds every stage that needs more
than one camera (``docs/architecture.md``):

* :mod:`.tracking` -- :func:`track_trial`: all cameras of a trial, in worker
  processes (:mod:`.workers`), with re-anchoring rounds, the cross-check and
  the completion; checkpoints under ``out/.tracking/``;
* :mod:`.joint` -- :func:`track_joint`: every landmark followed in 3-D and
  matched in every view at once (:mod:`.assign` chooses among the views'
  candidates);
* :mod:`.crosscheck` -- :func:`crosscheck`, :func:`verify_runs`: samples and
  runs the other cameras contradict;
* :mod:`.anchors` -- :func:`find_anchors`, :func:`find_anchors_3d`: a lost
  landmark re-found where the other cameras, or its own 3-D motion, put it;
* :mod:`.residuals` -- :func:`camera_agreement`, :func:`calibrate_sigma`: the
  cameras' epipolar agreement over the trial, and the sigma it implies;
* :mod:`.body_check` -- :func:`rigid_check`: tracked samples that break the
  body's rigid pairs (from ``kinematics.map_body``);
* :mod:`.rigid` -- the lengths of rigid pairs measured in 3-D;
* :mod:`.naming` -- :func:`name_tracklets`: which landmark each marker
  tracklet is, from the trackers, the other cameras and the body;
* :mod:`.completion` -- :func:`complete_tracks`: lost and flagged samples
  completed from named tracklets.
"""

from .anchors import find_anchors, find_anchors_3d, seed_templates, track_positions_3d
from .body_check import BodyCheckSettings, rigid_check, segment_lengths
from .completion import TrackletReport, complete_tracks, lost_regions
from .crosscheck import MultiviewSettings, crosscheck, verify_runs
from .joint import JointSettings, JointTrackResult, track_joint
from .naming import TrackletSettings, name_tracklets
from .residuals import PairAgreement, calibrate_sigma, camera_agreement, sigma_factors, sigma_floor
from .rigid import pair_lengths, rigid_pairs
from .tracking import JOINT_METHODS, TrackingSettings, TrialTracks, track_summary, track_trial
from .workers import process_pool

__all__ = [
    "JOINT_METHODS",
    "BodyCheckSettings",
    "TrackingSettings",
    "JointSettings",
    "JointTrackResult",
    "MultiviewSettings",
    "PairAgreement",
    "TrackletReport",
    "TrackletSettings",
    "TrialTracks",
    "calibrate_sigma",
    "camera_agreement",
    "complete_tracks",
    "lost_regions",
    "crosscheck",
    "find_anchors",
    "find_anchors_3d",
    "name_tracklets",
    "pair_lengths",
    "process_pool",
    "rigid_check",
    "rigid_pairs",
    "seed_templates",
    "segment_lengths",
    "sigma_factors",
    "sigma_floor",
    "track_joint",
    "track_positions_3d",
    "track_summary",
    "track_trial",
    "verify_runs",
]
