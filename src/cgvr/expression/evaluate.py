"""Evaluation as the paper reports it: per-class matches vs false alarms (Fig. 4), the rate per
class (Fig. 5), plus the confusion matrix; :func:`evaluate_adaptive` for the adaptive templates
on new people (adapted on one calibration frame each)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError
from cgvr.core.io import write_bytes_atomic
from cgvr.expression.dataset import Sample
from cgvr.expression.method import (
    CLASSES,
    Templates,
    adapt_templates,
    check_label,
    classify_many,
    normalize_points,
)


@dataclass
class Evaluation:
    classes: tuple[str, ...]
    confusion: np.ndarray  # rows = true class, columns = predicted
    method: str = "template"

    @property
    def matches(self) -> dict[str, int]:
        return {c: int(self.confusion[i, i]) for i, c in enumerate(self.classes)}

    @property
    def false_alarms(self) -> dict[str, int]:
        """The paper's "false alarm": an input of this class matched to another template."""
        return {
            c: int(self.confusion[i].sum() - self.confusion[i, i])
            for i, c in enumerate(self.classes)
        }

    @property
    def rates(self) -> dict[str, float]:
        n = self.confusion.sum(axis=1)
        return {
            c: float(self.confusion[i, i] / n[i]) if n[i] else float("nan")
            for i, c in enumerate(self.classes)
        }

    @property
    def accuracy(self) -> float:
        return float(np.trace(self.confusion) / max(self.confusion.sum(), 1))

    def to_dict(self) -> dict[str, object]:
        return {
            "method": self.method,
            "classes": list(self.classes),
            "confusion": self.confusion.tolist(),
            "matches": self.matches,
            "false_alarms": self.false_alarms,
            "rates": {k: round(v, 4) for k, v in self.rates.items()},
            "accuracy": round(self.accuracy, 4),
            "faces": int(self.confusion.sum()),
        }

    def table(self) -> str:
        w = max(len(c) for c in self.classes) + 1
        head = (
            "true \\ predicted".ljust(w + 6)
            + "".join(c[:8].rjust(9) for c in self.classes)
            + "     rate"
        )
        lines = [head]
        for i, c in enumerate(self.classes):
            r = self.rates[c]
            row = c.ljust(w + 6) + "".join(str(int(v)).rjust(9) for v in self.confusion[i])
            lines.append(row + (f"{r * 100:8.1f}%" if np.isfinite(r) else "       –"))
        lines.append(
            f"overall {self.accuracy * 100:.1f}% of {int(self.confusion.sum())} faces "
            f"({self.method})"
        )
        return "\n".join(lines)


def evaluate(
    true: Sequence[str], predicted: Sequence[str], *, method: str = "template"
) -> Evaluation:
    classes = tuple(c for c in CLASSES if c in set(true) | set(predicted))
    ix = {c: i for i, c in enumerate(classes)}
    m = np.zeros((len(classes), len(classes)), dtype=np.int64)
    for t, p in zip(true, predicted, strict=True):
        m[ix[t], ix[p]] += 1
    return Evaluation(classes, m, method)


def plot_evaluation(ev: Evaluation, path: str | Path) -> None:
    """The paper's Figs. 4 and 5 side by side: matches vs false alarms, and the rate, per class."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(ev.classes))
    a.bar(x - 0.2, list(ev.matches.values()), 0.4, label="matches", color="#2a7")
    a.bar(x + 0.2, list(ev.false_alarms.values()), 0.4, label="false alarms", color="#d54")
    a.set_xticks(x, ev.classes, rotation=30)
    a.set_ylabel("input images")
    a.set_title("Fig. 4: matches vs false alarms")
    a.legend()
    b.bar(x, [100 * v for v in ev.rates.values()], color="#37c")
    b.axhspan(60, 90, color="#999", alpha=0.2, label="paper: 60–90 %")
    b.set_xticks(x, ev.classes, rotation=30)
    b.set_ylim(0, 100)
    b.set_ylabel("recognition rate (%)")
    b.set_title(f"Fig. 5: rate per class ({ev.method}, overall {ev.accuracy * 100:.0f} %)")
    b.legend(loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower() or "png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def evaluate_adaptive(
    templates: Templates,
    samples: Sequence[Sample],
    *,
    shots: str = "neutral",
    prior: float = 2.0,
    method: str = "adapted",
) -> Evaluation:
    """The paper's adaptive templates on new people: for each identity, adapt the templates
    (:func:`~cgvr.expression.method.adapt_templates`) on that person's first ``shots``-labelled
    frame (the calibration a webcam user gives by looking neutral for a moment), then classify
    the person's *other* frames. The calibration frame is never tested; people without such a
    frame are left out."""
    shots = check_label(shots)
    true: list[str] = []
    pred: list[str] = []
    for ident in sorted({s.identity for s in samples}):
        mine = [s for s in samples if s.identity == ident]
        shot = next((s for s in mine if s.label == shots), None)
        rest = [s for s in mine if s is not shot]
        if shot is None or not rest:
            continue
        prof = adapt_templates(templates, [(shot.points, shot.label)], prior=prior)
        q = normalize_points(np.stack([s.points for s in rest]))
        pred += classify_many(q, prof)[0]
        true += [s.label for s in rest]
    if not true:
        raise InputError(f"no person has a {shots!r} frame to adapt on and others to test")
    return evaluate(true, pred, method=method)
