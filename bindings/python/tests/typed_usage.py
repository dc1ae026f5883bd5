"""A user's script, checked with `mypy --strict` by test_typing.py (not run).

Each reveal_type line says what mypy must infer; no Any may leak out.
"""

import numpy as np

import magcal_nn

with magcal_nn.Calibrator(seed=1, model="harmonic", robust=True) as cal:
    cal.add_sample(10.0, 12.0)
    cal.add_samples([1.0, 2.0], np.array([3.0, 4.0]))
    headings = np.zeros(3)
    report = cal.train()
    reveal_type(report.cv_rms_deg)
    reveal_type(cal.correct(123.4))
    reveal_type(cal.correct(headings))
    reveal_type(cal.correct([1.0, 2.0]))
    reveal_type(cal.rejected())
    reveal_type(cal.to_bytes())
    cal.save("model.json")
    loaded = magcal_nn.Calibrator.load("model.json")
    reveal_type(loaded)
    reveal_type(magcal_nn.compass_heading(1.0, 0.0, 0.5, 0.0, 0.0))
    try:
        cal.correct(float("nan"))
    except magcal_nn.MagcalError as e:
        reveal_type(e.status_name)
