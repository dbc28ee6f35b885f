"""One style for every figure the package draws: a journal's sizes and type, colour-blind-safe
colours, symbols and units on the axes, panel letters instead of titles (captions belong to
the paper), and PDF, SVG and PNG of each figure."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

ONE_COLUMN = 3.5  # inches: a one-column figure of a two-column journal page
TWO_COLUMNS = 7.16  # inches: the full width

# Okabe & Ito's colours, distinct for the common colour-vision deficiencies
BLUE, VERMILLION, GREEN, PURPLE = "#0072B2", "#D55E00", "#009E73", "#CC79A7"
ORANGE, SKY, YELLOW, BLACK = "#E69F00", "#56B4E9", "#F0E442", "#000000"

RC = {
    "font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "legend.fontsize": 7, "legend.frameon": False,
    "lines.linewidth": 1.2, "lines.markersize": 4, "axes.linewidth": 0.6,
    "xtick.major.width": 0.6, "ytick.major.width": 0.6, "axes.spines.top": False,
    "axes.spines.right": False, "savefig.dpi": 300, "pdf.fonttype": 42, "ps.fonttype": 42,
    "svg.fonttype": "none", "axes.prop_cycle": None,  # set below
}


def _rc() -> dict:
    from cycler import cycler

    rc = dict(RC)
    rc["axes.prop_cycle"] = cycler(color=[BLUE, VERMILLION, GREEN, PURPLE, ORANGE, SKY, BLACK])
    return rc


@contextmanager
def house():
    """Draw inside this: the package's style, whatever the user's matplotlib defaults."""
    import matplotlib.pyplot as plt

    with plt.rc_context(_rc()):
        yield


def letter(ax, text: str, three_d: bool = False) -> None:
    """The panel's letter, "(a)", in its upper left corner."""
    if three_d:
        ax.text2D(0.0, 1.0, text, transform=ax.transAxes, fontweight="bold", va="top")
    else:
        ax.text(-0.02, 1.02, text, transform=ax.transAxes, fontweight="bold", ha="right",
                va="bottom")


def save_all(fig, out: Path, stem: str) -> list[Path]:
    """``out/stem`` as PNG (300 dpi), SVG and PDF, each whole or not at all."""
    import matplotlib.pyplot as plt

    from ..util.atomic import atomic_path

    paths = [out / f"{stem}.png", out / f"{stem}.svg", out / f"{stem}.pdf"]
    try:
        for path in paths:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=path.suffix[1:])
            if fig.get_layout_engine() is not None:
                # laid out once, by the PNG's save: the SVG and the PDF keep that layout
                # instead of computing it again for each (it is in inches, whatever the format)
                fig.set_layout_engine("none")
    finally:
        plt.close(fig)
    return paths
