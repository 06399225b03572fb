"""Tests for wafer_lib.figures.diagrams: figures, key labels, clean rendering and no overlaps."""

import io
import warnings

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from wafer_lib.figures import diagrams

# Key labels each diagram must carry, transcribed from the papers' symbols:
# paper A (Stearns et al.) Eqs 1-3 and Fig. 1; Eqs 8-17 (ILC); Eqs 18-21 (IFT feedforward);
# Eqs 22-26 (adaptive); paper B (Heertjes et al.) Sec. II-B / Eq 10 and Sec. IV-C / Remark 6.
KEY_LABELS = {
    "control_scheme_a": [
        "$r$",
        "$e$",
        "$C(s)$",
        "$u_c$",
        "$u_f$",
        "$d$",
        "$y$",
        "$k$",
        "$P(s)$",
        "interferometer",
    ],
    "ilc_scheme": [
        "$L$",
        "$Q$",
        "$e_k$",
        "$y_k$",
        "$u_{f,k}$",
        "$u_{f,k+1}$",
        "$C(z)$",
        "$P(z)$",
        "memory",
    ],
    "ift_feedforward_scheme": [
        r"\hat\theta_1 s^2 + \hat\theta_2 s",
        r"$\hat F_{rip}(r, v)$",
        "$v$",
        "$u_f$",
        "(19)",
        "(20)",
        "(21)",
        r"\hat A_k",
    ],
    "adaptive_scheme": [
        r"\dot e + \lambda e",
        r"$-\eta$",
        r"\hat\theta^T \phi(r)",
        "(24)",
        "(25)",
        "(26)",
        "$v$",
        "$u_f$",
        "$u_c$",
        "$S$",
    ],
    "control_scheme_b": [
        r"$\mathcal{C}_{ff}$",
        r"$\mathcal{C}_{fb}(\boldsymbol{\rho})$",
        r"$\mathcal{P}$",
        "$v$",
        "$w$",
        "$e$",
        "$r$",
        "$y$",
        "e_I",
    ],
    "constrained_ift_flowchart": [
        r"\epsilon",
        r"\psi",
        "(7)",
        "(22)",
        "(27)-(28)",
        "(29)",
        "(30)",
        "three IFT experiments",
        "Gauss-Newton",
        r"\gamma_i",
        "i_{max}",
        "FRF",
    ],
}


def _texts(fig: Figure) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts]


@pytest.fixture(scope="module", params=sorted(KEY_LABELS))
def drawn(request):
    """Each public diagram function's figure, built once and cleared after its tests."""
    fig = getattr(diagrams, request.param)()
    yield request.param, fig
    fig.clear()


def test_every_public_function_is_covered():
    # __all__ is the list of figure functions; each one needs its key labels listed above
    assert sorted(diagrams.__all__) == sorted(KEY_LABELS)


def test_returns_matplotlib_figure_with_axes(drawn):
    _, fig = drawn
    assert isinstance(fig, Figure)
    assert len(fig.axes) >= 1


def test_key_labels_present(drawn):
    name, fig = drawn
    text = "\n".join(_texts(fig))
    missing = [key for key in KEY_LABELS[name] if key not in text]
    assert not missing, f"{name} lacks {missing}"


def test_renders_png_in_memory_without_warnings(drawn):
    _, fig = drawn
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig.savefig(buf, format="png", dpi=72)
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"


def test_width_fits_a_book_page(drawn):
    # drawn at 0.5 inch per unit; the brief asks for legibility at about 7-9 inches wide
    name, fig = drawn
    width, height = fig.get_size_inches()
    assert 6.5 <= width <= 9.5, (name, width)
    assert 1.5 <= height <= 10.0, (name, height)


def test_every_label_lies_inside_the_figure(drawn):
    name, fig = drawn
    fig_box = fig.bbox
    renderer = fig.canvas.get_renderer()
    for t in fig.axes[0].texts:
        if t.get_text():
            bb = t.get_window_extent(renderer)
            assert bb.x0 >= fig_box.x0 - 0.5 and bb.x1 <= fig_box.x1 + 0.5, (name, t.get_text())
            assert bb.y0 >= fig_box.y0 - 0.5 and bb.y1 <= fig_box.y1 + 0.5, (name, t.get_text())


def test_no_label_overlaps_another_label_or_a_line(drawn):
    name, fig = drawn
    problems = layout_problems(fig)
    assert not problems, f"{name}: " + "; ".join(problems)


def test_no_pyplot_figure_is_left_open():
    # the functions draw on their own Agg canvas, never on pyplot's figure manager
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = diagrams.control_scheme_b()
    assert plt.get_fignums() == before
    assert isinstance(fig.canvas, FigureCanvasAgg)


def test_checker_detects_a_label_on_a_line():
    # the overlap checker itself must fail on a label written across a line
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 4)
    ax.set_ylim(0, 4)
    ax.plot([0, 4], [2, 2])
    ax.text(2, 2, "across", ha="center", va="center")
    ax.text(1, 3.0, "A label", ha="center", va="center")
    ax.text(1.1, 3.0, "B label", ha="center", va="center")
    problems = layout_problems(fig)
    assert any("across" in p for p in problems)
    assert any("A label" in p and "B label" in p for p in problems)


# ---------------------------------------------------------------------------------------
# overlap checker: text boxes (in data units) against each other and against every drawn
# line, polygon edge and circle of the diagram


def layout_problems(fig: Figure, shrink: float = 0.03) -> list[str]:
    """Return a description of every label overlapping another label or a drawn line."""
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    inv = ax.transData.inverted()
    boxes = []
    for t in ax.texts:
        s = t.get_text()
        if not s.strip():
            continue
        (x0, y0), (x1, y1) = inv.transform(t.get_window_extent(renderer).get_points())
        boxes.append((s, (x0 + shrink, y0 + shrink, x1 - shrink, y1 - shrink)))
    paths = [line.get_xydata() for line in ax.lines]
    for p in ax.patches:
        if isinstance(p, Polygon):
            xy = p.get_xy()
            paths.append(np.vstack([xy, xy[:1]]))
        elif isinstance(p, Circle):
            th = np.linspace(0, 2 * np.pi, 73)
            (cx, cy), r = p.center, p.radius
            paths.append(np.column_stack([cx + r * np.cos(th), cy + r * np.sin(th)]))
    problems = []
    for i, (s, b) in enumerate(boxes):
        for s2, b2 in boxes[i + 1 :]:
            if b[0] < b2[2] and b2[0] < b[2] and b[1] < b2[3] and b2[1] < b[3]:
                problems.append(f"{s!r} overlaps {s2!r}")
        for path in paths:
            if _path_hits_box(path, b):
                problems.append(f"{s!r} is crossed by a line")
                break
    return problems


def _path_hits_box(path, box) -> bool:
    """True if any segment of the polyline ``path`` passes through the open ``box``.

    Liang-Barsky clipping of all segments at once: a segment meets the box when the
    parameter intervals of its x and y slabs overlap inside [0, 1].
    """
    x0, y0, x1, y1 = box
    p, d = path[:-1], np.diff(path, axis=0)
    lo = np.zeros(len(p))
    hi = np.ones(len(p))
    inside = np.ones(len(p), dtype=bool)
    for k, (a, b) in enumerate(((x0, x1), (y0, y1))):
        moving = d[:, k] != 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (a - p[:, k]) / d[:, k]
            t2 = (b - p[:, k]) / d[:, k]
        lo = np.where(moving, np.maximum(lo, np.minimum(t1, t2)), lo)
        hi = np.where(moving, np.minimum(hi, np.maximum(t1, t2)), hi)
        inside &= moving | ((p[:, k] > a) & (p[:, k] < b))
    return bool(np.any(inside & (lo < hi)))
