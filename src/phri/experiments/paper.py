"""The published numbers of Chen et al. (2022), Tables 3-5, for side-by-side reports.

Rows are segment lengths in ms (:data:`LENGTHS_MS`); Tables 3-4 columns are the
feature prefixes "1-2" ... "1-13" (:data:`PREFIXES`), Table 5 rows are models.
Accuracies in percent, transcribed from the paper.
"""

from __future__ import annotations

__all__ = ["LENGTHS_MS", "PREFIXES", "TABLE3", "TABLE4", "TABLE5"]

LENGTHS_MS: tuple[int, ...] = (5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
#: Feature prefixes of Tables 3-4: the first k time-domain features, k = 2..13.
PREFIXES: tuple[int, ...] = tuple(range(2, 14))

_T3 = """
84.7 84.9 84.4 84.0 83.6 86.2 88.3 90.0 90.1 90.8 90.7 90.9
89.2 89.2 90.1 90.7 91.0 91.2 91.1 92.5 93.0 93.1 93.4 93.8
90.9 91.2 91.1 92.1 92.4 93.1 93.0 94.5 94.4 94.2 94.2 94.5
92.7 93.1 92.9 93.2 93.6 94.7 94.2 95.5 96.1 96.9 96.4 96.7
93.3 93.5 93.9 94.2 94.7 95.4 95.7 96.6 97.0 97.4 97.7 97.9
94.9 95.2 95.1 95.4 96.0 96.8 96.2 97.3 98.0 98.6 98.4 98.4
95.0 95.6 95.7 95.6 96.2 96.8 97.5 97.7 98.3 98.4 99.1 99.4
95.1 95.6 96.1 96.0 96.7 97.1 97.7 98.1 98.7 99.0 99.3 99.3
96.3 96.5 97.1 97.6 98.1 98.5 98.1 97.9 99.0 99.1 99.2 99.5
96.5 97.1 97.4 97.5 98.0 98.3 98.4 98.9 99.0 99.4 98.9 99.0
96.3 96.9 97.8 97.8 97.6 98.6 98.7 98.9 99.2 99.1 99.4 99.7
"""

_T4 = """
95.4 95.5 95.6 95.5 95.7 95.6 96.0 96.1 96.4 96.0 96.2 96.1
96.0 95.7 95.7 96.0 95.7 95.7 96.1 96.9 96.8 96.5 97.0 96.8
96.0 95.8 96.5 96.2 96.2 96.5 96.1 96.2 96.3 96.4 97.3 97.3
95.9 96.5 97.0 97.2 97.4 97.5 97.4 97.2 97.6 97.3 98.8 98.1
97.2 97.6 97.8 97.6 97.6 97.9 97.5 98.2 98.1 97.7 99.0 98.7
98.0 98.4 98.2 98.4 98.2 98.4 98.3 98.4 98.6 98.7 99.1 99.1
98.2 98.1 98.4 98.1 97.9 98.1 97.9 98.4 98.2 98.5 98.7 99.2
98.2 98.1 98.1 98.5 98.4 98.4 98.1 98.8 98.9 98.2 98.3 99.4
98.1 98.4 98.4 98.3 98.2 98.3 98.4 98.5 98.5 98.6 98.5 99.3
98.3 98.4 98.4 98.4 98.4 98.4 98.3 98.2 98.3 98.3 99.5 99.6
98.4 98.4 98.4 98.4 98.5 98.4 98.1 98.0 98.5 98.6 99.6 99.6
"""


def _parse(text: str) -> dict[int, dict[int, float]]:
    rows = [[float(v) / 100.0 for v in line.split()] for line in text.strip().splitlines()]  # printed in %
    return {length: dict(zip(PREFIXES, row)) for length, row in zip(LENGTHS_MS, rows)}


def _row(*percent: float) -> dict[int, float]:
    return {length: p / 100.0 for length, p in zip(LENGTHS_MS, percent)}


#: ``TABLE3[length_ms][k]``: Group 1 (time-domain features 1..k), LSTM accuracy as a fraction (the paper prints %).
TABLE3: dict[int, dict[int, float]] = _parse(_T3)
#: ``TABLE4[length_ms][k]``: Group 2 (features 1..k + the three contact-dynamics features).
TABLE4: dict[int, dict[int, float]] = _parse(_T4)
#: ``TABLE5[model][length_ms]``: Group 3 (selected features); "raw-lstm" is the LSTM without feature extraction.
TABLE5: dict[str, dict[int, float]] = {
    "lstm": _row(97.0, 97.7, 98.0, 98.4, 98.5, 99.2, 98.8, 98.9, 99.0, 99.0, 99.4),
    "lstm-fcn": _row(94.7, 96.4, 96.2, 96.6, 96.4, 96.7, 96.7, 98.3, 98.7, 98.7, 99.1),
    "raw-lstm": _row(82.5, 83.5, 83.6, 83.3, 83.4, 84.6, 83.7, 84.7, 83.7, 84.0, 85.1),
}
