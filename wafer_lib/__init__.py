"""wafer_lib: the library under the reproduction of two wafer-stage motion-control papers.

Paper A: H. Stearns, S. Yu, B. Fine, S. Mishra, M. Tomizuka, "A comparative study of
feedforward tuning methods for wafer scanning systems" (ILC, iterative feedforward tuning,
adaptive feedforward).

Paper B: M. F. Heertjes, B. Van der Velden, T. Oomen, "Constrained iterative feedback tuning
for robust control of a wafer stage system" (IFT of a PID + low-pass + five-notch controller
under a sensitivity bound judged on a measured FRF).

The subpackages follow the line between the simulated truth and what an engineer can see:

=====================  ===========================================================  ==========
subpackage             holds                                                        may import
=====================  ===========================================================  ==========
``machines``           the simulated truth: stage A, stage B, the sampled loop      models
``models``             what an engineer knows: nominal models, controllers,         (none)
                       references, FRF estimation, loop analysis
``methods``            ILC (lifted), feedforward tuning, adaptive, IFT, cIFT         models
``evaluation``         metrics, the papers' transcribed values, exposure filters    models
``experiments``        methods run on machines: protocols, chapter runs, claims     all but figures
``figures``            every figure of the book; draws results, runs nothing        models, methods,
                                                                                    evaluation
``notebook``           the book's plumbing: parameters, checks, results on disk     all
=====================  ===========================================================  ==========

``tests/test_architecture.py`` enforces the table (and that only ``figures`` imports
matplotlib). Submodules load on first use: ``import wafer_lib`` is cheap.
"""

from wafer_lib import _lazy

__version__ = "0.1.0"

__all__ = ["machines", "models", "methods", "evaluation", "experiments", "figures", "notebook"]


__getattr__, __dir__ = _lazy.submodules(__name__, __all__, globals())
