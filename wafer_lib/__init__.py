"""wafer_lib: the library under the reproduction of two wafer-stage motion-control papers.

Paper A: H. Stearns, S. Yu, B. Fine, S. Mishra, M. Tomizuka, "A comparative study of
feedforward tuning methods for wafer scanning systems" (ILC, iterative feedforward tuning,
adaptive feedforward).

Paper B: M. F. Heertjes, B. Van der Velden, T. Oomen, "Constrained iterative feedback tuning
for robust control of a wafer stage system" (IFT of a PID + low-pass + five-notch controller
under a sensitivity bound judged on a measured FRF).

One concept per module; plotting (``plots``, ``diagrams``) is kept apart from computation.
The simulated machines live in ``stage_a`` / ``stage_b``; tuning methods see only experiment
data, measured FRFs and nominal models, never the machines' insides.
"""

__version__ = "0.1.0"
