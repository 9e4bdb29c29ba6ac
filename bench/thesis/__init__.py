"""bench.thesis: everything specific to the thesis this project reproduces, in one place.

Its task list (20 prompt tasks, 16 with recorded episodes, Table 9's fifteen), its embedded corpus of 216
recorded model outputs, its 40 prompts, the calibration against the 115 recorded OmniGibson verdicts and its
Table 10. The data files live in ``bench/thesis/data`` (NOTICE.md there).
"""
