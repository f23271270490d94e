"""Feature names: bare (``"variance"``, on every chosen channel) or paired with a channel (``"fy_n:variance"``).

A bare name means that feature on each channel a model reads; a pair
``"<channel>:<feature>"`` means that one column, which is what
``phri grinding select`` reports when it ranks (channel, feature) pairs.
:func:`parse_feature_names` turns what a user typed (``--features``) into the
tuple that :class:`~phri.models.StateModel` ``features=`` and
:func:`~phri.features.extract_features` take.
"""

from __future__ import annotations

from collections.abc import Sequence

from phri.errors import PhriInputError
from phri.features.contact_dynamics import CONTACT_FEATURES
from phri.features.time_domain import TIME_DOMAIN_FEATURES

__all__ = ["is_pair", "parse_feature_names", "split_feature_name"]

_FEATURES: tuple[str, ...] = TIME_DOMAIN_FEATURES + CONTACT_FEATURES


def split_feature_name(name: str) -> tuple[str, str]:
    """``"fx_n:variance"`` -> ``("fx_n", "variance")``; a bare ``"variance"`` -> ``("", "variance")``."""
    channel, _, feature = name.rpartition(":")
    return channel, feature


def is_pair(name: str) -> bool:
    return ":" in name


def parse_feature_names(text: str | Sequence[str], channels: Sequence[str]) -> tuple[str, ...]:
    """The feature names in ``text`` (comma- or space-separated), checked against ``channels``.

    ``text`` is ``"all"`` (the 16 features, paper order, on every channel), bare
    names (``"mean,variance"``: those features on every channel) or
    ``channel:feature`` names (``"fx_n:variance,fz_n:mean"``, what
    ``phri grinding select`` writes; each channel must be among ``channels``).
    When pairs and bare names are mixed, every bare name is expanded to one pair
    per channel, so the result is all pairs. Order is kept; repeats are an error.

    Examples
    --------
    >>> parse_feature_names("mean, variance", ["fz_n"])
    ('mean', 'variance')
    >>> parse_feature_names("fy_n:variance fz_n:mean", ["fx_n", "fy_n", "fz_n"])
    ('fy_n:variance', 'fz_n:mean')
    >>> parse_feature_names("fz_n:mean,std", ["fy_n", "fz_n"])
    ('fz_n:mean', 'fy_n:std', 'fz_n:std')
    >>> len(parse_feature_names("all", ["fx_n", "fy_n"]))
    16
    >>> parse_feature_names("tx_nm:mean", ["fz_n"])
    Traceback (most recent call last):
    ...
    phri.errors.PhriInputError: features: got 'tx_nm:mean', expected a channel among ['fz_n'] before ':' and a feature among [...]
    """
    chans = [str(c) for c in channels]
    if not chans:
        raise PhriInputError("channels", list(channels), "at least one channel name")
    tokens = [text] if isinstance(text, str) else list(text)
    names = [t for part in tokens for t in str(part).replace(",", " ").split()]
    if not names:
        raise PhriInputError("features", text, f"'all', or names among {list(_FEATURES)} (bare or 'channel:feature')")
    if names == ["all"]:
        return _FEATURES
    for name in names:
        channel, feature = split_feature_name(name)
        if feature not in _FEATURES or (is_pair(name) and channel not in chans):
            raise PhriInputError("features", name, f"a channel among {chans} before ':' and a feature among "
                                 f"{list(_FEATURES)}" if is_pair(name) else
                                 f"'all', or a feature among {list(_FEATURES)} (bare or 'channel:feature')")
    if any(is_pair(n) for n in names):
        names = [p for n in names for p in ([n] if is_pair(n) else [f"{c}:{n}" for c in chans])]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise PhriInputError("features", repeated, "each feature named once")
    return tuple(names)
