"""Features of force windows and their selection (Chen et al. 2022, "Feature extraction", "Feature selection").

Windows are ``(n_windows, n_channels, n_timesteps)``, feature matrices
``(n_windows, n_features)`` (phri's shape convention, :mod:`phri.recording`).

* :mod:`~phri.features.time_domain` - the 13 time-domain features, numbered 1-13 in the paper's order;
* :mod:`~phri.features.contact_dynamics` - ΔF_h, ΔḞ_h and ΔF̄_h (Eq. 10-11) as ``slope``, ``slope_rate``, ``slope_range``;
* :mod:`~phri.features.names` - :func:`parse_feature_names`: ``all``, bare names, ``channel:feature`` pairs;
* :mod:`~phri.features.matrix` - :func:`extract_features` -> :class:`FeatureMatrix` (values + names + provenance);
* :mod:`~phri.features.streaming` - :class:`StreamingFeatures`, the same values updated sample by sample;
* :mod:`~phri.features.transformers` - :class:`WindowFeatures` (flat) and :class:`FrameFeatures` (a sequence per window);
* :mod:`~phri.features.selection` - :class:`SpearmanFilter` and :class:`RandomForestRFE`;
* :mod:`~phri.features.report` - :func:`select_features` and its :class:`SelectionReport`;
* :mod:`~phri.features.io` - the feature file (:func:`write_features`, :func:`read_features`).

See ``docs/features.md`` for every formula, edge value and choice.
"""

from phri.features.contact_dynamics import CONTACT_FEATURES, contact_features
from phri.features.io import read_features, write_features
from phri.features.matrix import FEATURE_NAMES, PAPER_SELECTION, FeatureMatrix, extract_features
from phri.features.names import parse_feature_names
from phri.features.report import PAPER_GROUPS, SelectionReport, select_features
from phri.features.selection import RandomForestRFE, SpearmanFilter, spearman_matrix
from phri.features.streaming import StreamingFeatures
from phri.features.time_domain import TIME_DOMAIN_FEATURES, time_domain_features
from phri.features.transformers import FrameFeatures, WindowFeatures

__all__ = [
    "TIME_DOMAIN_FEATURES", "CONTACT_FEATURES", "FEATURE_NAMES", "PAPER_SELECTION", "PAPER_GROUPS",
    "FeatureMatrix", "extract_features", "time_domain_features", "contact_features",
    "StreamingFeatures", "WindowFeatures", "FrameFeatures",
    "SpearmanFilter", "RandomForestRFE", "spearman_matrix", "SelectionReport", "select_features",
    "read_features", "write_features", "parse_feature_names",
]
