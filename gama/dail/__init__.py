"""DAIL, the paper's transfer experiments (section 6, "DAIL Performance"): the six problems as data
(:mod:`gama.dail.problems`), the methods scored on their target tasks (:mod:`gama.dail.methods`) and the
resumable grid behind ``gama dail`` (:mod:`gama.dail.curves`) with its tables and figures (:mod:`gama.dail.report`).
docs/dail.md states the protocol and every departure from the paper."""
