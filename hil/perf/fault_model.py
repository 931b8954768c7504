"""What the host should see for the faults `hil bench faults` injects, derived from what the
injector did, and the check of a recording against what the device really sent.

`FaultTap` stands in for an endpoint's `ByteFaults` channel: it keeps every frame as the device
emitted it (before the fault) and counts, per chunk, the frames it held and the bytes the
channel hit. Everything else here is pure arithmetic over those counts (no I/O).

The expectation model (one rule, used for both directions):
- A receiver resynchronises at every 0x00 delimiter, so a frame is lost exactly when one of its
  own bytes (its delimiter included) or the delimiter before it was dropped or altered.
- A damaged frame gives one decoder error, except where a hit moves a frame boundary: a hit on a
  delimiter merges two frames into one error, and an alteration to 0x00 splits one frame into
  two. With `f` the share of delimiter bytes on the wire and `c` the share of hits that are
  alterations, a hit moves a boundary with probability `p_b = f + c (1 - f) / 255`, so the number
  of such hits is K ~ Binomial(hits, p_b). Errors and sequence-gap losses may differ from the
  frames the injector damaged by at most K: the check passes when they differ by at most
  E[K] + 5 σ_K.
- A SAMPLE frame of ℓ bytes survives with probability (1 - p)^(ℓ + 1), p the injected per-byte
  rate measured by the injector itself (hits / bytes); samples received are Binomial(N sent,
  (1 - p)^(ℓ + 1)), checked within 5 σ.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

from firmware_proto import decode_capture
from firmware_proto.samples import SAMPLE_TYPES, as_sample

SIGMAS = 5.0
CHANNEL_VALUES = 255  # an alteration XORs a byte with one of 255 non-zero values


class FaultTap:
    """A `ByteFaults` with the same interface (`apply`, `counters`, `active`) that keeps the clean
    frames (`keep=True`) and counts the frames each hit chunk could have damaged."""

    def __init__(self, inner, *, keep: bool = False):
        self.inner = inner
        self.keep = keep
        self.clean: list[bytes] = []
        self.hit: list[bool] = []  # per kept chunk: did the channel touch it
        self.frames_in = 0  # delimiters seen, i.e. whole frames that entered the channel
        self.chunks_hit = 0  # each hit chunk damaged at least one frame ...
        self.frames_hit_max = 0  # ... and at most min(hits, frames in it)

    @property
    def counters(self):
        return self.inner.counters

    @property
    def active(self) -> bool:
        # an endpoint may skip apply() on an inactive channel; the tap must see every frame
        return True

    def apply(self, chunk: bytes) -> bytes:
        c = self.inner.counters
        before = c.dropped + c.corrupted
        out = self.inner.apply(chunk)
        hits = c.dropped + c.corrupted - before
        frames = chunk.count(0)
        self.frames_in += frames
        if hits:
            self.chunks_hit += 1
            self.frames_hit_max += min(hits, max(1, frames))
        if self.keep:
            self.clean.append(bytes(chunk))
            self.hit.append(hits > 0)
        return out


@dataclass(frozen=True)
class LinkExpectation:
    bytes_in: int
    dropped: int
    corrupted: int
    frames_in: int
    frames_damaged_min: int
    frames_damaged_max: int
    boundary_hits_mean: float
    boundary_hits_sigma: float

    @property
    def hits(self) -> int:
        return self.dropped + self.corrupted

    @property
    def rate_per_byte(self) -> float:
        return self.hits / self.bytes_in if self.bytes_in else 0.0

    @property
    def tolerance(self) -> float:
        return self.boundary_hits_mean + SIGMAS * self.boundary_hits_sigma

    def check(self, observed: int, slack: int = 0) -> dict:
        """`observed` (decoder errors, or frames lost) against the frames the injector damaged."""
        lo = self.frames_damaged_min - self.tolerance - slack
        hi = self.frames_damaged_max + self.tolerance + slack
        return {"observed": observed, "expected_min": self.frames_damaged_min, "expected_max": self.frames_damaged_max,
                "tolerance": round(self.tolerance, 2), "pass": bool(lo <= observed <= hi)}

    def as_dict(self) -> dict:
        return {"bytes_in": self.bytes_in, "dropped": self.dropped, "corrupted": self.corrupted,
                "frames_in": self.frames_in, "frames_damaged_min": self.frames_damaged_min,
                "frames_damaged_max": self.frames_damaged_max, "rate_per_byte": self.rate_per_byte,
                "boundary_hits_mean": round(self.boundary_hits_mean, 3),
                "boundary_hits_sigma": round(self.boundary_hits_sigma, 3)}


def link_expectation(tap: FaultTap) -> LinkExpectation:
    c = tap.counters
    hits = c.dropped + c.corrupted
    delimiter_share = tap.frames_in / c.bytes_in if c.bytes_in else 0.0
    altered_share = c.corrupted / hits if hits else 0.0
    p_b = min(1.0, delimiter_share + altered_share * (1.0 - delimiter_share) / CHANNEL_VALUES)
    return LinkExpectation(
        bytes_in=c.bytes_in, dropped=c.dropped, corrupted=c.corrupted, frames_in=tap.frames_in,
        frames_damaged_min=tap.chunks_hit, frames_damaged_max=tap.frames_hit_max,
        boundary_hits_mean=hits * p_b, boundary_hits_sigma=math.sqrt(hits * p_b * (1.0 - p_b)))


def survival_check(n_sent: int, frame_bytes: float, rate_per_byte: float, received: int) -> dict:
    """Samples received against Binomial(n_sent, (1 - p)^(ℓ + 1)), within 5 σ."""
    q = (1.0 - rate_per_byte) ** (frame_bytes + 1.0)
    mean = n_sent * q
    sigma = math.sqrt(n_sent * q * (1.0 - q))
    return {"observed": received, "expected": round(mean, 1), "sigma": round(sigma, 2),
            "pass": bool(abs(received - mean) <= SIGMAS * sigma + 1e-9)}


@dataclass
class SentStream:
    """The samples a device emitted, in order, with whether the link damaged each one's frame."""

    samples: list  # m.Sample (SAMPLE_POTS widened by as_sample)
    damaged: list[bool]
    frame_bytes: float  # mean length of a SAMPLE frame on the wire, delimiter included
    other_frames: int


def sent_stream(tap: FaultTap, n_imu: int) -> SentStream:
    """Decodes the tap's clean frames (one frame per chunk, as both endpoints emit them);
    SAMPLE_POTS are widened to SAMPLEs of `n_imu` IMUs (the rig's)."""
    samples, damaged, lengths, other = [], [], [], 0
    for chunk, hit in zip(tap.clean, tap.hit):
        frames, counters = decode_capture(chunk)
        if counters.errors or len(frames) != 1:
            raise ValueError(f"the device emitted a frame that does not decode on its own: {chunk[:16].hex()}...")
        msg = frames[0].msg
        if isinstance(msg, SAMPLE_TYPES):
            samples.append(as_sample(msg, n_imu))
            damaged.append(hit)
            lengths.append(len(chunk))
        else:
            other += 1
    return SentStream(samples, damaged, sum(lengths) / len(lengths) if lengths else 0.0, other)


def _key(t_device_us: int, imu, pot, drive, state: int) -> tuple:
    return (int(t_device_us), tuple(imu), tuple(pot), tuple(drive), int(state))


def match_recording(recorded: list[dict], sent: list) -> tuple[list[int | None], int]:
    """For each recorded /device/sample message, the index of the sent sample it is (each sent
    sample used at most once), or None: a sample the device never sent. Returns (indices,
    corrupted count). Every field the device put in the frame is compared."""
    free: dict[tuple, list[int]] = defaultdict(list)
    for i in range(len(sent) - 1, -1, -1):
        s = sent[i]
        free[_key(s.t_us, s.imu, s.pot, s.drive, s.state)].append(i)
    out: list[int | None] = []
    corrupted = 0
    for r in recorded:
        slots = free.get(_key(r["t_device_us"], r["imu"], r["pot"], r["drive"], r["state"]))
        if slots:
            out.append(slots.pop())
        else:
            out.append(None)
            corrupted += 1
    return out, corrupted


def after_fault_mask(sent: list, fault: str, fault_at_us: float) -> list[bool]:
    """Which sent samples come after the fault: after the first backwards jump of the device
    clock for a reboot (the new boot), else from the fault's device time on."""
    if fault == "reboot":
        mask, after = [], False
        for i, s in enumerate(sent):
            after = after or (i > 0 and s.t_us < sent[i - 1].t_us)
            mask.append(after)
        return mask
    return [s.t_us >= fault_at_us for s in sent]
