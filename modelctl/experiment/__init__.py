"""The §9 experiment: study files, their statistics (Tables 9.2-9.5 and a paired
comparison), the check of the thesis's printed tables, and plots.

- :mod:`.study`: the study file (one row per trial), written atomically.
- :mod:`.table`: the per-participant table the statistics use; the wide and study formats.
- :mod:`.describe`: mean, sd, mode, confidence interval (eq. 9.1-9.2).
- :mod:`.paired`, :mod:`.power`: the paired tests, effect sizes, what n participants show.
- :mod:`.thesis`: the printed Tables 9.2-9.5 and claims of §9.2, checked against Table 9.1.
- :mod:`.report`: every figure of ``modelctl stats`` (``--json``) and its text.
- :mod:`.plots`: one module per plot kind (``modelctl plot``).
"""
