"""Figures the docs state, read from their text, for tests that compare them with the code.

A figure is found by the phrase around it: the doc's literal text with `{}` where each number
stands, matched against the doc with every run of whitespace made one space (so a phrase may wrap
across lines) and found exactly once (a phrase that occurs twice is not distinctive). A stated
number carries its tolerance in its digits: half a unit of its last digit (0.385 s: 0.0005 s;
14.4 mm: 0.05 mm; 1.1e-16: 0.05e-16).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = r"(-?\d+(?:\.\d+)?(?:e-?\d+)?)"
"""What `{}` in a phrase matches: a signed decimal with an optional exponent."""


@lru_cache(maxsize=None)
def doc_text(doc: str) -> str:
    """The doc (a path from the repository's root) with its whitespace runs made single spaces."""
    return " ".join((ROOT / doc).read_text().split())


@dataclass(frozen=True)
class Stated:
    """One number a doc states: where (doc, pattern) and how it is written."""

    doc: str
    phrase: str
    text: str

    @property
    def value(self) -> float:
        return float(self.text)

    @property
    def tolerance(self) -> float:
        """Half a unit of the last digit written."""
        mantissa, _, exponent = self.text.partition("e")
        decimals = len(mantissa.partition(".")[2])
        return 0.5 * 10.0 ** (-decimals + (int(exponent) if exponent else 0))

    def agrees(self, computed: float, scale: float = 1.0) -> bool:
        """Whether `computed` times `scale` (into the doc's unit) rounds to the number stated."""
        return abs(computed * scale - self.value) <= self.tolerance * (1 + 1e-9) + 1e-12 * abs(self.value)

    def check(self, computed: float, scale: float = 1.0) -> None:
        assert math.isfinite(computed) and self.agrees(computed, scale), (
            f"{self.doc} states {self.text} in {self.phrase!r}; the code gives {computed * scale:.6g}")


def stated(doc: str, phrase: str) -> list[Stated]:
    """The numbers at the `{}` of `phrase` where it occurs in `doc`, in order; AssertionError
    unless it occurs exactly once."""
    pattern = NUMBER.join(re.escape(part) for part in " ".join(phrase.split()).split("{}"))
    matches = list(re.finditer(pattern, doc_text(doc)))
    assert len(matches) == 1, f"{doc}: {phrase!r} occurs {len(matches)} times, not once"
    return [Stated(doc, phrase, text) for text in matches[0].groups()]


def figure(doc: str, phrase: str) -> Stated:
    """The one number of a phrase with one `{}`."""
    (number,) = stated(doc, phrase)
    return number


def check(doc: str, phrase: str, *computed: float, scale: float = 1.0) -> None:
    """Each number of `phrase` in `doc` agrees with the corresponding `computed` value (times `scale`)."""
    numbers = stated(doc, phrase)
    assert len(numbers) == len(computed), f"{phrase!r} states {len(numbers)} numbers, {len(computed)} computed"
    for number, value in zip(numbers, computed):
        number.check(value, scale)
