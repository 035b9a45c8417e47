"""Decision points, per-frame votes, vote shares and the early stop of one video.

A decision point (DP) is the running mean of a video's points; its vote is the class whose
region holds it (the nearest centre when several do, none when none does: "unknown", which
still counts in the denominator). Under the ``first`` stop rule (the paper's text) the
prediction is the first class whose vote share reaches the threshold (80%) from the minimum
frame (20) on; under ``final`` (the authors' code) it is the class holding the threshold at
the last frame. "unknown" when no class qualifies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garnet_viz.analysis.regions import ConfidenceRegions
from garnet_viz.analysis.rules import MIN_FRAME, THRESHOLD, DecisionRules

UNKNOWN = -1


def decision_points(points: np.ndarray) -> np.ndarray:
    """Running mean of points (T, 2): the DP at frame t averages frames 1..t."""
    points = np.asarray(points, np.float64)
    return np.cumsum(points, axis=0) / np.arange(1, len(points) + 1)[:, None]


def votes_from_membership(inside: np.ndarray, points: np.ndarray, centres: np.ndarray):
    """Votes (T,) from membership (T, C): the only class, the nearest centre, or UNKNOWN."""
    distance = np.nan_to_num(
        ((points[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2), nan=np.inf
    )
    nearest_inside = np.where(inside, distance, np.inf).argmin(axis=1)
    return np.where(inside.any(axis=1), nearest_inside, UNKNOWN)


def vote(regions: ConfidenceRegions, points: np.ndarray) -> np.ndarray:
    """The vote of each point (T, 2)."""
    points = np.atleast_2d(np.asarray(points, np.float64))
    return votes_from_membership(regions.contains(points), points, regions.centres)


def vote_shares(votes: np.ndarray, n_classes: int) -> np.ndarray:
    """(T, C) share of votes for each class among frames 1..t (unknown votes count in t)."""
    onehot = np.zeros((len(votes), n_classes))
    known = votes >= 0
    onehot[np.flatnonzero(known), votes[known]] = 1
    return np.cumsum(onehot, axis=0) / np.arange(1, len(votes) + 1)[:, None]


def early_stop(
    shares: np.ndarray,
    min_frame: int = MIN_FRAME,
    threshold: float = THRESHOLD,
    stop_rule: str = "first",
) -> tuple[int, int | None]:
    """(prediction, stop frame counted from 1). ``first``: the first frame >= min_frame
    where one class's share reaches the threshold. ``final``: the last frame, when one
    class then holds the threshold (the authors' code resets its prediction every frame and
    prints the last one). (UNKNOWN, None) when no frame qualifies."""
    frames = np.arange(1, len(shares) + 1)
    hit = (frames >= min_frame) & (shares.max(axis=1) >= threshold)
    if stop_rule == "final":
        hit[:-1] = False
    if not hit.any():
        return UNKNOWN, None
    t = int(np.argmax(hit))
    return int(shares[t].argmax()), t + 1


@dataclass
class VideoDecision:
    """Everything decided about one video, frame by frame."""

    points: np.ndarray  # what voted: DPs (running mean) or the frames' own points (GSP)
    votes: np.ndarray
    shares: np.ndarray
    prediction: int
    stop_frame: int | None


def decide_video(
    regions: ConfidenceRegions,
    points: np.ndarray,
    rules: DecisionRules = DecisionRules(),
    *,
    running_mean: bool = True,
) -> VideoDecision:
    """Decide one video from its frames' points in order (``running_mean=False``: GSP)."""
    voters = decision_points(points) if running_mean else np.asarray(points, np.float64)
    votes = vote(regions, voters)
    shares = vote_shares(votes, len(regions.classes))
    prediction, stop = early_stop(shares, rules.min_frame, rules.threshold, rules.stop_rule)
    return VideoDecision(voters, votes, shares, prediction, stop)


def decide_videos(
    regions: ConfidenceRegions,
    videos: list[np.ndarray],
    rules: DecisionRules = DecisionRules(),
    *,
    running_mean: bool = True,
) -> list[VideoDecision]:
    """``decide_video`` of many videos' points at once: the same decisions, with one
    membership test over all their frames (a fold's test videos are 12,000 frames, and
    a membership call per video was most of a relabel's recompute)."""
    if not videos:
        return []
    voters = [decision_points(p) if running_mean else np.asarray(p, np.float64) for p in videos]
    flat = np.concatenate(voters)
    votes = votes_from_membership(regions.contains(flat), flat, regions.centres)
    lengths = np.array([len(p) for p in voters])
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    onehot = np.zeros((len(votes), len(regions.classes)))
    known = votes >= 0
    onehot[np.flatnonzero(known), votes[known]] = 1
    total = np.cumsum(onehot, axis=0)
    before = np.vstack([np.zeros((1, onehot.shape[1])), total])[starts]
    frame = np.arange(len(votes)) - np.repeat(starts, lengths) + 1
    shares = (total - np.repeat(before, lengths, axis=0)) / frame[:, None]
    decided = []
    for points, a, b in zip(voters, starts, starts + lengths, strict=True):
        prediction, stop = early_stop(
            shares[a:b], rules.min_frame, rules.threshold, rules.stop_rule
        )
        decided.append(VideoDecision(points, votes[a:b], shares[a:b], prediction, stop))
    return decided


class OnlineDecider:
    """The same rules one frame at a time, for a live stream: a point in, a vote out.

    Under ``final`` the prediction is that of the latest frame (reset every frame, as in
    the authors' code), so it equals the offline decision once the stream has ended.
    """

    def __init__(
        self,
        regions: ConfidenceRegions,
        rules: DecisionRules = DecisionRules(),
        *,
        running_mean: bool = True,
    ) -> None:
        self.regions, self.rules, self.running_mean = regions, rules, running_mean
        self.centres = regions.centres
        self.total = np.zeros(2)
        self.counts = np.zeros(len(regions.classes))
        self.t = 0
        self.prediction, self.stop_frame = UNKNOWN, None

    @property
    def settled(self) -> bool:
        """Whether later frames can no longer change the prediction."""
        return self.rules.stop_rule == "first" and self.stop_frame is not None

    def step(self, point: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
        """Add one frame's point; returns (decision point, vote, shares so far)."""
        self.t += 1
        self.total += point
        voter = (self.total / self.t if self.running_mean else np.asarray(point, float))[None]
        v = int(votes_from_membership(self.regions.contains(voter), voter, self.centres)[0])
        if v >= 0:
            self.counts[v] += 1
        shares = self.counts / self.t
        holds = self.t >= self.rules.min_frame and shares.max() >= self.rules.threshold
        if self.rules.stop_rule == "final":  # reset every frame, as the authors' loop does
            self.prediction = int(shares.argmax()) if holds else UNKNOWN
            self.stop_frame = self.t if holds else None
        elif self.stop_frame is None and holds:
            self.prediction, self.stop_frame = int(shares.argmax()), self.t
        return voter[0], v, shares
