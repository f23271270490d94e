"""The data contract between a recording and a model: units, a time column that agrees with the rate, the wrench's convention.

A model file records its channels' units and its sample rate; a recording read against it must meet both.
:func:`to_units` converts the known units of force (N, kN, mN, lbf, klbf, kgf, gf) and torque (N*m, N*mm,
kN*m, lbf*in, lbf*ft, kgf*cm, kgf*m, ozf*in; ``*``, ``-``, ``·`` or nothing between) and refuses any other
pair, naming both. :func:`check_timing` refuses a time column whose steps say another rate than the one
declared (a CSV declaring 7 kHz with 2 kHz time stamps), and :func:`split_at_time_jumps` makes a jump in time
inside an episode a boundary that no window crosses.

The wrench's *convention* says which way the sensor's ``z`` points and whose action the wrench is. Two
sensors on the same tool can read the same push with opposite signs: the sensor mounted the other way up,
or reporting the load *on* its tool side instead of what its robot side applies. A model learns the signs
of its training data (a push adding to ``fz``, the cutting torque's sign), so data in the other convention
gives confident, wrong states, never an error. A recording declares its convention in
``metadata["wrench_convention"]`` (:func:`wrench_convention_of`), a model file records its training data's
(``contract["wrench_convention"]``), and :func:`check_wrench_convention` refuses data that declares another
one; :func:`convert_wrench` converts (``phri convert REC -o OUT --wrench-convention``). A source that cannot
know its own (a Net F/T: its frame is the tool transform set in the sensor) is declared by its user
(``wrench_convention=`` of the source, ``--wrench-convention`` of ``phri stream`` and ``phri record``;
:func:`declared_convention`). A convention is
``"z=<toward_part|toward_robot>,wrench=<robot_on_tool|tool_on_robot>"``; phri's simulator writes
:data:`PHRI_CONVENTION` (``z`` along the tool axis toward the part, the wrench the robot side applies to the
tool). ``z`` turned the other way is a half turn about the sensor's ``x`` (``y`` and ``z`` negated); the other
action negates all six. Data that declares nothing is taken as it is (undeclared: its convention unknown).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from phri.errors import PhriInputError

__all__ = ["CONVENTION_KEY", "FORCE_UNITS", "PHRI_CONVENTION", "TORQUE_UNITS", "check_timing", "check_wrench_convention",
           "convert_wrench", "declared_convention", "parse_convention", "split_at_time_jumps", "to_units", "unit_factor", "unit_key",
           "wrench_convention_of"]

#: Force units in newtons, by :func:`unit_key`.
FORCE_UNITS = {"n": 1.0, "kn": 1e3, "mn": 1e-3, "lbf": 4.4482216152605, "klbf": 4448.2216152605, "kgf": 9.80665,
               "gf": 9.80665e-3}
#: Torque units in newton metres, by :func:`unit_key`.
TORQUE_UNITS = {"nm": 1.0, "nmm": 1e-3, "knm": 1e3, "lbfin": 0.1129848290276167, "lbfft": 1.3558179483314004,
                "kgfcm": 0.0980665, "kgfm": 9.80665, "ozfin": 0.00706155181422604}
#: A time step longer than this many sample periods inside an episode is a jump (a lost sample is 2 periods).
JUMP_PERIODS = 1.5
#: The time column's median step may differ from the declared period by this fraction.
RATE_RTOL = 0.01


def unit_key(unit: str) -> str:
    """A unit's spelling without case and punctuation: ``"N·m"``, ``"N*m"``, ``"N-m"`` and ``"Nm"`` are ``"nm"``."""
    return "".join(ch for ch in str(unit).lower() if ch.isalnum())


def unit_factor(unit: str, to: str, *, field: str = "units") -> float:
    """The factor that turns a value in ``unit`` into one in ``to``; an unknown pair is an error naming both.

    >>> unit_factor("kN", "N"), unit_factor("N*mm", "N·m"), round(unit_factor("lbf", "N"), 4)
    (1000.0, 0.001, 4.4482)
    >>> unit_factor("m/s", "m/s")
    1.0
    >>> unit_factor("kN", "N*m")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: units: got 'kN', expected 'N*m' or a unit phri converts to it (force: N, kN, ...; torque: N*m, N*mm, ...)
    """
    if unit == to or (unit_key(unit) and unit_key(unit) == unit_key(to)):
        return 1.0
    for table in (FORCE_UNITS, TORQUE_UNITS):
        a, b = table.get(unit_key(unit)), table.get(unit_key(to))
        if a is not None and b is not None:
            return a / b
    raise PhriInputError(field, unit, f"{to!r} or a unit phri converts to it (force: N, kN, ...; torque: N*m, N*mm, ...)")


def to_units(samples: np.ndarray, units: Sequence[str], to: Sequence[str], channels: Sequence[str],
             *, where: str = "recording") -> tuple[np.ndarray, list[str]]:
    """``samples`` ``(n, n_channels)`` in ``units`` converted to ``to`` per column (a copy when any changes), and
    a note per converted channel; a pair without a known conversion names the channel and both units."""
    factors = np.ones(len(units))
    notes = []
    for j, (u, v, ch) in enumerate(zip(units, to, channels)):
        try:
            factors[j] = unit_factor(u, v)
        except PhriInputError:
            raise PhriInputError(f"units of {ch}", u, f"the model's unit {v!r} for {ch} (or one phri converts to it: "
                                 f"N, kN, mN, lbf, klbf, kgf, gf; N*m, N*mm, kN*m, lbf*in, lbf*ft, kgf*cm, kgf*m, "
                                 f"ozf*in), in the {where}") from None
        if factors[j] != 1.0:
            notes.append(f"{ch}: {u} -> {v} (x{factors[j]:.6g})")
    if not notes:
        return samples, notes
    return samples * factors, notes


def _steps(time_s: np.ndarray, episode: np.ndarray) -> np.ndarray:
    """Time steps between consecutive samples of the same episode."""
    same = episode[1:] == episode[:-1]
    return np.diff(time_s)[same]


def check_timing(recording, *, field: str = "time_s") -> float:
    """The rate the time column says (1 / median step within episodes); an error naming both when it is not the
    declared ``sample_rate_hz`` within ``RATE_RTOL``. A recording with fewer than two samples per episode passes.

    >>> from phri.recording import Recording
    >>> rec = Recording(np.zeros((4, 1)), 1000.0, ["fz_n"], time_s=[0.0, 0.0005, 0.001, 0.0015])
    >>> check_timing(rec)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: time_s: got 'steps of 0.5 ms (2000 Hz)', expected steps of the declared sample_rate_hz, 1000 Hz (1 ms): fix the declared rate or the time column, or resample it on its time column (resample=True / --resample)
    """
    steps = _steps(np.asarray(recording.time_s, float), np.asarray(recording.episode))
    steps = steps[steps > 0]
    declared = float(recording.sample_rate_hz)
    if steps.size == 0:
        return declared
    measured = 1.0 / float(np.median(steps))
    if not np.isclose(measured, declared, rtol=RATE_RTOL, atol=0.0):
        raise PhriInputError(field, f"steps of {1e3 / measured:.4g} ms ({measured:.6g} Hz)",
                             f"steps of the declared sample_rate_hz, {declared:g} Hz ({1e3 / declared:.4g} ms): fix the "
                             "declared rate or the time column, or resample it on its time column (resample=True / "
                             "--resample)")
    return measured


def split_at_time_jumps(recording):
    """``recording`` with a new episode after every time jump (a step over ``JUMP_PERIODS`` periods) inside an
    episode, so that no window spans the jump; the same recording when there is none (a warning says how many).

    >>> from phri.recording import Recording
    >>> rec = Recording(np.zeros((5, 1)), 1000.0, ["fz_n"], time_s=[0.0, 0.001, 0.002, 0.502, 0.503])
    >>> split_at_time_jumps(rec).episode.tolist()
    [0, 0, 0, 1, 1]
    """
    t = np.asarray(recording.time_s, float)
    ep = np.asarray(recording.episode)
    if t.size < 2:
        return recording
    jump = (np.diff(t) > JUMP_PERIODS / float(recording.sample_rate_hz)) & (ep[1:] == ep[:-1])
    if not jump.any():
        return recording
    warnings.warn(f"{int(jump.sum())} time jump(s) inside episodes (the largest {1e3 * np.diff(t)[jump].max():.4g} ms): "
                  "each is a gap the windows do not cross", stacklevel=3)
    new = np.concatenate([[0], np.cumsum(jump | (ep[1:] != ep[:-1]))])
    return dataclasses.replace(recording, episode=new.astype(np.int64))


#: The metadata key (a recording) and contract key (a model file) of the wrench's convention.
CONVENTION_KEY = "wrench_convention"
#: The two choices a convention makes, and the values each may take.
CONVENTION_CHOICES = {"z": ("toward_part", "toward_robot"), "wrench": ("robot_on_tool", "tool_on_robot")}
#: phri's simulator: ``z`` along the tool axis toward the part, the wrench the robot side applies to the tool.
PHRI_CONVENTION = "z=toward_part,wrench=robot_on_tool"
_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


def parse_convention(text, *, field: str = CONVENTION_KEY) -> dict[str, str]:
    """A convention's choices (``{"z": ..., "wrench": ...}``); anything else is an error naming ``field``.

    >>> parse_convention(" wrench=tool_on_robot, z=toward_part ")
    {'z': 'toward_part', 'wrench': 'tool_on_robot'}
    >>> parse_convention("z=up")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: wrench_convention: got 'z=up', expected 'z=<toward_part|toward_robot>,wrench=<robot_on_tool|tool_on_robot>' (e.g. 'z=toward_part,wrench=robot_on_tool', phri's simulator)
    """
    form = ",".join(f"{k}=<{'|'.join(v)}>" for k, v in CONVENTION_CHOICES.items())
    error = PhriInputError(field, text, f"{form!r} (e.g. {PHRI_CONVENTION!r}, phri's simulator)")
    if not isinstance(text, str):
        raise error
    choices = {}
    for part in text.split(","):
        key, _, value = part.strip().partition("=")
        if key.strip() not in CONVENTION_CHOICES or value.strip() not in CONVENTION_CHOICES[key.strip()] or \
                key.strip() in choices:
            raise error
        choices[key.strip()] = value.strip()
    if set(choices) != set(CONVENTION_CHOICES):
        raise error
    return {k: choices[k] for k in CONVENTION_CHOICES}


def _canonical(text, field: str) -> str:
    return ",".join(f"{k}={v}" for k, v in parse_convention(text, field=field).items())


def wrench_convention_of(data, *, field: str = CONVENTION_KEY) -> str | None:
    """The convention ``data`` declares (a recording's or a window set's ``metadata``, a source's
    ``wrench_convention``, or a mapping), canonical; ``None`` where it declares none.

    >>> from phri.recording import Recording
    >>> rec = Recording(np.zeros((2, 1)), 1000.0, ["fz_n"], metadata={"wrench_convention": "wrench=robot_on_tool,z=toward_part"})
    >>> wrench_convention_of(rec), wrench_convention_of({})
    ('z=toward_part,wrench=robot_on_tool', None)
    """
    if isinstance(data, Mapping):
        meta = data
    else:
        meta = getattr(data, "metadata", None)
        if not isinstance(meta, Mapping):
            declared = getattr(data, CONVENTION_KEY, None)
            return None if declared is None else _canonical(declared, field)
    if CONVENTION_KEY not in meta and isinstance(meta.get("recording"), Mapping):  # a window set: its recording's
        meta = meta["recording"]
    declared = meta.get(CONVENTION_KEY)
    return None if declared is None else _canonical(declared, f"metadata.{CONVENTION_KEY}" if field == CONVENTION_KEY
                                                     else field)


def declared_convention(own: str | None, given: str | None, *, where: str = "source") -> str | None:
    """The convention a source declares: its ``own`` (what its data says, or ``None``) or, where it says none, the
    one its user ``given``; both canonical. A ``given`` one that contradicts ``own`` is refused.

    >>> declared_convention(None, " wrench=robot_on_tool, z=toward_part")
    'z=toward_part,wrench=robot_on_tool'
    >>> declared_convention("z=toward_robot,wrench=tool_on_robot", PHRI_CONVENTION, where="recording")
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: wrench_convention: got 'z=toward_part,wrench=robot_on_tool', expected the one the recording declares itself, 'z=toward_robot,wrench=tool_on_robot' (leave it out, or convert the recording: phri convert)
    """
    if given is None:
        return own
    given = _canonical(given, CONVENTION_KEY)
    if own is not None and own != given:
        raise PhriInputError(CONVENTION_KEY, given, f"the one the {where} declares itself, {own!r} (leave it out, or "
                             "convert the recording: phri convert)")
    return given


def check_wrench_convention(data, expected: str | None, *, where: str = "recording") -> None:
    """Refuse ``data`` (see :func:`wrench_convention_of`) that declares another convention than ``expected``
    (the model's); data or a model that declares none passes.

    >>> check_wrench_convention({"wrench_convention": "z=toward_robot,wrench=tool_on_robot"}, PHRI_CONVENTION)
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: wrench_convention: got 'z=toward_robot,wrench=tool_on_robot', expected the model's 'z=toward_part,wrench=robot_on_tool' for the recording (its signs differ: convert it, phri convert REC -o OUT --wrench-convention 'z=toward_part,wrench=robot_on_tool', or phri.contract.convert_wrench)
    """
    declared = wrench_convention_of(data)
    if declared is None or expected is None:
        return
    expected = _canonical(expected, "model's wrench_convention")
    if declared != expected:
        raise PhriInputError(CONVENTION_KEY, declared, f"the model's {expected!r} for the {where} (its signs differ: "
                             f"convert it, phri convert REC -o OUT --wrench-convention {expected!r}, or "
                             "phri.contract.convert_wrench)")


def _signs(frm: str, to: str) -> dict[str, float]:
    """The sign of each wrench axis from convention ``frm`` to ``to``."""
    a, b = parse_convention(frm), parse_convention(to)
    turn = (1.0, -1.0, -1.0) if a["z"] != b["z"] else (1.0, 1.0, 1.0)  # a half turn about x: y and z negated
    sense = -1.0 if a["wrench"] != b["wrench"] else 1.0
    return {axis: sense * turn[k % 3] for k, axis in enumerate(_AXES)}


def convert_wrench(recording, to: str, *, frm: str | None = None):
    """``recording``'s wrench channels (``fx_n`` ... ``tz_nm``, whichever it has) in convention ``to``, from the one
    it declares (or ``frm``, for a recording that declares none); its metadata then declares ``to``.

    >>> from phri.recording import Recording
    >>> rec = Recording(np.array([[1.0, 2.0, 3.0, 0.1, 0.2, 0.3]]), 1000.0, ["fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"],
    ...                 metadata={"wrench_convention": "z=toward_robot,wrench=tool_on_robot"})
    >>> out = convert_wrench(rec, PHRI_CONVENTION)
    >>> out.samples.tolist(), out.metadata["wrench_convention"]
    ([[-1.0, 2.0, 3.0, -0.1, 0.2, 0.3]], 'z=toward_part,wrench=robot_on_tool')
    """
    declared = wrench_convention_of(recording)
    if declared is None and frm is None:
        raise PhriInputError(CONVENTION_KEY, None, "a recording that declares its convention (metadata."
                             f"{CONVENTION_KEY}), or the one it is in (--from / frm=)")
    if declared is not None and frm is not None and _canonical(frm, "frm") != declared:
        raise PhriInputError("frm", frm, f"the recording's own declared convention {declared!r} (or none)")
    source, target = declared or _canonical(frm, "frm"), _canonical(to, "to")
    signs = _signs(source, target)
    factors = np.array([signs.get(ch.split("_")[0], 1.0) if ch.split("_")[0] in _AXES else 1.0
                        for ch in recording.channels])
    samples = recording.samples if np.all(factors == 1.0) else recording.samples * factors
    return dataclasses.replace(recording, samples=samples, metadata={**recording.metadata, CONVENTION_KEY: target})
